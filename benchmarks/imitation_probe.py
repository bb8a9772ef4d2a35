"""Can a run's policy network represent the task? Imitate the scripted solver, then test it.

    python benchmarks/imitation_probe.py --run checkpoints/desk-mix-desk-fullpath/policy \
        [--steps 6000] [--epochs 30] [--episodes 20] [--tag desk]

A diagnostic, not a method: the paper's policies learn from Dif-VAR's reward alone. When PPO
does not learn a world, either the policy's inputs (for the features policy ``[h^I, v^I,
v^S_g, M]``, computed by the run's frozen Dif-VAR) do not tell what to do, or exploration never
finds the reward. This separates the two. It drives one env per intent in the original place
(training voices) with the scripted solver's action, or a random one with probability
``--noise`` (so the states include the solver's off-path recoveries), and labels every state
with the solver's action. A fresh policy of the run's architecture (``PPOConfig``: extractor,
widths, scaled embeddings) is fitted to those labels by cross-entropy on 4 of 5 episodes; the
fifth are held out. Reported: held-out accuracy, and the greedy success of the fitted policy
with unseen and with training voices (``--episodes`` per intent each). ``--image-features map``
fits a policy that reads Dif-VAR's convolution map instead of the run's h^I. ``--dagger R``
adds R rounds of DAgger (Ross et al. 2011): the fitted policy drives, the solver labels, and
the policy is fitted again to all states, so compounding errors off the solver's path are
taught too and the result measures what the inputs can represent. ``--save DIR`` writes the
fitted policy as a policy folder (``policy.zip``, ``config.yaml``, ``rep.pt``) for the other
policy probes (e.g. ``benchmarks/desk_starts.py --run DIR``: where its episodes fail).
``--env-kwargs`` probes a changed world (e.g. Desk's ``aligned_start``) with the run's inputs.

Writes ``benchmarks/results/imitation_probe[_TAG].json`` and prints it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.policies import ActorCriticPolicy  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv  # noqa: E402
from torch import nn  # noqa: E402

from difvar.config import EvalConfig, RLConfig, save_config  # noqa: E402
from difvar.envs import env_class  # noqa: E402
from difvar.methods.base import run_config  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.train import REP_FILE  # noqa: E402
from difvar.rl.evaluate import intrinsic_eval_env, run_episodes  # noqa: E402
from difvar.rl.policy import EXTRACTORS  # noqa: E402
from difvar.rl.ppo import POLICY_FILE  # noqa: E402
from difvar.rl.train import make_ppo  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
COLLECT_SEED = 4321  # states apart from training (seed 0)
TEST_SEED = 999
HELD_OUT_EVERY = 5  # every fifth episode is held out
BATCH = 256
LR = 1e-3


def collect(
    venv: VecEnv,
    steps: int,
    noise: float,
    learner: ActorCriticPolicy | None = None,
    seed: int = COLLECT_SEED,
    first_episode: int = 0,
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Observations (dict of ``(N, ...)``), solver actions ``(N,)`` and episode ids ``(N,)``
    from ``steps`` vector steps of ``venv`` (one env per intent, the run's observations).

    The solver labels every state; the env is driven by the solver or, with ``learner`` (a
    DAgger round), by the learner's greedy action, a random one with probability ``noise``.
    Episode ids start at ``first_episode``."""
    n = venv.num_envs
    rng = np.random.default_rng(seed)
    n_actions = int(venv.action_space.n)
    obs = venv.reset()
    xs: dict[str, list[np.ndarray]] = {k: [] for k in obs}
    labels, episodes = [], []
    episode = first_episode + np.arange(n)
    next_id = first_episode + n
    for _ in range(steps):
        expert = np.array(venv.env_method("oracle_action"))
        for k, v in obs.items():
            xs[k].append(v.copy())
        labels.append(expert)
        episodes.append(episode.copy())
        if learner is None:
            chosen = expert
        else:
            with torch.no_grad():
                chosen = learner.predict(obs, deterministic=True)[0]
        explore = rng.random(n) < noise
        obs, _, dones, _ = venv.step(np.where(explore, rng.integers(0, n_actions, n), chosen))
        for i in np.flatnonzero(dones):
            episode[i] = next_id
            next_id += 1
    return (
        {k: np.concatenate(v) for k, v in xs.items()},
        np.concatenate(labels),
        np.concatenate(episodes),
    )


def fit(
    rl: RLConfig,
    venv: VecEnv,
    obs: dict[str, np.ndarray],
    labels: np.ndarray,
    train: np.ndarray,
    epochs: int,
) -> PPO:
    """A fresh PPO model of the run's architecture whose policy is fitted to the labels of the
    ``train`` rows."""
    with tempfile.TemporaryDirectory() as tmp:  # PPO's log folder; nothing is logged
        model = make_ppo(rl, venv, Path(tmp), "cpu")
    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=LR)
    tensors = {k: torch.as_tensor(v) for k, v in obs.items()}
    target = torch.as_tensor(labels)
    rng = np.random.default_rng(0)
    policy.train()
    for _ in range(epochs):
        order = rng.permutation(np.flatnonzero(train))
        for b in range(0, len(order), BATCH):
            idx = torch.as_tensor(order[b : b + BATCH])
            logits = policy.get_distribution(
                {k: v[idx] for k, v in tensors.items()}
            ).distribution.logits
            loss = nn.functional.cross_entropy(logits, target[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    policy.eval()
    return model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--run", type=Path, required=True, help="a flat policy folder")
    ap.add_argument("--steps", type=int, default=6000, help="vector steps of solver states")
    ap.add_argument("--noise", type=float, default=0.2, help="share of random actions")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--episodes", type=int, default=20, help="test episodes per intent")
    ap.add_argument(
        "--extractor",
        choices=EXTRACTORS,
        default=None,
        help="the fitted policy's extractor (default: the run's)",
    )
    ap.add_argument(
        "--image-features",
        choices=["hidden", "map"],
        default=None,
        help="what the fitted features policy reads of Dif-VAR's image encoder (default: "
        "the run's PPOConfig.image_features)",
    )
    ap.add_argument(
        "--dagger",
        type=int,
        default=0,
        help="DAgger rounds: each drives the envs with the fitted policy for --steps more "
        "vector steps, the solver labels them, and a fresh policy is fitted to all states",
    )
    ap.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={},
        help="JSON dict of world options over the run's, e.g. '{\"aligned_start\": true}' "
        "(the saved policy folder records them)",
    )
    ap.add_argument("--save", type=Path, default=None, help="write the fitted policy folder here")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    if args.save is not None and args.save.exists():
        raise SystemExit(f"--save {args.save}: exists; name a new folder")
    if not isinstance(args.env_kwargs, dict):
        raise SystemExit(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    t0 = time.time()
    rl = run_config(args.run)
    ppo = {"extractor": args.extractor, "image_features": args.image_features}
    ppo = {k: v for k, v in ppo.items() if v is not None}
    rl = rl.model_copy(
        update={
            "ppo": rl.ppo.model_copy(update=ppo),
            "env_kwargs": {**rl.env_kwargs, **args.env_kwargs},
        }
    )
    rep = load_representation(args.run / REP_FILE, "cpu")
    names = env_class(rl.env).intent_names
    cfg = EvalConfig(domain="original", voices="train", episodes_per_intent=1, seeds=1)
    venv = intrinsic_eval_env(rl, rep, len(names), cfg, COLLECT_SEED, "cpu")
    obs, labels, episodes = collect(venv, args.steps, args.noise)
    train = episodes % HELD_OUT_EVERY != 0
    model = fit(rl, venv, obs, labels, train, args.epochs)
    rounds = []
    for r in range(1, args.dagger + 1):
        more = collect(
            venv, args.steps, args.noise, model.policy, COLLECT_SEED + r, int(episodes.max()) + 1
        )
        with torch.no_grad():
            agree = float(np.mean(model.policy.predict(more[0], deterministic=True)[0] == more[1]))
        obs = {k: np.concatenate([obs[k], more[0][k]]) for k in obs}
        labels = np.concatenate([labels, more[1]])
        episodes = np.concatenate([episodes, more[2]])
        train = episodes % HELD_OUT_EVERY != 0
        model = fit(rl, venv, obs, labels, train, args.epochs)
        rounds.append({"round": r, "states": int(len(labels)), "agreement_on_own_states": agree})
        print(f"DAgger round {r}: {len(labels)} states, the policy agreed on {agree:.1%}")
    venv.close()
    policy = model.policy
    if args.save is not None:
        args.save.mkdir(parents=True)
        model.save(args.save / POLICY_FILE)
        save_config(rl, args.save / "config.yaml")
        shutil.copyfile(args.run / REP_FILE, args.save / REP_FILE)
    with torch.no_grad():
        pred = policy.predict(obs, deterministic=True)[0]
    success = {}
    for voices in ("unseen", "train"):
        cfg = EvalConfig(
            domain="original", voices=voices, episodes_per_intent=args.episodes, seeds=1
        )
        venv = intrinsic_eval_env(rl, rep, len(names), cfg, TEST_SEED, "cpu")
        with torch.inference_mode():
            success[voices] = run_episodes(
                venv, lambda o: policy.predict(o, deterministic=True)[0], args.episodes
            )
        venv.close()
    flags = success["unseen"]
    res = {
        "run": str(args.run),
        "env": rl.env,
        "extractor": rl.ppo.extractor,
        "image_features": rl.ppo.image_features,
        "env_kwargs": rl.env_kwargs,
        "states": int(len(labels)),
        "noise": args.noise,
        "epochs": args.epochs,
        "dagger_rounds": rounds,
        "train_accuracy": float(np.mean(pred[train] == labels[train])),
        "held_out_accuracy": float(np.mean(pred[~train] == labels[~train])),
        "success_original_place_unseen_voices": float(np.mean(flags)),
        "per_intent": {name: float(np.mean(f)) for name, f in zip(names, flags, strict=True)},
        "success_original_place_training_voices": float(np.mean(success["train"])),
        "episodes_per_intent": args.episodes,
        "wall_seconds": round(time.time() - t0, 1),
    }
    out = RESULTS / f"imitation_probe{'_' + args.tag if args.tag else ''}.json"
    write_json(out, res)
    print(res)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

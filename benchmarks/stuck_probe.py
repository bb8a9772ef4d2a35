"""Where do a policy's failed episodes end? Stuck in a fixed point, or still wandering.

    python benchmarks/stuck_probe.py --run checkpoints/home-fsc-aug/policy \
        [--voices train] [--episodes 20] [--stochastic] [--tag home]

Drives a Dif-VAR (F) run's policy in the original place (greedy unless ``--stochastic``), one
env per goal intent, and records per episode what its actions changed, read through the
world's own :meth:`~difvar.envs.base.CommandEnv.effect_state` (the robot's pose, the objects'
states): how many distinct states the episode visited, and whether its last ``--window`` steps
changed nothing at all ("stuck": the last action did nothing, the policy saw the same state
again and chose the same action). Also whether the goal's effect was ever in view
(``info["view_intent"]`` equal to the goal: the steps on which Dif-VAR's reward can pay) and
the shares of the actions taken in those last steps.

A greedy policy that only sees the present has no way out of a state where its chosen action
does nothing; ``action_feedback`` (``CommandEnv``) is the world option that lets it notice.

Writes ``benchmarks/results/stuck_probe[_TAG].json`` and prints a line per intent.
"""

from __future__ import annotations

import os
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from policy_probe_args import (  # noqa: E402
    load_policy_run,
    policy_probe_parser,
    probe_header,
    result_path,
)

from difvar.config import EvalConfig  # noqa: E402
from difvar.envs import env_class  # noqa: E402
from difvar.rl.evaluate import intrinsic_eval_env  # noqa: E402
from difvar.serve.robot import action_names  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 777  # episodes apart from training (seed 0) and the curve's evaluation


def episode_record(
    states: list[np.ndarray], actions: list[int], seen: int, success: bool, window: int
) -> dict[str, Any]:
    """One episode: ``states`` the effect states before each of its steps; "stuck" when the
    last ``window`` of them are one state (the actions in between changed nothing)."""
    keys = [s.tobytes() for s in states]
    tail = keys[-window:]
    return {
        "success": success,
        "distinct_states": len(set(keys)),
        "stuck": len(set(tail)) == 1,
        "goal_seen": seen > 0,
        "tail_actions": Counter(actions[-window:]),
    }


def summarize(eps: list[dict[str, Any]], action_names: tuple[str, ...]) -> dict[str, Any]:
    """Shares over a list of :func:`episode_record` s."""
    acts: Counter[int] = Counter()
    for e in eps:
        acts.update(e["tail_actions"])
    total = max(1, sum(acts.values()))
    return {
        "episodes": len(eps),
        "stuck": float(np.mean([e["stuck"] for e in eps])),
        "goal_seen": float(np.mean([e["goal_seen"] for e in eps])),
        "distinct_states": float(np.mean([e["distinct_states"] for e in eps])),
        "tail_action_shares": {
            action_names[a]: round(n / total, 3) for a, n in sorted(acts.items())
        },
    }


def probe(
    run: Path, voices: str, episodes: int, stochastic: bool, window: int
) -> dict[str, dict[str, Any]]:
    """Per goal intent name: successes and failures, each :func:`summarize` d."""
    rl, rep, policy = load_policy_run(run)
    assert policy is not None
    klass = env_class(rl.env)
    names = klass.intent_names
    labels = tuple(action_names(rl.env)) or tuple(str(a) for a in range(policy.action_space.n))
    cfg = EvalConfig(domain="original", voices=voices, episodes_per_intent=episodes, seeds=1)
    venv = intrinsic_eval_env(rl, rep, len(names), cfg, PROBE_SEED, "cpu")
    obs = venv.reset()
    n = venv.num_envs
    states: list[list[np.ndarray]] = [[s] for s in venv.env_method("effect_state")]
    actions: list[list[int]] = [[] for _ in range(n)]
    seen = np.zeros(n, int)
    done = np.zeros(n, int)
    records: dict[int, list[dict[str, Any]]] = defaultdict(list)
    with torch.inference_mode():
        while done.min() < episodes:
            act = policy.predict(obs, deterministic=not stochastic)[0]
            obs, _, dones, infos = venv.step(act)
            after = venv.env_method("effect_state")  # after a reset: the new episode's start
            for i in range(n):
                actions[i].append(int(act[i]))
                seen[i] += infos[i]["view_intent"] == infos[i]["goal"]
                if not dones[i]:
                    states[i].append(after[i])
                    continue
                if done[i] < episodes:  # (the state after the last step is lost to the reset)
                    ok = bool(infos[i].get("is_success"))
                    records[i].append(episode_record(states[i], actions[i], seen[i], ok, window))
                    done[i] += 1
                states[i], actions[i], seen[i] = [after[i]], [], 0
    venv.close()
    out: dict[str, dict[str, Any]] = {}
    for i, eps in sorted(records.items()):
        row = {"success_rate": float(np.mean([e["success"] for e in eps]))}
        for kind, flag in (("successes", True), ("failures", False)):
            sub = [e for e in eps if e["success"] == flag]
            if sub:
                row[kind] = summarize(sub, labels)
        out[names[i]] = row
    return out


def main() -> None:
    ap = policy_probe_parser(__doc__, "a Dif-VAR (F) policy folder", episodes=20)
    ap.add_argument("--window", type=int, default=20, help="last steps that make 'stuck'")
    args = ap.parse_args()
    t0 = time.time()
    res = {
        **probe_header(args, "sampled" if args.stochastic else "greedy"),
        "window": args.window,
        "note": "stuck: the effect state (the world's effect_state) did not change over the "
        "episode's last `window` steps; goal_seen: the goal's effect was in view at some step",
        "per_intent": probe(args.run, args.voices, args.episodes, args.stochastic, args.window),
        "wall_seconds": round(time.time() - t0, 1),
    }
    out = result_path(RESULTS, "stuck_probe", args.tag)
    write_json(out, res)
    for name, row in res["per_intent"].items():
        fail = row.get("failures")
        tail = (
            f"failures stuck {fail['stuck']:.0%}, goal seen {fail['goal_seen']:.0%}, "
            f"{fail['distinct_states']:.1f} states"
            if fail
            else "no failures"
        )
        print(f"{name}: success {row['success_rate']:.0%}; {tail}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

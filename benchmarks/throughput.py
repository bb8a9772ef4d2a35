"""Throughput of the Row pipeline: env, env + batched reward, PPO end to end, per-action latency.

Run on a quiet machine (nothing else training: there are only 2 cores):

    python benchmarks/throughput.py [--rep DIR] [--ppo-steps 20000]
                                    [--ppo-envs row desk home] [--extractors keypoints features]

Writes ``benchmarks/results/throughput.json``. Without ``--rep``, an untrained Dif-VAR of the
default size is used (speed does not depend on the weights).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

from difvar.audio import ensure_corpus  # noqa: E402
from difvar.config import PPOConfig, RepModelConfig, RLConfig  # noqa: E402
from difvar.envs import make_env  # noqa: E402
from difvar.representation import DifVAR, load_representation  # noqa: E402
from difvar.representation.train import save_representation  # noqa: E402
from difvar.rl import IntrinsicRewardVecEnv, make_vec_env  # noqa: E402
from difvar.rl.train import intrinsic_env, make_ppo  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def env_steps_per_s(name: str, steps: int, **kwargs: object) -> float:
    """Single-process env steps per second with random actions (rendering included)."""
    env = make_env(name, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    env.step(env.action_space.sample())
    t = time.perf_counter()
    for _ in range(steps):
        *_, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        if truncated:
            env.reset()
    dt = time.perf_counter() - t
    env.close()
    return steps / dt


def vec_reward_steps_per_s(model: DifVAR, n_envs: int, steps: int) -> float:
    """Steps per second of ``n_envs`` subprocess envs + the batched intrinsic reward."""
    venv = IntrinsicRewardVecEnv(make_vec_env("row", n_envs, 0, "sharded"), model, "ic")
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        venv.step(rng.integers(0, 5, n_envs))
    t = time.perf_counter()
    for _ in range(steps // n_envs):
        venv.step(rng.integers(0, 5, n_envs))
    dt = time.perf_counter() - t
    venv.close()
    return (steps // n_envs) * n_envs / dt


def ppo_steps_per_s(
    rep_path: Path, n_envs: int, steps: int, env: str = "row", extractor: str = "keypoints"
) -> float:
    """End-to-end PPO training steps per second (rollouts + reward + updates).

    Speed does not depend on the weights, so one Dif-VAR checkpoint serves every env.
    """
    from difvar.pipeline import default_sounds

    sounds = default_sounds(env)
    ensure_corpus(sounds)
    cfg = RLConfig(
        env=env,
        sounds=sounds,
        steps=steps,
        n_envs=n_envs,
        ppo=PPOConfig(extractor=extractor),  # type: ignore[arg-type]
    )
    with tempfile.TemporaryDirectory() as tmp:
        venv = VecMonitor(intrinsic_env(cfg, rep_path))
        model = make_ppo(cfg, venv, Path(tmp), "cpu")
        model.learn(cfg.ppo.n_steps * n_envs)  # warm-up: one rollout + update
        t = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        dt = time.perf_counter() - t
        venv.close()
    return steps / dt


def ms_per_action(model: DifVAR, rep_path: Path) -> dict[str, float]:
    """Median latency (ms) of one action with one thread: v^I_t from Dif-VAR, then the policy.

    v^S_g is computed once per episode (at the command); its cost is reported separately.
    """
    torch.set_num_threads(1)
    cfg = RLConfig(n_envs=1, vec_env="dummy")
    with tempfile.TemporaryDirectory() as tmp:
        venv = VecMonitor(intrinsic_env(cfg, rep_path))
        ppo = make_ppo(cfg, venv, Path(tmp), "cpu")
        raw = make_env("row")
        obs, _ = raw.reset(seed=0)
        times, rep_times, goal_times = [], [], []
        for i in range(600):
            t = time.perf_counter()
            with torch.inference_mode():
                v_goal = model.embed_sounds(torch.as_tensor(obs["goal_sound"][None])).numpy()
                t_goal = time.perf_counter()
                v_img = model.embed_images(torch.as_tensor(obs["image"][None])).numpy()
                t_rep = time.perf_counter()
                ppo.predict(
                    {
                        "image": obs["image"][None],
                        "robot": obs["robot"][None],
                        "v_image": v_img,
                        "v_goal": v_goal,
                    },
                    deterministic=True,
                )
            if i >= 100:
                times.append((time.perf_counter() - t_goal) * 1000)
                rep_times.append((t_rep - t_goal) * 1000)
                goal_times.append((t_goal - t) * 1000)
        venv.close()
        raw.close()
    return {
        "ms_per_action": statistics.median(times),
        "ms_difvar_image": statistics.median(rep_times),
        "ms_goal_sound_once_per_episode": statistics.median(goal_times),
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--rep", type=Path, help="Dif-VAR folder (default: untrained default-size model)"
    )
    ap.add_argument("--env-steps", type=int, default=3000)
    ap.add_argument("--ppo-steps", type=int, default=16384)
    ap.add_argument("--n-envs", type=int, default=RLConfig().n_envs)
    ap.add_argument("--ppo-envs", nargs="+", default=["row"], help="envs for PPO steps/s")
    ap.add_argument(
        "--extractors", nargs="+", default=["keypoints", "features"], help="policy extractors"
    )
    ap.add_argument("--out", type=Path, default=RESULTS / "throughput.json")
    args = ap.parse_args()
    ensure_corpus("wordset")
    with tempfile.TemporaryDirectory() as tmp:
        rep_path = args.rep
        if rep_path is None:
            rep_path = Path(tmp) / "rep.pt"
            m = DifVAR(RepModelConfig())
            m.set_centroids(torch.nn.functional.normalize(torch.randn(4, m.embed_dim), dim=1))
            save_representation(m, rep_path)
        model = load_representation(rep_path)
        torch.set_num_threads(RLConfig().torch_threads)
        res: dict[str, object] = {
            "env_steps_per_s_1proc": env_steps_per_s("row", args.env_steps),
            "env_reward_steps_per_s_4proc": vec_reward_steps_per_s(model, 4, args.env_steps * 2),
            f"env_reward_steps_per_s_{args.n_envs}proc": vec_reward_steps_per_s(
                model, args.n_envs, args.env_steps * 2
            ),
            **{
                f"ppo_train_steps_per_s_{env}_{ex}": ppo_steps_per_s(
                    rep_path, args.n_envs, args.ppo_steps, env, ex
                )
                for env in args.ppo_envs
                for ex in args.extractors
            },
            **ms_per_action(model, rep_path),
        }
    res = {k: round(v, 2) if isinstance(v, float) else v for k, v in res.items()}
    res["settings"] = {
        "image_size": 64,
        "n_envs_ppo": args.n_envs,
        "ppo": PPOConfig().model_dump(),
        "cpu_count": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
        "torch": torch.__version__,
        "note": "quiet machine; OMP_NUM_THREADS=1; torch threads 1 in the main process",
    }
    write_json(args.out, res)
    print(__import__("json").dumps(res, indent=2))


if __name__ == "__main__":
    main()

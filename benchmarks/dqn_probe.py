"""Does an off-policy learner with replay find Dif-VAR's reward where PPO does not? (SB3 DQN)

    python benchmarks/dqn_probe.py --run checkpoints/desk-mix-desk-onpath/policy \
        --out runs/dqn-desk [--steps 300000] [--gamma 0.95] [--tag desk]

The intrinsic reward is fixed while RL runs, so a learner that replays its transitions can use
a rare success many times. This trains SB3's DQN on a run's own setting (world, env options,
frozen Dif-VAR, intrinsic reward, and the ``features`` policy's extractor on ``[h^I, v^I, v^S_g,
M]`` with a (256, 256) Q head), uniform goals, and logs the training success per goal intent
over the last 100 episodes every ``--log-every`` steps. A probe beside the project's PPO, not a
method: nothing here is shipped. SB3 2.9's n-step returns do not take Dict observations, so the
targets are one-step.

Writes ``benchmarks/results/dqn_probe[_TAG].json`` (the log) and ``OUT/dqn.zip``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import DQN  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from difvar.methods.base import run_config  # noqa: E402
from difvar.representation.train import REP_FILE  # noqa: E402
from difvar.rl.policy import extractor_kwargs, extractor_width  # noqa: E402
from difvar.rl.train import intrinsic_env  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
WINDOW = 100  # episodes per intent in the success window
DQN_SETTINGS: dict[str, Any] = {
    "learning_rate": 1e-4,
    "buffer_size": 300_000,
    "learning_starts": 10_000,
    "batch_size": 256,
    "train_freq": 1,
    "gradient_steps": 2,
    "target_update_interval": 4000,
    "exploration_fraction": 0.25,
    "exploration_final_eps": 0.05,
}


class SuccessLog(BaseCallback):
    """Training success per goal intent (last ``WINDOW`` episodes) every ``every`` steps."""

    def __init__(self, n_intents: int, every: int) -> None:
        super().__init__()
        self.flags: dict[int, list[bool]] = {i: [] for i in range(n_intents)}
        self.every = every
        self.next = every
        self.points: list[dict[str, Any]] = []
        self.t0 = time.time()

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done:
                self.flags[int(info["goal"])].append(bool(info.get("is_success")))
        if self.num_timesteps >= self.next:
            self.next += self.every
            point = {
                "steps": int(self.num_timesteps),
                "steps_per_second": round(self.num_timesteps / (time.time() - self.t0), 1),
                "train_success": {
                    str(i): float(np.mean(f[-WINDOW:])) if f else None
                    for i, f in self.flags.items()
                },
            }
            self.points.append(point)
            print(point, flush=True)
        return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--run", type=Path, required=True, help="a flat policy folder (its setting)")
    ap.add_argument("--out", type=Path, required=True, help="folder for the DQN and its logs")
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--gamma", type=float, default=0.95)
    ap.add_argument("--log-every", type=int, default=20_000)
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    rl = run_config(args.run)
    venv = intrinsic_env(rl, args.run / REP_FILE, "original", "cpu")
    ppo = rl.ppo
    kwargs = extractor_kwargs(
        ppo.extractor, extractor_width(ppo), ppo.keypoints, ppo.scale_embeddings, ppo.frame_stack
    )
    model = DQN(
        "MultiInputPolicy",
        venv,
        gamma=args.gamma,
        policy_kwargs={**kwargs, "net_arch": [256, 256]},
        tensorboard_log=str(args.out / "tb"),
        device="cpu",
        seed=rl.seed,
        **DQN_SETTINGS,
    )
    log = SuccessLog(int(venv.get_attr("n_intents", [0])[0]), args.log_every)
    try:
        model.learn(args.steps, callback=log)
    finally:
        venv.close()
    model.save(args.out / "dqn.zip")
    res = {
        "run": str(args.run),
        "env": rl.env,
        "env_kwargs": rl.env_kwargs,
        "gamma": args.gamma,
        "dqn": DQN_SETTINGS,
        "points": log.points,
    }
    out = RESULTS / f"dqn_probe{'_' + args.tag if args.tag else ''}.json"
    write_json(out, res)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

"""Tiny RL budgets: tests train real policies of every method in seconds."""

from __future__ import annotations

from typing import Any

from difvar.config import PPOConfig, RLConfig

TINY_PPO = PPOConfig(n_steps=32, batch_size=32, n_epochs=1)


def tiny_rl(steps: int = 64, **fields: Any) -> RLConfig:
    """``steps`` PPO env steps on 2 in-process envs with 32-step rollouts, a checkpoint every 64
    steps; ``fields`` set more of the config (e.g. ``ppo``)."""
    settings = {"n_envs": 2, "vec_env": "dummy", "checkpoint_every": 64, "ppo": TINY_PPO}
    return RLConfig(steps=steps, **{**settings, **fields})

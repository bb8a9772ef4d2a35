"""Simulated command-following worlds (PyBullet, Gymnasium 1.x) and their registry."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from difvar.envs.base import DOMAINS, Camera, CommandEnv, load_bank
from difvar.envs.row import RowEnv

ENVS: dict[str, str] = {"row": "difvar.envs.row:RowEnv"}
GYM_IDS: dict[str, str] = {"row": "difvar/Row-v0"}

for _name, _entry in ENVS.items():
    if GYM_IDS[_name] not in gym.registry:
        gym.register(GYM_IDS[_name], entry_point=_entry, disable_env_checker=True)


def make_env(name: str, **kwargs: Any) -> CommandEnv:
    """Build a registered env by its short name (``row``, ...) with constructor kwargs."""
    if name not in ENVS:
        raise KeyError(f"unknown env {name!r}; known: {sorted(ENVS)}")
    module, cls = ENVS[name].split(":")
    import importlib

    return getattr(importlib.import_module(module), cls)(**kwargs)


__all__ = ["DOMAINS", "ENVS", "GYM_IDS", "Camera", "CommandEnv", "RowEnv", "load_bank", "make_env"]

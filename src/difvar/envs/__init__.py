"""Simulated command-following worlds (PyBullet, Gymnasium 1.x) and their registry.

:mod:`.base` holds what every world shares (goal sounds, sound triggers, the camera, the
observation convention), :mod:`.bullet` the quiet PyBullet import, :mod:`.assets` the generated
robots and the URDF writer. The worlds: :mod:`.row` (Row), :mod:`.row_real` (Row-real),
:mod:`.desk` and :mod:`.home` (packages). :data:`ENVS` names each world's class,
:func:`make_env` builds one.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from difvar.envs.base import DOMAINS, VOICES, Camera, CommandEnv, default_voices, load_bank
from difvar.envs.row import RowEnv

ENVS: dict[str, str] = {
    "row": "difvar.envs.row:RowEnv",
    "desk": "difvar.envs.desk:DeskEnv",
    "home": "difvar.envs.home:HomeEnv",
    "row-real": "difvar.envs.row_real:RowRealEnv",
}
GYM_IDS: dict[str, str] = {
    "row": "difvar/Row-v0",
    "desk": "difvar/Desk-v0",
    "home": "difvar/Home-v0",
    "row-real": "difvar/RowReal-v0",
}

for _name, _entry in ENVS.items():
    if GYM_IDS[_name] not in gym.registry:
        gym.register(GYM_IDS[_name], entry_point=_entry, disable_env_checker=True)


def env_class(name: str) -> type[CommandEnv]:
    """The class of a registered env (``row``, ``desk``, ...), without building one."""
    if name not in ENVS:
        raise KeyError(f"unknown env {name!r}; known: {sorted(ENVS)}")
    module, cls = ENVS[name].split(":")
    import importlib

    return getattr(importlib.import_module(module), cls)


def make_env(name: str, **kwargs: Any) -> CommandEnv:
    """Build a registered env by its short name (``row``, ...) with constructor kwargs."""
    return env_class(name)(**kwargs)


__all__ = [
    "DOMAINS",
    "VOICES",
    "ENVS",
    "GYM_IDS",
    "Camera",
    "CommandEnv",
    "RowEnv",
    "default_voices",
    "env_class",
    "load_bank",
    "make_env",
]

"""Loading SB3 policies saved under the observation keys of earlier difvar versions.

The task-reward baselines (E2E, ANR, Oracle) once saw the goal command as ``sound`` and the goal
intent as ``intent``; the envs and :class:`~difvar.methods.task_reward.TaskObsVecEnv` now call them
``goal_sound`` and ``goal_intent`` (:data:`RENAMED_OBS_KEYS`). A saved policy zip stores its
observation space, and SB3 builds the network from it, so :func:`load_ppo` loads such a policy
with its space renamed; the weights do not depend on the keys' names. Dif-VAR's policies see
``v_goal`` / ``v_image`` and never had those keys: for them it is SB3's ``load``.
"""

from __future__ import annotations

import base64
import json
import zipfile
from pathlib import Path
from typing import Any, TypeVar

import cloudpickle
import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm

RENAMED_OBS_KEYS = {"sound": "goal_sound", "intent": "goal_intent"}

Algo = TypeVar("Algo", bound=BaseAlgorithm)


def saved_observation_space(path: str | Path) -> gym.Space | None:
    """The observation space stored in an SB3 zip (None when it stores none)."""
    p = Path(path)
    if not p.is_file() and p.with_name(p.name + ".zip").is_file():
        p = p.with_name(p.name + ".zip")  # SB3 accepts the path without its suffix
    with zipfile.ZipFile(p) as archive:
        entry = json.loads(archive.read("data").decode()).get("observation_space")
    serialized = entry.get(":serialized:") if isinstance(entry, dict) else None
    return cloudpickle.loads(base64.b64decode(serialized.encode())) if serialized else None


def renamed_observation_space(space: gym.Space) -> gym.Space:
    """``space`` with the keys of :data:`RENAMED_OBS_KEYS` renamed (the same object when it
    has none of them)."""
    if not isinstance(space, gym.spaces.Dict) or not set(space.spaces) & set(RENAMED_OBS_KEYS):
        return space
    return gym.spaces.Dict({RENAMED_OBS_KEYS.get(k, k): v for k, v in space.spaces.items()})


def load_ppo(cls: type[Algo], path: str | Path, **kwargs: Any) -> Algo:
    """``cls.load(path, **kwargs)`` for a policy saved under today's or the earlier keys."""
    saved = saved_observation_space(path)
    space = renamed_observation_space(saved) if saved is not None else None
    if space is not None and space is not saved:
        kwargs["custom_objects"] = {
            **(kwargs.get("custom_objects") or {}),
            "observation_space": space,
        }
    return cls.load(path, **kwargs)

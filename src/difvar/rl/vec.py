"""Vectorised env construction (SB3 VecEnvs of difvar envs), with one thread per worker."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from difvar.utils import limit_threads


def _env_fn(name: str, kwargs: dict[str, Any], seed: int, worker: bool) -> Callable[[], gym.Env]:
    def make() -> gym.Env:
        if worker:
            limit_threads(1)
        from difvar.envs import make_env

        env = make_env(name, **kwargs)
        env.reset(seed=seed)
        return env

    return make


def make_vec_env(
    name: str,
    n_envs: int,
    seed: int = 0,
    kind: str = "subproc",
    env_kwargs: dict[str, Any] | None = None,
    per_env_kwargs: list[dict[str, Any]] | None = None,
) -> VecEnv:
    """``n_envs`` copies of env ``name`` in subprocesses (``kind="subproc"``) or in-process.

    ``per_env_kwargs[i]`` updates env i's kwargs (e.g. a fixed goal intent for evaluation).
    Each env is seeded ``seed + i``; workers use one BLAS/torch thread.
    """
    kw = dict(env_kwargs or {})
    fns = [
        _env_fn(name, {**kw, **(per_env_kwargs[i] if per_env_kwargs else {})}, seed + i, kind == "subproc")
        for i in range(n_envs)
    ]
    venv: VecEnv
    if kind == "subproc" and n_envs > 1:
        venv = SubprocVecEnv(fns, start_method="forkserver")
    elif kind in ("subproc", "dummy"):
        venv = DummyVecEnv(fns)
    else:
        raise ValueError(f"vec_env kind must be 'subproc' or 'dummy', got {kind!r}")
    venv.seed(seed)
    return venv

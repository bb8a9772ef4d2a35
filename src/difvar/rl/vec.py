"""Vectorised envs: SB3 VecEnvs of difvar envs, and a sharded one for few-core machines.

``SubprocVecEnv`` runs one process per env. On a 2-core machine 8 processes plus the learner
spend much of their time in context switches and pipe wake-ups. :class:`ShardedVecEnv` runs
``n_workers`` processes (default: the number of cores), each stepping a ``DummyVecEnv`` of its
share of the envs, so one message per worker and step crosses a pipe, and the auto-reset,
``terminal_observation`` and ``TimeLimit.truncated`` semantics are SB3's own.
:func:`run_env_kwargs` spells a run's env kwargs once; :func:`goal_vec_env` builds envs with
fixed goal intents (evaluation, the hierarchy's sub-policies).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from difvar.config import RLConfig
from difvar.utils import limit_threads


def _shard_worker(remote: Connection, parent: Connection, fns: CloudpickleWrapper) -> None:
    parent.close()
    limit_threads(1)
    venv = DummyVecEnv(fns.var)
    try:
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                venv.step_async(data)
                remote.send(venv.step_wait())
            elif cmd == "reset":
                seeds, options = data
                for i, s in enumerate(seeds):
                    venv._seeds[i] = s  # noqa: SLF001 - SB3's own seeding hook
                if options is not None:
                    venv._options = list(options)  # noqa: SLF001
                remote.send((venv.reset(), venv.reset_infos))
            elif cmd == "spaces":
                remote.send((venv.observation_space, venv.action_space, venv.num_envs))
            elif cmd == "get_attr":
                remote.send(venv.get_attr(data[0], data[1]))
            elif cmd == "set_attr":
                remote.send(venv.set_attr(data[0], data[1], data[2]))
            elif cmd == "env_method":
                name, args, kwargs, idx = data
                remote.send(venv.env_method(name, *args, indices=idx, **kwargs))
            elif cmd == "is_wrapped":
                remote.send(venv.env_is_wrapped(data[0], data[1]))
            elif cmd == "render":
                remote.send(venv.get_images())
            elif cmd == "close":
                venv.close()
                remote.close()
                break
    except (EOFError, KeyboardInterrupt):
        venv.close()


class ShardedVecEnv(VecEnv):
    """``len(env_fns)`` envs in ``n_workers`` subprocesses, a ``DummyVecEnv`` shard in each.

    Dict observations are concatenated along the env axis; infos keep env order.
    """

    def __init__(
        self,
        env_fns: list[Callable[[], gym.Env]],
        n_workers: int | None = None,
        start_method: str = "forkserver",
    ) -> None:
        n = len(env_fns)
        n_workers = max(1, min(n, n_workers or os.cpu_count() or 1))
        bounds = np.linspace(0, n, n_workers + 1).astype(int)
        self._slices = [
            slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=False)
        ]
        ctx = mp.get_context(start_method)
        self.remotes, self.processes = [], []
        for sl in self._slices:
            local, remote = ctx.Pipe()
            proc = ctx.Process(
                target=_shard_worker,
                args=(remote, local, CloudpickleWrapper(env_fns[sl])),
                daemon=True,
            )
            proc.start()
            remote.close()
            self.remotes.append(local)
            self.processes.append(proc)
        self.remotes[0].send(("spaces", None))
        obs_space, act_space, _ = self.remotes[0].recv()
        self.closed = False
        self.waiting = False
        super().__init__(n, obs_space, act_space)

    def _owner(self, indices: Any) -> list[tuple[int, list[int], list[int]]]:
        """(worker, global indices, local indices) for the requested env indices."""
        idx = self._get_indices(indices)
        out = []
        for w, sl in enumerate(self._slices):
            mine = [i for i in idx if sl.start <= i < sl.stop]
            if mine:
                out.append((w, mine, [i - sl.start for i in mine]))
        return out

    @staticmethod
    def _cat_obs(parts: Sequence[Any]) -> Any:
        if isinstance(parts[0], dict):
            return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        return np.concatenate(parts)

    def step_async(self, actions: np.ndarray) -> None:
        for remote, sl in zip(self.remotes, self._slices, strict=False):
            remote.send(("step", actions[sl]))
        self.waiting = True

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        results = [remote.recv() for remote in self.remotes]
        self.waiting = False
        obs, rews, dones, infos = zip(*results, strict=False)
        return (
            self._cat_obs(obs),
            np.concatenate(rews),
            np.concatenate(dones),
            [i for part in infos for i in part],
        )

    def reset(self) -> Any:
        for remote, sl in zip(self.remotes, self._slices, strict=False):
            remote.send(("reset", (self._seeds[sl], self._options[sl])))
        results = [remote.recv() for remote in self.remotes]
        obs, infos = zip(*results, strict=False)
        self.reset_infos = [i for part in infos for i in part]
        self._reset_seeds()
        self._reset_options()
        return self._cat_obs(obs)

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                remote.recv()
        for remote in self.remotes:
            remote.send(("close", None))
        for proc in self.processes:
            proc.join()
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        for remote in self.remotes:
            remote.send(("render", None))
        return [img for remote in self.remotes for img in remote.recv()]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        out: list[Any] = []
        for w, _, local in self._owner(indices):
            self.remotes[w].send(("get_attr", (attr_name, local)))
            out.extend(self.remotes[w].recv())
        return out

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for w, _, local in self._owner(indices):
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
            self.remotes[w].recv()

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        out: list[Any] = []
        for w, _, local in self._owner(indices):
            self.remotes[w].send(("env_method", (method_name, method_args, method_kwargs, local)))
            out.extend(self.remotes[w].recv())
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        out: list[bool] = []
        for w, _, local in self._owner(indices):
            self.remotes[w].send(("is_wrapped", (wrapper_class, local)))
            out.extend(self.remotes[w].recv())
        return out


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
    """``n_envs`` copies of env ``name``.

    ``kind``: ``"sharded"`` (few worker processes, several envs each; fastest on few cores),
    ``"subproc"`` (one process per env) or ``"dummy"`` (in-process).

    ``per_env_kwargs[i]`` updates env i's kwargs (e.g. a fixed goal intent for evaluation).
    Each env is seeded ``seed + i``; workers use one BLAS/torch thread.
    """
    kw = dict(env_kwargs or {})
    fns = [
        _env_fn(
            name, {**kw, **(per_env_kwargs[i] if per_env_kwargs else {})}, seed + i, kind != "dummy"
        )
        for i in range(n_envs)
    ]
    venv: VecEnv
    if kind == "sharded" and n_envs > 1:
        venv = ShardedVecEnv(fns)
    elif kind == "subproc" and n_envs > 1:
        venv = SubprocVecEnv(fns, start_method="forkserver")
    elif kind in ("subproc", "sharded", "dummy"):
        venv = DummyVecEnv(fns)
    else:
        raise ValueError(f"vec_env kind must be 'sharded', 'subproc' or 'dummy', got {kind!r}")
    venv.seed(seed)
    return venv


def run_env_kwargs(
    cfg: RLConfig, domain: str, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The env kwargs of a run: its sound set and image size in ``domain``, then the config's
    ``env_kwargs`` and ``overrides`` (kwargs kept out of the saved config, e.g. arrays)."""
    return {
        "sounds": cfg.sounds,
        "domain": domain,
        "image_size": cfg.image_size,
        **cfg.env_kwargs,
        **(overrides or {}),
    }


def goal_vec_env(
    name: str,
    goals: list[int],
    seed: int,
    env_kwargs: dict[str, Any],
    *,
    n_envs: int | None = None,
    kind: str = "dummy",
) -> VecEnv:
    """``n_envs`` envs (default one per goal) whose goal intents are fixed: env i always
    poses ``goals[i % len(goals)]`` (evaluation per intent, the hierarchy's sub-policies)."""
    n = len(goals) if n_envs is None else n_envs
    per_env = [{"goal_intent": goals[i % len(goals)]} for i in range(n)]
    return make_vec_env(name, n, seed, kind, env_kwargs, per_env)


def rewrite_terminal_observations(
    infos: list[dict[str, Any]],
    done_idx: np.ndarray,
    final: Callable[[int, dict[str, np.ndarray]], dict[str, np.ndarray]],
) -> None:
    """Put each finished env's final observation into a wrapper's observation space.

    On the step an episode ends the VecEnv has already reset that env, and SB3 bootstraps a
    truncated episode from ``infos[i]["terminal_observation"]``: a wrapper that changes the
    observations replaces it by ``final(i, terminal_observation)`` for every ``i`` in
    ``done_idx``.
    """
    for i in done_idx:
        infos[i]["terminal_observation"] = final(int(i), infos[i]["terminal_observation"])

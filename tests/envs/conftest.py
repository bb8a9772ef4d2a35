"""Fixtures of the env tests: a tiny spoken corpus, a factory of envs, the worlds to check.

``env_sounds`` builds a corpus with 5 intents once per session in ``DIFVAR_DATA/sounds/`` (each
world takes its first M intents in order). ``make_world`` builds envs on it and closes them after
the test; ``world`` parametrizes a check over the four worlds (see ``test_worlds.py``), with
what each one promises (:class:`WorldSpec`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from difvar.envs import CommandEnv, make_env

ENV_SOUNDS = "env-test-sounds"
ENV_INTENTS = ("lamp on", "lamp off", "tv on", "tv off", "pillow")


def _row_state(env: Any) -> np.ndarray:
    from difvar.envs import row

    return 2 * (env.gripper_xy - row.WORKSPACE_LO) / (row.WORKSPACE_HI - row.WORKSPACE_LO) - 1


def _row_real_state(env: Any) -> np.ndarray:
    from difvar.envs import row_real as rr

    xy = 2 * (env.gripper_xy - rr.WORKSPACE_LO) / (rr.WORKSPACE_HI - rr.WORKSPACE_LO) - 1
    return np.r_[xy, 1.0 if env.yaw > 0 else -1.0]


def _desk_state(env: Any) -> np.ndarray:
    from difvar.envs import desk

    xyz = np.clip(2 * (env.tip_position() - desk.WS_LO) / (desk.WS_HI - desk.WS_LO) - 1, -1, 1)
    return np.r_[xyz, 2 * env.mechanics.opening / desk.GRIPPER.max_opening - 1]


@dataclass(frozen=True)
class WorldSpec:
    """What a world promises: its defaults, and how to check it on a small budget.

    ``robot_state(env)`` is the exact expected robot state M_t (None: noisy, checked in the
    world's own tests); ``kwargs`` are constructor arguments for the checks (Home: three floor
    plans, each plan's analysis costs about a second). Every world's episode runs to
    ``episode_length`` (Home's ``end_at_success`` is tested in its own file).
    """

    name: str
    episode_length: int
    n_actions: int
    robot_dim: int
    robot_state: Callable[[Any], np.ndarray] | None
    succeeds_at_end: bool = False
    explores_empty: bool = True
    shows_success: bool = True
    solver_episodes: int = 8
    kwargs: dict[str, Any] = field(default_factory=dict)


WORLDS = {
    "row": WorldSpec("row", 20, 5, 2, _row_state, solver_episodes=12),
    "desk": WorldSpec("desk", 100, 9, 4, _desk_state, explores_empty=False),
    "home": WorldSpec(
        "home", 50, 8, 81, None, shows_success=False, solver_episodes=10,
        kwargs={"floor_plans": (201, 202, 203)},
    ),
    "row-real": WorldSpec("row-real", 40, 6, 3, _row_real_state, succeeds_at_end=True),
}  # fmt: skip


@pytest.fixture(scope="session")
def env_sounds(data_root: Path) -> str:
    """The name of the env tests' corpus (5 spoken intents, 3 espeak-ng persons, 1 take)."""
    from difvar.audio.corpora import SpeechCorpusSpec, build_speech_corpus

    out = data_root / "sounds" / ENV_SOUNDS
    if not (out / "manifest.csv").is_file():
        spec = SpeechCorpusSpec(
            name=ENV_SOUNDS, intents=ENV_INTENTS, phrases={i: (i,) for i in ENV_INTENTS}
        )
        build_speech_corpus(spec, out, n_espeak=3, takes=1, jobs=1, progress=False)
    return ENV_SOUNDS


@pytest.fixture()
def make_world(env_sounds: str) -> Iterator[Callable[..., CommandEnv]]:
    """``make_world(name, **kwargs)``: an env on the test corpus, closed after the test."""
    made: list[CommandEnv] = []

    def make(name: str, **kwargs: Any) -> CommandEnv:
        env = make_env(name, sounds=env_sounds, **kwargs)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()


@pytest.fixture(params=list(WORLDS))
def world(request: pytest.FixtureRequest) -> WorldSpec:
    """Each of the four worlds in turn."""
    return WORLDS[request.param]


def _clip_index(bank: Any, sound: np.ndarray) -> int | None:
    hit = np.flatnonzero((bank.features == sound).all(axis=(1, 2)))
    if len(hit):
        return int(hit[0])
    assert not sound.any(), "a sound that is neither silence nor a clip of the bank"
    return None


@pytest.fixture(scope="session")
def clip_index() -> Callable[[Any, np.ndarray], int | None]:
    """``clip_index(bank, sound)``: the index of ``sound`` ``(l, m)`` among ``bank.features``
    (exact match), None when it is silence; fails when the sound is neither."""
    return _clip_index

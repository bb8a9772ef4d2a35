"""Shared fixtures: a tiny real wordset (a few TTS voices), tiny pairs and a tiny Dif-VAR.

Everything runs the real code on small budgets; ``DIFVAR_DATA`` points at a session folder so
tests never touch the user's ``data/``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
# numba (librosa's pitch tracker) compiles into a fresh cache per session: a stale or
# half-written cache next to the installed package has crashed librosa.yin here
os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="difvar-numba-"))


@pytest.fixture(scope="session")
def data_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("difvar-data")
    os.environ["DIFVAR_DATA"] = str(root)
    return root


@pytest.fixture(scope="session")
def wordset(data_root: Path) -> Path:
    """The wordset with all flite/festival voices and 5 espeak-ng persons, 1 take each."""
    from difvar.audio import build_corpus

    return build_corpus(
        "wordset", data_root / "sounds" / "wordset", n_espeak=5, takes=1, jobs=1, progress=False
    )


@pytest.fixture(scope="session")
def row_pairs(wordset: Path):
    from difvar.envs import make_env
    from difvar.representation import collect_pairs

    env = make_env("row")
    try:
        return collect_pairs(env, 400, seed=0, steps_per_episode=10, progress=False)
    finally:
        env.close()


@pytest.fixture(scope="session")
def tiny_rep(row_pairs, wordset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from difvar.audio import SoundBank
    from difvar.config import RepTrainConfig
    from difvar.representation import train_representation

    out = tmp_path_factory.mktemp("rep")
    bank = SoundBank(wordset, "unseen")
    train_representation(
        row_pairs,
        RepTrainConfig(epochs=3, batch_size=64),
        out,
        (bank.features, bank.labels),
        progress=False,
    )
    return out


@pytest.fixture(scope="session")
def tiny_run(tiny_rep: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A Dif-VAR (F) run trained for a few hundred PPO steps."""
    from difvar.config import PPOConfig, RLConfig
    from difvar.methods import get_method

    run = tmp_path_factory.mktemp("run")
    cfg = RLConfig(
        steps=128, n_envs=2, vec_env="dummy", ppo=PPOConfig(n_steps=32, batch_size=32, n_epochs=1)
    )
    get_method("difvar-flat").train(cfg, run, rep=tiny_rep, progress=False)
    return run

"""A simulated non-expert who gives image-sound pairs in a new domain (for experiments).

The "user" looks at a task object (or at nothing) and says what it is with a voice never
heard in training: the camera image is saved as ``pair_NNNN.png`` next to the spoken clip
``pair_NNNN.wav`` (a recording of an unseen speaker; silence when looking at nothing). The
folder holds no intent labels. What the user meant is written beside the folder, in
``<FOLDER>.simulator-key.json``, for the simulator alone (to pose RL goals from the user's own
recordings and to analyse results); the learner never reads it.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np
import soundfile as sf

from difvar.envs import make_env
from difvar.envs.base import CommandEnv
from difvar.utils import PathLike, read_json, write_json

EMPTY_FRACTION = 0.2  # share of "nothing here" pairs a user gives
MAX_TRIES = 400  # exploration steps to find a view of the wanted intent
SILENCE_SECONDS = 1.0


def key_path(folder: PathLike) -> Path:
    """Where the simulator's answer key of a user folder lives (beside, not inside, it)."""
    f = Path(folder)
    return f.parent / f"{f.name}.simulator-key.json"


def collect_user_pairs(
    env_name: str,
    out: PathLike,
    labels: int,
    *,
    domain: str = "unseen",
    sounds: str | None = None,
    seed: int = 0,
    negatives: bool = False,
    env_kwargs: dict[str, Any] | None = None,
) -> Path:
    """Write ``labels`` user pairs from ``domain`` into the folder ``out``.

    Each pair's intent is drawn uniformly (an empty view with chance ``EMPTY_FRACTION``) and
    said by a random unseen speaker of the domain's sound set.

    Args:
        negatives: also write ``pair_NNNN.neg.wav``, a sound of another intent (what VAR's
            triplet fine-tuning asks of a user).
    """
    if labels < 1:
        raise ValueError(f"labels must be >= 1, got {labels}")
    rng = np.random.default_rng(seed)
    env = _user_env(env_name, domain, sounds, env_kwargs)
    try:
        # drawn lazily: each pair's intent comes from the stream after the previous pair's view
        plan = (
            (
                env.empty_intent
                if rng.random() < EMPTY_FRACTION
                else int(rng.integers(env.n_intents)),
                None,
            )
            for _ in range(labels)
        )
        return _write_pairs(env, env_name, domain, Path(out), plan, rng, seed, negatives)
    finally:
        env.close()


def collect_person_pairs(
    env_name: str,
    out: PathLike,
    recordings: Sequence[tuple[int, PathLike]],
    empty: int,
    *,
    domain: str = "original",
    sounds: str | None = None,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
) -> Path:
    """One person's teaching session: each of their ``recordings`` (intent id, WAV) once, said
    while the robot looks at that intent, plus ``empty`` silent "nothing here" views; in a
    random order, into the folder ``out`` (same layout and answer key as
    :func:`collect_user_pairs`)."""
    if not recordings:
        raise ValueError("a person's session needs at least one recording")
    rng = np.random.default_rng(seed)
    env = _user_env(env_name, domain, sounds, env_kwargs)
    try:
        plan = [(int(i), Path(w)) for i, w in recordings] + [(env.empty_intent, None)] * empty
        bad = sorted({i for i, _ in plan if not 0 <= i <= env.n_intents})
        if bad:
            raise ValueError(f"{env_name} has intents 0..{env.n_intents - 1}; got {bad}")
        order = rng.permutation(len(plan))
        return _write_pairs(
            env, env_name, domain, Path(out), [plan[k] for k in order], rng, seed, False
        )
    finally:
        env.close()


def _user_env(
    env_name: str, domain: str, sounds: str | None, env_kwargs: dict[str, Any] | None
) -> CommandEnv:
    kw = dict(env_kwargs or {})
    if sounds:
        kw["sounds"] = sounds
    return make_env(env_name, domain=domain, **kw)


def _find_view(env: CommandEnv, want: int, rng: np.random.Generator, env_name: str) -> np.ndarray:
    """Explore until the view shows intent ``want``; its image ``(3, H, W)`` uint8."""
    for tries in range(MAX_TRIES):
        if tries and tries % 20 == 0:
            env.reset(seed=int(rng.integers(2**31)))
        obs, info = env.exploration_step(rng)
        if info["view_intent"] == want:
            return obs["image"]
    raise RuntimeError(f"{env_name}: no view of intent {want} after {MAX_TRIES} exploration steps")


def _write_pairs(
    env: CommandEnv,
    env_name: str,
    domain: str,
    folder: Path,
    plan: Iterable[tuple[int, Path | None]],
    rng: np.random.Generator,
    seed: int,
    negatives: bool,
) -> Path:
    """Write one pair per ``(intent, recording)`` of ``plan`` (recording ``None``: a random
    unseen speaker's clip of the intent, silence for an empty view) and the answer key."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    bank = env.bank
    sr = 16000
    key: list[dict[str, Any]] = []
    env.reset(seed=seed)
    for k, (want, recording) in enumerate(plan):
        image = _find_view(env, want, rng, env_name)
        name = f"pair_{k:04d}"
        imageio.imwrite(folder / f"{name}.png", image.transpose(1, 2, 0))
        clip = None
        if recording is not None:
            clip = str(recording)
            shutil.copyfile(recording, folder / f"{name}.wav")
        elif want == env.empty_intent:
            sf.write(folder / f"{name}.wav", np.zeros(int(sr * SILENCE_SECONDS), np.float32), sr)
        else:
            clip = bank.paths[bank.sample_index(want, rng)]
            shutil.copyfile(Path(bank.root) / clip, folder / f"{name}.wav")
        if negatives:
            other = (
                int((want + 1 + rng.integers(env.n_intents - 1)) % env.n_intents)
                if want < env.n_intents
                else int(rng.integers(env.n_intents))
            )
            shutil.copyfile(
                Path(bank.root) / bank.paths[bank.sample_index(other, rng)],
                folder / f"{name}.neg.wav",
            )
        key.append({"name": name, "intent": int(want), "clip": clip})
        env.reset(seed=int(rng.integers(2**31)))
    write_json(
        key_path(folder),
        {
            "env": env_name,
            "domain": domain,
            "sounds": env.sounds,
            "n_intents": env.n_intents,
            "intent_names": list(env.intent_names),
            "pairs": key,
        },
    )
    return folder


def goal_sounds_from_key(
    folder: PathLike, pair_names: list[str], sounds: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """The simulator's view of which user sounds mean which intent: ``(mfcc, intent ids)``.

    ``None`` when the folder has no simulator key (a real user's folder).
    """
    kp = key_path(folder)
    if not kp.is_file():
        return None
    key = {p["name"]: p["intent"] for p in read_json(kp)["pairs"]}
    labels = np.array([key.get(n, -1) for n in pair_names], dtype=np.int64)
    return sounds, labels

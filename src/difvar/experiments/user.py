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
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np
import soundfile as sf

from difvar.envs import make_env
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

    Args:
        negatives: also write ``pair_NNNN.neg.wav``, a sound of another intent (what VAR's
            triplet fine-tuning asks of a user).
    """
    if labels < 1:
        raise ValueError(f"labels must be >= 1, got {labels}")
    kw = dict(env_kwargs or {})
    if sounds:
        kw["sounds"] = sounds
    env = make_env(env_name, domain=domain, **kw)
    folder = Path(out)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    bank = env.bank
    sr = 16000
    key: list[dict[str, Any]] = []
    env.reset(seed=seed)
    try:
        for k in range(labels):
            want = (
                env.empty_intent
                if rng.random() < EMPTY_FRACTION
                else int(rng.integers(env.n_intents))
            )
            for tries in range(MAX_TRIES):
                if tries and tries % 20 == 0:
                    env.reset(seed=int(rng.integers(2**31)))
                obs, info = env.exploration_step(rng)
                if info["view_intent"] == want:
                    break
            else:
                raise RuntimeError(
                    f"{env_name}: no view of intent {want} after {MAX_TRIES} exploration steps"
                )
            name = f"pair_{k:04d}"
            imageio.imwrite(folder / f"{name}.png", obs["image"].transpose(1, 2, 0))
            clip = None
            if want == env.empty_intent:
                sf.write(
                    folder / f"{name}.wav", np.zeros(int(sr * SILENCE_SECONDS), np.float32), sr
                )
            else:
                idx = bank.sample_index(want, rng)
                clip = bank.paths[idx]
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
    finally:
        env.close()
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

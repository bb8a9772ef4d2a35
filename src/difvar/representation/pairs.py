"""Visual-audio pairs (I, S, y) in HDF5, and their collection from an environment.

File layout (h5py, chunked, gzip):

* ``images``  ``(N, 3, n, n)`` uint8 — camera views I;
* ``sounds``  ``(N, l, m)`` float32 — MFCC S of the sound heard with the view (zeros = none);
* ``intents`` ``(N,)`` int16 — y, with M = the empty intent;
* ``empty``   ``(N,)`` bool — S = 0;
* ``episode`` ``(N,)`` int32 — scene layout index (held-out splits are made by episode);
* attributes: env, sounds, domain, n_intents, intent_names, seed, created.

A save builds the HDF5 file in memory and writes its bytes with one atomic replace, so a full
disk is a plain ``OSError`` (HDF5 itself crashed on one) and a kill leaves at most a hidden
temporary file, which the next save of the same path removes.
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from difvar.audio.features import is_silence
from difvar.utils import PathLike, atomic_path, remove_stale_temps

# Attributes that pairs files written before their option lack, read as the option's default.
ATTRIBUTE_DEFAULTS: dict[str, object] = {"near_miss": 0.0, "word_bins": 0, "env_kwargs": "{}"}


@dataclass
class PairData:
    """Pairs held in memory. Shapes as in the module docstring."""

    images: np.ndarray
    sounds: np.ndarray
    intents: np.ndarray
    empty: np.ndarray
    episode: np.ndarray
    attrs: dict[str, object]

    def __len__(self) -> int:
        return len(self.intents)

    @property
    def n_intents(self) -> int:
        return int(self.attrs["n_intents"])

    def subset(self, idx: np.ndarray) -> PairData:
        return PairData(
            self.images[idx],
            self.sounds[idx],
            self.intents[idx],
            self.empty[idx],
            self.episode[idx],
            dict(self.attrs),
        )

    @staticmethod
    def concat(parts: list[PairData]) -> PairData:
        return PairData(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("images", "sounds", "intents", "empty", "episode")
            ),
            attrs=dict(parts[0].attrs),
        )


def save_pairs(path: PathLike, data: PairData) -> None:
    """Write pairs to HDF5 atomically (see the module docstring); removes stale temporaries."""
    n = len(data)
    remove_stale_temps(path)
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        chunk = max(1, min(n, 256))
        for name in ("images", "sounds"):
            array = getattr(data, name)
            f.create_dataset(
                name,
                data=array,
                chunks=(chunk, *array.shape[1:]),
                compression="gzip",
                compression_opts=4,
            )
        f.create_dataset("intents", data=data.intents.astype(np.int16))
        f.create_dataset("empty", data=data.empty.astype(bool))
        f.create_dataset("episode", data=data.episode.astype(np.int32))
        for k, v in data.attrs.items():
            f.attrs[k] = v
    with atomic_path(path, suffix=".h5") as tmp, tmp.open("wb") as out:
        out.write(buf.getbuffer())
        out.flush()


def load_pairs(path: PathLike) -> PairData:
    """Read a pairs file; the error names the file and the missing dataset."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: pairs file not found (make one with `difvar collect`)")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise ValueError(
            f"{p}: unreadable pairs file (truncated or not HDF5: {exc}); "
            "collect it again with `difvar collect`"
        ) from exc
    with f:
        missing = [k for k in ("images", "sounds", "intents", "empty") if k not in f]
        if missing:
            raise ValueError(f"{p}: not a difvar pairs file (missing datasets {missing})")
        n = len(f["intents"])
        try:
            episode = f["episode"][:] if "episode" in f else np.arange(n, dtype=np.int32)
            attrs = {
                k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in f.attrs.items()
            }
            data = PairData(
                f["images"][:],
                f["sounds"][:].astype(np.float32),
                f["intents"][:].astype(np.int64),
                f["empty"][:].astype(bool),
                episode.astype(np.int64),
                attrs,
            )
        except OSError as exc:
            raise ValueError(
                f"{p}: damaged pairs file ({exc}); collect it again with `difvar collect`"
            ) from exc
    if "n_intents" not in data.attrs:
        data.attrs["n_intents"] = int(data.intents.max())
    bad = data.empty != is_silence(data.sounds)
    if bad.any():
        raise ValueError(
            f"{p}: {int(bad.sum())} pairs have an 'empty' flag that disagrees with S = 0"
        )
    return data


def collect_pairs(
    env: object, n: int, seed: int = 0, steps_per_episode: int = 10, progress: bool = True
) -> PairData:
    """Collect ``n`` pairs from ``env`` with its exploration policy.

    Each scene layout (``env.reset``) is visited at ``steps_per_episode`` exploration states;
    the pair is (camera image, the sound the env emits there, the intent of the view).
    Empty-intent views are kept with S = 0 and y = M.
    """
    from rich.progress import Progress

    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)  # type: ignore[attr-defined]
    images = np.empty((n, *obs["image"].shape), np.uint8)
    sounds = np.empty((n, *obs["goal_sound"].shape), np.float32)
    intents = np.empty(n, np.int64)
    episode = np.empty(n, np.int64)
    ep = 0
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("collecting pairs", total=n)
        for i in range(n):
            if i and i % steps_per_episode == 0:
                ep += 1
                env.reset(seed=int(rng.integers(2**31)))  # type: ignore[attr-defined]
            o, info = env.exploration_step(rng)  # type: ignore[attr-defined]
            images[i], sounds[i], intents[i], episode[i] = (
                o["image"],
                info["current_sound"],
                info["view_intent"],
                ep,
            )
            if i % 100 == 0:
                bar.update(task, completed=i)
    empty = is_silence(sounds)
    attrs: dict[str, object] = {
        "env": type(env).__name__,
        "sounds": getattr(env, "sounds", ""),
        "domain": getattr(env, "domain", ""),
        "n_intents": int(env.n_intents),  # type: ignore[attr-defined]
        "intent_names": list(env.intent_names),  # type: ignore[attr-defined]
        "seed": seed,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    return PairData(images, sounds, intents, empty, episode, attrs)


def pairs_info(path: PathLike) -> dict[str, object]:
    """A pairs file's attributes plus ``n`` and ``image_size``, without reading its arrays; an
    attribute that files from before its option lack reads as its default
    (:data:`ATTRIBUTE_DEFAULTS`).

    Raises the same one-line errors as :func:`load_pairs` for a missing or unreadable file.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: pairs file not found (make one with `difvar collect`)")
    try:
        with h5py.File(p, "r") as f:
            if "images" not in f or "intents" not in f:
                raise ValueError(f"{p}: not a difvar pairs file (no images / intents)")
            info = dict(ATTRIBUTE_DEFAULTS)
            info.update(
                {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in f.attrs.items()}
            )
            info["n"] = int(len(f["intents"]))
            info["image_size"] = int(f["images"].shape[-1])
    except OSError as exc:
        raise ValueError(
            f"{p}: unreadable pairs file (truncated or not HDF5: {exc}); "
            "collect it again with `difvar collect`"
        ) from exc
    return info


def pairs_differences(path: PathLike, want: dict[str, object]) -> list[str]:
    """How the pairs file at ``path`` differs from the collection ``want`` describes (keys:
    attribute names, ``env_option`` for the world's options as sorted JSON): one line
    ``"--key: held (in path) vs wanted"`` per difference, empty when it holds those pairs.

    Raises the errors of :func:`pairs_info` for a missing or unreadable file.
    """
    have = pairs_info(path)
    have["env_option"] = have.pop("env_kwargs")
    return [
        f"--{k.replace('_', '-')}: {have.get(k)} (in {path}) vs {v}"
        for k, v in want.items()
        if have.get(k) != v
    ]

"""Clip conversion shared by every builder and reader: the MFCC window, trimming, fitting, writing.

Every sound set stores 16 kHz mono 16-bit WAV clips that fit the MFCC window (``(n_frames - 1)``
hops, 0.99 s with the default :class:`~difvar.config.MFCCConfig`). Longer input is trimmed of
leading / trailing silence and then either fitted (sped up, pitch kept) or cropped; what was done
is written into the manifest, never hidden.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from difvar.audio.features import DEFAULT_MFCC
from difvar.config import MFCCConfig
from difvar.utils import PathLike

SILENCE_TOP_DB = 35.0  # trim: frames this far below the peak are silence
LONG_CLIP_FACTOR = 1.5  # a clip "far longer than the window": > 1.5 windows after trimming
MAX_FIT_SPEEDUP = 2.5  # fit policy: speed up at most this much, then crop
NEGLIGIBLE_OVERFLOW = 0.02  # up to 2 % too long: just cut the end (a few ms of tail)
OUTPUT_PEAK = 0.9  # peak amplitude of normalised clips
CLIP_SUBTYPE = "PCM_16"

FitPolicy = Literal["fit", "crop-start", "crop-loudest", "keep"]
FIT_POLICIES: tuple[str, ...] = ("fit", "crop-start", "crop-loudest", "keep")


def window_seconds(cfg: MFCCConfig = DEFAULT_MFCC) -> float:
    """Seconds of audio the MFCC sees: ``(n_frames - 1) * hop`` (0.99 s by default)."""
    return (cfg.n_frames - 1) * cfg.hop_ms / 1000.0


def window_samples(cfg: MFCCConfig = DEFAULT_MFCC) -> int:
    """Samples of audio the MFCC sees at ``cfg.sample_rate``."""
    return int(round(window_seconds(cfg) * cfg.sample_rate))


def slug(s: str) -> str:
    """A file-name-safe lower-case form of ``s`` (``"Turn on!"`` -> ``"turn-on"``)."""
    return re.sub(r"[^a-zA-Z0-9]+", "-", s).strip("-").lower()


def stable_int(s: str) -> int:
    """A process-independent 32-bit hash of ``s`` (Python's ``hash`` is salted per process)."""
    return int(hashlib.sha1(s.encode()).hexdigest()[:8], 16)


def stable_unit(s: str) -> float:
    """A process-independent number in [0, 1] derived from ``s``."""
    return stable_int(s) / 0xFFFFFFFF


def held_out(names: list[str], fraction: float, salt: str) -> set[str]:
    """The names put in the unseen split: the ``fraction`` with the lowest stable hash.

    At least one name is held out and at least one kept when there are two or more names, so
    tiny builds always have both splits.
    """
    if not names:
        return set()
    ranked = sorted(names, key=lambda n: stable_unit(f"{salt}:{n}"))
    k = int(round(len(names) * fraction))
    k = min(max(k, 1), len(names) - 1) if len(names) > 1 else 0
    return set(ranked[:k])


def trim_silence(y: np.ndarray, top_db: float = SILENCE_TOP_DB) -> np.ndarray:
    """Drop leading and trailing frames quieter than ``top_db`` below the peak, ``(n,)``."""
    import librosa

    if len(y) == 0:
        return y
    trimmed, _ = librosa.effects.trim(y, top_db=top_db)
    return trimmed if len(trimmed) else y


def loudest_start(y: np.ndarray, n: int) -> int:
    """Start index of the length-``n`` segment of ``y`` with the most energy."""
    if len(y) <= n:
        return 0
    energy = np.concatenate([[0.0], np.cumsum(y.astype(np.float64) ** 2)])
    return int(np.argmax(energy[n:] - energy[:-n]))


def speed_up(y: np.ndarray, factor: float) -> np.ndarray:
    """Time-compress ``y`` by ``factor`` (> 1 = shorter) keeping the pitch (phase vocoder)."""
    import librosa

    if factor <= 1.0:
        return y
    return librosa.effects.time_stretch(y, rate=float(factor)).astype(np.float32)


@dataclass(frozen=True)
class Fitted:
    """A clip made to fit the window, and what was done to it (for the manifest)."""

    y: np.ndarray
    action: str  # "" (already fits), "sped-up x1.43", "cropped 4.00->0.99 s", ...


def fit_to_window(
    y: np.ndarray,
    sr: int,
    max_seconds: float,
    policy: FitPolicy = "fit",
    max_speedup: float = MAX_FIT_SPEEDUP,
) -> Fitted:
    """Make ``y`` (``(n,)`` float32 at ``sr`` Hz) at most ``max_seconds`` long.

    Policies: ``fit`` speeds it up (at most ``max_speedup``; the rest is cropped from the start),
    ``crop-start`` keeps the beginning, ``crop-loudest`` keeps the loudest window, ``keep``
    leaves it as it is.
    """
    n_max = int(round(max_seconds * sr))
    if len(y) <= n_max or policy == "keep":
        return Fitted(y, "")
    seconds = len(y) / sr
    if len(y) <= n_max * (1 + NEGLIGIBLE_OVERFLOW):
        return Fitted(y[:n_max], f"cut {seconds - max_seconds:.3f} s off the end")
    if policy == "fit":
        factor = len(y) / n_max
        if factor <= max_speedup:
            out = speed_up(y, factor * 1.01)[:n_max]
            return Fitted(out, f"sped-up x{factor:.2f}")
        out = speed_up(y, max_speedup)[:n_max]
        return Fitted(
            out, f"sped-up x{max_speedup:.2f} and cropped {seconds:.2f}->{max_seconds:.2f} s"
        )
    start = loudest_start(y, n_max) if policy == "crop-loudest" else 0
    where = "loudest part" if policy == "crop-loudest" else "start"
    return Fitted(y[start : start + n_max], f"cropped {seconds:.2f}->{max_seconds:.2f} s ({where})")


def normalise_peak(y: np.ndarray, peak: float = OUTPUT_PEAK) -> np.ndarray:
    """Scale ``y`` so its peak amplitude is ``peak`` (silence stays silence)."""
    m = float(np.max(np.abs(y))) if len(y) else 0.0
    return (y * (peak / m)).astype(np.float32) if m > 0 else y.astype(np.float32)


def write_clip(path: PathLike, y: np.ndarray, sr: int) -> None:
    """Write a mono float waveform as a 16-bit WAV (clipped to [-1, 1]); creates folders."""
    import soundfile as sf

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(p), np.clip(y, -1.0, 1.0).astype(np.float32), sr, subtype=CLIP_SUBTYPE)


@dataclass(frozen=True)
class AudioInfo:
    """What a sound file holds before conversion (``None`` where the header cannot be read)."""

    sample_rate: int | None
    channels: int | None
    seconds: float | None


def audio_info(path: PathLike) -> AudioInfo:
    """Header facts of a sound file, without decoding it (never raises)."""
    import soundfile as sf

    try:
        info = sf.info(str(path))
        return AudioInfo(int(info.samplerate), int(info.channels), float(info.duration))
    except Exception:  # unreadable headers are reported by load_audio
        return AudioInfo(None, None, None)


def conversion_note(info: AudioInfo, sr: int) -> str:
    """The automatic conversions of a file, e.g. ``"48000->16000 Hz; 2 channels->mono"``."""
    parts = []
    if info.sample_rate is not None and info.sample_rate != sr:
        parts.append(f"{info.sample_rate}->{sr} Hz")
    if info.channels is not None and info.channels > 1:
        parts.append(f"{info.channels} channels->mono")
    return "; ".join(parts)


@contextmanager
def staged_dir(target: Path) -> Iterator[Path]:
    """A new folder beside ``target`` to build into; it replaces ``target`` (:func:`replace_dir`)
    when the block succeeds and is removed when it fails."""
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield staging
        replace_dir(staging, target)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def replace_dir(new: Path, target: Path) -> None:
    """Move the finished folder ``new`` onto ``target``; an old ``target`` is moved aside first.

    Readers see the old folder or the new one, never a half-written one. ``new`` (a
    ``mkdtemp`` folder, 0700) gets the mode the user's umask gives a new folder.
    """
    from difvar.utils import umask_mode

    os.chmod(new, umask_mode(0o777))
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{time.time_ns()}")
        target.rename(old)
    new.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)

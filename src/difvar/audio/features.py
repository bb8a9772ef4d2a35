"""Waveform loading and MFCC features.

MFCC follows the authors' code: 16 kHz, 40 coefficients, 25 ms window, 10 ms hop, and a fixed
100 frames (zero-padded or truncated). The all-zero matrix means "no sound" (the empty intent);
a real clip never maps to it (see :func:`mfcc`), and :func:`is_silence` is the one test for it.
A recording whose peak is below ``SILENCE_PEAK`` is silence too: :func:`load_audio` refuses it
with :class:`SilentAudio`, which callers that accept silence (a user's "nothing here") catch.
Also here: the MFCC statistics a sound encoder standardises with (:func:`mfcc_stats`, floored at
``MFCC_STD_FLOOR``) and the key that names one clip's features (:func:`clip_key`).
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from difvar.config import MFCCConfig
from difvar.utils import PathLike, atomic_path

DEFAULT_MFCC = MFCCConfig()


SILENCE_PEAK = 1e-4  # a waveform whose peak amplitude is below this is silence
MFCC_STD_FLOOR = 1e-3  # smallest per-coefficient std a sound encoder divides by


class AudioError(ValueError):
    """A sound file that cannot be used, with the file and the reason."""

    def __init__(self, path: PathLike, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path = str(path)
        self.reason = reason


class SilentAudio(AudioError):
    """A sound file that holds silence (peak amplitude below ``SILENCE_PEAK``)."""


def load_audio(path: PathLike, sample_rate: int = 16000) -> np.ndarray:
    """Load a sound file as mono float32 at ``sample_rate`` Hz.

    Stereo is averaged to mono; other rates are resampled. Raises :class:`AudioError` naming
    the file for missing, empty, corrupt or all-silent files.

    Returns:
        ``(n_samples,)`` float32 in [-1, 1].
    """
    import soundfile as sf

    p = Path(path)
    if not p.is_file():
        raise AudioError(p, "file not found")
    if p.stat().st_size == 0:
        raise AudioError(p, "empty file (0 bytes)")
    try:
        data, sr = sf.read(str(p), dtype="float32", always_2d=True)
    except Exception as exc:  # soundfile raises LibsndfileError / RuntimeError
        try:  # formats libsndfile cannot read (e.g. mp3) go through librosa/audioread
            import librosa

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                y, sr = librosa.load(str(p), sr=None, mono=False)
            data = np.atleast_2d(y).T.astype(np.float32)
        except Exception:
            raise AudioError(p, f"cannot decode audio ({exc})") from exc
    if data.shape[0] == 0:
        raise AudioError(p, "no samples")
    y = data.mean(axis=1) if data.shape[1] > 1 else data[:, 0]
    if not np.all(np.isfinite(y)):
        raise AudioError(p, "contains NaN or infinite samples")
    if float(np.max(np.abs(y))) < SILENCE_PEAK:
        raise SilentAudio(p, f"silent (peak amplitude below {SILENCE_PEAK:g})")
    if sr != sample_rate:
        import librosa

        y = librosa.resample(y, orig_sr=sr, target_sr=sample_rate, res_type="soxr_hq")
    return np.ascontiguousarray(y, dtype=np.float32)


def mfcc(y: np.ndarray, cfg: MFCCConfig = DEFAULT_MFCC) -> np.ndarray:
    """MFCC of a mono waveform, ``(n_frames, n_mfcc)`` float32.

    Args:
        y: ``(n_samples,)`` float32 waveform at ``cfg.sample_rate`` Hz.

    Frames beyond the clip are zero (padding); the clip is truncated after ``n_frames``.
    The first frame is nudged away from zero if needed so a real clip is never all-zero.
    """
    import librosa

    if y.ndim != 1:
        raise ValueError(f"mfcc expects a mono waveform (n_samples,), got shape {y.shape}")
    n_fft = int(round(cfg.sample_rate * cfg.win_ms / 1000))
    hop = int(round(cfg.sample_rate * cfg.hop_ms / 1000))
    y = y[: hop * (cfg.n_frames - 1) + 1] if len(y) > hop * (cfg.n_frames - 1) + 1 else y
    feats = librosa.feature.mfcc(
        y=y.astype(np.float32),
        sr=cfg.sample_rate,
        n_mfcc=cfg.n_mfcc,
        n_fft=n_fft,
        hop_length=hop,
        win_length=n_fft,
        n_mels=cfg.n_mels,
    ).T.astype(np.float32)
    out = np.zeros((cfg.n_frames, cfg.n_mfcc), dtype=np.float32)
    n = min(cfg.n_frames, feats.shape[0])
    out[:n] = feats[:n]
    if not out.any():
        out[0, 0] = 1e-3
    return out


def file_mfcc(path: PathLike, cfg: MFCCConfig = DEFAULT_MFCC) -> np.ndarray:
    """MFCC of a sound file, ``(n_frames, n_mfcc)`` float32."""
    return mfcc(load_audio(path, cfg.sample_rate), cfg)


def is_silence(sounds: Any) -> Any:
    """Where an MFCC is the "no sound" input S = 0: every coefficient is zero.

    Args:
        sounds: ``(..., l, m)`` MFCC, a NumPy array or a torch tensor.

    Returns:
        ``(...)`` bool of the same kind (a single ``(l, m)`` MFCC gives a 0-d bool).
    """
    *batch, frames, coefficients = sounds.shape
    return ~sounds.reshape(*batch, frames * coefficients).any(-1)


def mfcc_stats(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-coefficient mean and std of ``(N, l, m)`` MFCC over clips and frames: ``(m,)`` each.

    A sound encoder standardises its input with them (``max(std, MFCC_STD_FLOOR)``).
    """
    return features.mean(axis=(0, 1)), features.std(axis=(0, 1))


def clip_key(features: np.ndarray) -> bytes:
    """A 16-byte hash of one clip's MFCC (float32 bytes); envs draw their sounds from finite
    banks, so it names the clip (lookups, embedding caches)."""
    return hashlib.blake2b(
        np.ascontiguousarray(features, np.float32).tobytes(), digest_size=16
    ).digest()


def mfcc_key(cfg: MFCCConfig) -> str:
    """A short hash of the MFCC settings, used to name feature caches."""
    return hashlib.sha1(cfg.model_dump_json().encode()).hexdigest()[:10]


def save_features(path: PathLike, paths: list[str], feats: np.ndarray, cfg: MFCCConfig) -> None:
    """Write a feature cache (``.npz``: relative paths, ``(N, l, m)`` float32, config), atomically."""
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(
            tmp,
            paths=np.array(paths, dtype=object).astype(str),
            features=feats.astype(np.float32),
            config=np.array(cfg.model_dump_json()),
        )


def load_features(path: PathLike) -> tuple[list[str], np.ndarray]:
    """Read a feature cache written by :func:`save_features`."""
    with np.load(path, allow_pickle=False) as z:
        return [str(p) for p in z["paths"]], z["features"].astype(np.float32)

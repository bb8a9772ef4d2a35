"""Real recordings are messy: find the command with a voice-activity detector, cut, level it.

A person's recording is seldom a clean one-second clip: it has room noise before and after, a
click of the record button, the command somewhere in the middle of 2-5 s (or of a minute), and
any level. :func:`prepare_recording` turns it into what the sound sets' clips are (the same
steps :mod:`difvar.audio.corpora` applies to TTS output): the command only, fitted to the MFCC
window, peak-normalised; :func:`difvar.audio.words.recording_sound` gives its MFCC (and
words).

The detector is WebRTC's VAD (``webrtcvad-wheels`` on PyPI: the maintained build of Google's
WebRTC GMM detector; its model is compiled into the wheel, nothing is downloaded). Its per-frame
speech flags are cleaned up here:

1. frames quieter than ``floor_db`` above the recording's noise floor are not speech (WebRTC
   alone flags steady room noise at high levels);
2. speech runs shorter than ``min_speech_ms`` are clicks or pops, dropped;
3. runs closer than ``merge_gap_ms`` are one utterance (pauses between words);
4. the utterance with the most energy is the command; ``pad_ms`` is kept on either side, and
   its edges are then trimmed as the sets' TTS clips are (35 dB below its peak), or closer
   where the room's noise is louder than that (``edge_db`` above the noise floor).

When nothing is found (a tone, an alarm, a very quiet voice) the recording is trimmed by energy
instead (as :func:`~difvar.audio.convert.trim_silence` does), never dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from difvar.audio.convert import (
    SILENCE_TOP_DB,
    fit_to_window,
    normalise_peak,
    window_seconds,
)
from difvar.audio.features import DEFAULT_MFCC
from difvar.config import MFCCConfig

VAD_RATES = (8000, 16000, 32000, 48000)  # sample rates WebRTC's VAD accepts
INT16_MAX = 32767
MIN_ROOM_MS = 200  # the room's level is measured outside the utterance when this much is there
MIN_TOP_DB = 10.0  # the edge trim keeps at least what is within 10 dB of the peak


@dataclass(frozen=True)
class VADConfig:
    """Settings of :func:`find_command`.

    Attributes:
        aggressiveness: WebRTC mode 0 (keeps most) .. 3 (drops most non-speech).
        frame_ms: analysis frame, 10, 20 or 30 ms (WebRTC's choices).
        floor_db: a speech frame must be this many dB above the noise floor (the 10th
            percentile of frame energies); in recordings shorter than ``floor_min_ms`` at
            most ``gate_below_peak_db`` below the loudest frame (a clean clip has no floor).
        min_speech_ms: shorter speech runs are clicks, dropped.
        merge_gap_ms: runs separated by less than this are one utterance.
        pad_ms: kept before and after the utterance (soft onsets, final consonants) before
            its edges are cut to where it is ``edge_db`` above the noise floor.
    """

    aggressiveness: int = 2
    frame_ms: int = 30
    floor_db: float = 12.0
    min_speech_ms: int = 90
    merge_gap_ms: int = 500
    pad_ms: int = 120
    edge_db: float = 8.0
    gate_below_peak_db: float = 30.0
    floor_min_ms: int = 1500


DEFAULT_VAD = VADConfig()


@dataclass(frozen=True)
class Segment:
    """Where the command is: samples ``[start, end)``; ``found`` is False for the fallback."""

    start: int
    end: int
    found: bool

    @property
    def samples(self) -> int:
        return self.end - self.start


def _frames(y: np.ndarray, n: int) -> np.ndarray:
    k = len(y) // n
    return y[: k * n].reshape(k, n)


def speech_flags(y: np.ndarray, sr: int, cfg: VADConfig = DEFAULT_VAD) -> np.ndarray:
    """WebRTC's speech flag and the energy gate per frame, ``(n_frames,)`` bool.

    Args:
        y: ``(n,)`` float waveform in [-1, 1] at ``sr`` Hz (one of :data:`VAD_RATES`).
    """
    import webrtcvad

    if sr not in VAD_RATES:
        raise ValueError(f"WebRTC's VAD needs one of {VAD_RATES} Hz, got {sr}")
    n = sr * cfg.frame_ms // 1000
    frames = _frames(np.asarray(y, np.float64), n)
    if not len(frames):
        return np.zeros(0, bool)
    vad = webrtcvad.Vad(cfg.aggressiveness)
    pcm = (np.clip(frames, -1.0, 1.0) * INT16_MAX).astype("<i2")
    flags = np.array([vad.is_speech(f.tobytes(), sr) for f in pcm])
    energy_db = 10 * np.log10(np.mean(frames**2, axis=1) + 1e-12)
    gate = np.percentile(energy_db, 10) + cfg.floor_db
    if len(frames) * cfg.frame_ms < cfg.floor_min_ms:
        # a short clip may be all speech (a clean, trimmed clip): its quietest frames are then
        # speech, so the gate asks no more than ``gate_below_peak_db`` below the loudest one
        gate = min(gate, energy_db.max() - cfg.gate_below_peak_db)
    return flags & (energy_db >= gate)


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` frame ranges where ``flags`` is True."""
    edges = np.diff(np.r_[0, flags.astype(np.int8), 0])
    return list(
        zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True)
    )


def find_command(y: np.ndarray, sr: int, cfg: VADConfig = DEFAULT_VAD) -> Segment:
    """The command's samples in a recording ``y`` ``(n,)`` float at ``sr`` Hz (see module doc)."""
    flags = speech_flags(y, sr, cfg)
    n = sr * cfg.frame_ms // 1000
    min_run = max(1, int(np.ceil(cfg.min_speech_ms / cfg.frame_ms)))
    runs = [r for r in _runs(flags) if r[1] - r[0] >= min_run]
    if not runs:
        import librosa

        if not len(y) or not np.any(y):
            return Segment(0, len(y), False)
        _, (start, end) = librosa.effects.trim(np.asarray(y, np.float32), top_db=SILENCE_TOP_DB)
        return Segment(int(start), int(end), False)
    gap = int(np.ceil(cfg.merge_gap_ms / cfg.frame_ms))
    merged = [list(runs[0])]
    for s, e in runs[1:]:
        if s - merged[-1][1] < gap:
            merged[-1][1] = e
        else:
            merged.append([s, e])
    energy = np.cumsum(np.r_[0.0, np.sum(_frames(np.asarray(y, np.float64), n) ** 2, axis=1)])
    s, e = max(merged, key=lambda r: energy[r[1]] - energy[r[0]])
    pad = sr * cfg.pad_ms // 1000
    start, end = max(0, s * n - pad), min(len(y), e * n + pad)
    return Segment(*_tighten(np.asarray(y, np.float64), start, end, sr, cfg), True)


def _tighten(y: np.ndarray, start: int, end: int, sr: int, cfg: VADConfig) -> tuple[int, int]:
    """Trim the padded utterance as the sets' TTS clips are trimmed, above the room's noise.

    The sets cut TTS output with librosa's trim at 35 dB below the peak (RMS over 2048-sample
    frames). Here the threshold is raised, when needed, to ``edge_db`` above the room's level
    (median RMS of what lies outside the utterance, when there is ``MIN_ROOM_MS`` of it), so
    room noise is not kept as speech.
    """
    import librosa

    cut = y[start:end].astype(np.float32)
    if not len(cut) or not np.any(cut):
        return start, end
    peak = float(librosa.feature.rms(y=cut, frame_length=2048, hop_length=512)[0].max())
    room = np.concatenate([y[:start], y[end:]]).astype(np.float32)
    if len(room) >= sr * MIN_ROOM_MS // 1000:  # enough of the room heard to know its level
        rms = librosa.feature.rms(y=room, frame_length=2048, hop_length=512)[0]
        floor = float(np.percentile(rms, 50))
    else:
        floor = 0.0
    headroom_db = 20 * np.log10(peak / max(floor, 1e-10)) - cfg.edge_db
    top_db = float(np.clip(headroom_db, MIN_TOP_DB, SILENCE_TOP_DB))
    _, (a, b) = librosa.effects.trim(cut, top_db=top_db)
    return start + int(a), start + int(b)


def prepare_recording(
    y: np.ndarray,
    cfg: MFCCConfig = DEFAULT_MFCC,
    vad: VADConfig = DEFAULT_VAD,
) -> np.ndarray:
    """A user's recording as a sound-set clip: the command only, fitted, peak-normalised.

    Args:
        y: ``(n,)`` float32 waveform at ``cfg.sample_rate`` Hz, any length (e.g. 60 s).

    Returns:
        ``(k,)`` float32 with ``k`` at most one MFCC window (the set clips' peak, 0.9).
    """
    y = np.asarray(y, np.float32)
    y = y - float(np.mean(y)) if len(y) else y  # DC offset of cheap microphones
    seg = find_command(y, cfg.sample_rate, vad)
    cut = y[seg.start : seg.end]
    fitted = fit_to_window(cut, cfg.sample_rate, window_seconds(cfg), "fit")
    return normalise_peak(fitted.y)

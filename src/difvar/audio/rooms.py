"""Rooms, microphone distances and telephone lines for spoken clips (issue #12 item 2).

A command a robot hears is spoken somewhere: in a room that echoes it, from a distance that
mixes more of the echo into it, sometimes down a telephone line. The sets' clips are dry
recordings of TTS voices at the microphone. Two waveform transforms make the other kind, each
from its library rather than by hand:

* :func:`room_impulse_responses`: shoebox rooms simulated by pyroomacoustics (image source
  method; absorption from a reverberation time by Sabine's formula), with a source and a
  microphone placed at a drawn distance; :func:`reverberate` convolves a clip with one;
* :func:`telephone_line`: G.711 mu-law at 8 kHz (librosa's 8-bit mu-law companding, soxr
  resampling) after the line's 300-3400 Hz band (scipy's Butterworth filter).

Both keep the clip's length and its peak level (the sets' clips are peak-normalised), so the
MFCC window (:func:`difvar.audio.features.mfcc`) sees the command where it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SPEED_OF_SOUND = 343.0  # m/s
TELEPHONE_RATE = 8000  # Hz, G.711
TELEPHONE_BAND = (300.0, 3400.0)  # Hz, the voice band of a telephone line
TELEPHONE_FILTER_ORDER = 4
MU_LAW = 255  # G.711 mu-law (8 bits)
WALL_MARGIN = 0.3  # m: source and microphone stay this far from every wall


@dataclass(frozen=True)
class RoomSpec:
    """The rooms drawn (metres, seconds): a shoebox of ``size_lo``..``size_hi`` (x, y, z), a
    reverberation time RT60 in ``rt60``, a speaker's mouth at ``source_height``, a microphone at
    ``mic_height`` (a robot's), ``distance`` apart horizontally (clipped to the room)."""

    size_lo: tuple[float, float, float] = (3.0, 3.0, 2.4)
    size_hi: tuple[float, float, float] = (8.0, 6.0, 3.2)
    rt60: tuple[float, float] = (0.2, 0.8)
    distance: tuple[float, float] = (0.5, 4.0)
    source_height: tuple[float, float] = (1.2, 1.8)
    mic_height: tuple[float, float] = (0.3, 1.2)
    max_order: int = 30  # image-source reflections; the late tail beyond adds little to 1 s


def room_impulse_responses(
    n: int, sample_rate: int = 16000, seed: int = 0, spec: RoomSpec = RoomSpec()
) -> list[np.ndarray]:
    """``n`` room impulse responses, each ``(n_taps,)`` float32 at ``sample_rate`` Hz, from
    rooms, distances and reverberation times drawn from ``spec`` with ``seed``.

    Each response starts at its direct path (the propagation delay is cut, so a clip keeps its
    timing) and has unit peak.
    """
    import pyroomacoustics as pra

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        size = rng.uniform(spec.size_lo, spec.size_hi)
        absorption, order = pra.inverse_sabine(float(rng.uniform(*spec.rt60)), size.tolist())
        room = pra.ShoeBox(
            size.tolist(),
            fs=sample_rate,
            materials=pra.Material(absorption),
            max_order=min(order, spec.max_order),
        )
        lo, hi = np.full(2, WALL_MARGIN), size[:2] - WALL_MARGIN
        src = rng.uniform(lo, hi)
        reach = float(np.linalg.norm(hi - lo))
        dist = min(float(rng.uniform(*spec.distance)), reach)
        angle = rng.uniform(0, 2 * np.pi)
        mic = np.clip(src + dist * np.array([np.cos(angle), np.sin(angle)]), lo, hi)
        room.add_source([*src, float(rng.uniform(*spec.source_height))])
        room.add_microphone([*mic, float(rng.uniform(*spec.mic_height))])
        room.compute_rir()
        rir = np.asarray(room.rir[0][0], dtype=np.float64)
        rir = rir[int(np.argmax(np.abs(rir))) :]
        out.append((rir / np.max(np.abs(rir))).astype(np.float32))
    return out


def _peak_like(y: np.ndarray, like: np.ndarray) -> np.ndarray:
    peak = float(np.max(np.abs(y)))
    scale = float(np.max(np.abs(like))) / peak if peak > 0 else 0.0
    return (y * scale).astype(np.float32)


def reverberate(y: np.ndarray, rir: np.ndarray) -> np.ndarray:
    """The clip ``y`` ``(n,)`` float32 heard through the room ``rir``: the convolution's first
    ``n`` samples, at ``y``'s peak level."""
    from scipy.signal import fftconvolve

    if y.ndim != 1 or rir.ndim != 1:
        raise ValueError(f"reverberate expects mono arrays, got {y.shape} and {rir.shape}")
    return _peak_like(fftconvolve(y, rir)[: len(y)], y)


def telephone_line(y: np.ndarray, sample_rate: int = 16000) -> np.ndarray:
    """The clip ``y`` ``(n,)`` float32 at ``sample_rate`` Hz as a G.711 call carries it: the
    300-3400 Hz band, 8 kHz, 8-bit mu-law, then back at ``sample_rate`` and ``y``'s peak."""
    import librosa
    from scipy.signal import butter, sosfiltfilt

    sos = butter(
        TELEPHONE_FILTER_ORDER, TELEPHONE_BAND, btype="bandpass", fs=sample_rate, output="sos"
    )
    band = sosfiltfilt(sos, y.astype(np.float64))
    line = librosa.resample(band, orig_sr=sample_rate, target_sr=TELEPHONE_RATE, res_type="soxr_hq")
    peak = float(np.max(np.abs(line))) or 1.0
    coded = librosa.mu_compress(line / peak, mu=MU_LAW, quantize=True)
    heard = librosa.mu_expand(coded, mu=MU_LAW, quantize=True) * peak
    back = librosa.resample(
        heard, orig_sr=TELEPHONE_RATE, target_sr=sample_rate, res_type="soxr_hq"
    )
    out = np.zeros(len(y), np.float64)
    out[: min(len(y), len(back))] = back[: len(y)]
    return _peak_like(out, y)

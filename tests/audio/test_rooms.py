"""Rooms and telephone lines: simulated rooms echo by their reverberation time, a clip keeps
its length and level, and a telephone line keeps only the voice band."""

from __future__ import annotations

import numpy as np

from difvar.audio.rooms import (
    TELEPHONE_BAND,
    RoomSpec,
    reverberate,
    room_impulse_responses,
    telephone_line,
)

SR = 16000


def _late_energy(rir: np.ndarray, after_s: float = 0.05) -> float:
    e = rir.astype(np.float64) ** 2
    return float(e[int(after_s * SR) :].sum() / e.sum())


def test_rooms_are_seeded_start_at_the_direct_path_and_echo_by_their_rt60() -> None:
    a = room_impulse_responses(3, SR, seed=1)
    b = room_impulse_responses(3, SR, seed=1)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], room_impulse_responses(1, SR, seed=2)[0])
    for r in a:  # the direct path first, at unit peak
        assert r.dtype == np.float32 and abs(float(r[0])) == 1.0
        assert float(np.max(np.abs(r))) == 1.0
    dry = room_impulse_responses(4, SR, seed=0, spec=RoomSpec(rt60=(0.2, 0.21)))
    wet = room_impulse_responses(4, SR, seed=0, spec=RoomSpec(rt60=(0.79, 0.8)))
    # the same rooms and distances, a longer reverberation: more of the energy comes late
    assert all(_late_energy(w) > _late_energy(d) for w, d in zip(wet, dry, strict=True))
    near = room_impulse_responses(4, SR, seed=0, spec=RoomSpec(distance=(0.5, 0.5)))
    far = room_impulse_responses(4, SR, seed=0, spec=RoomSpec(distance=(4.0, 4.0)))
    # farther from the microphone, the direct sound is a smaller share of what arrives
    assert np.mean([_late_energy(f) for f in far]) > np.mean([_late_energy(n) for n in near])


def test_a_room_keeps_the_clip_length_and_level_and_smears_it() -> None:
    rng = np.random.default_rng(0)
    y = np.zeros(SR, np.float32)
    y[: SR // 10] = 0.5 * rng.standard_normal(SR // 10).astype(np.float32)  # a 0.1 s burst
    rir = room_impulse_responses(1, SR, seed=0, spec=RoomSpec(rt60=(0.6, 0.6)))[0]
    heard = reverberate(y, rir)
    assert heard.shape == y.shape and heard.dtype == np.float32
    assert np.isclose(np.max(np.abs(heard)), np.max(np.abs(y)))
    tail = slice(int(0.15 * SR), int(0.4 * SR))  # after the burst: silence, and then the echo
    assert not y[tail].any() and float(np.sqrt(np.mean(heard[tail] ** 2))) > 1e-3


def test_a_telephone_line_keeps_the_voice_band_only() -> None:
    y = (0.3 * np.random.default_rng(1).standard_normal(SR)).astype(np.float32)
    line = telephone_line(y, SR)
    assert line.shape == y.shape and np.isclose(np.max(np.abs(line)), np.max(np.abs(y)))
    power = np.abs(np.fft.rfft(line.astype(np.float64))) ** 2
    freqs = np.fft.rfftfreq(len(line), 1 / SR)
    band = (freqs >= TELEPHONE_BAND[0]) & (freqs <= TELEPHONE_BAND[1])
    above = freqs > 4200  # beyond the 8 kHz line's Nyquist frequency: nothing comes through
    assert power[band].sum() / power.sum() > 0.85
    assert power[above].sum() / power.sum() < 0.01
    # 8-bit mu-law: what the line carries is close to, not equal to, the band-limited clip
    assert 0.0 < float(np.corrcoef(line, telephone_line(line, SR))[0, 1]) < 1.0

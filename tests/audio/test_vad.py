"""Messy recordings: WebRTC VAD finds the command, trims it, and it is heard as the clean clip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from difvar.audio.features import load_audio, mfcc
from difvar.audio.manifest import read_manifest
from difvar.audio.vad import find_command, prepare_recording, speech_flags
from difvar.representation.generalisation import (
    ProxyConfig,
    embed_sounds,
    nearest,
    train_sound_branch,
)

SR = 16000
ROOM_SNR_DB = 25.0  # room noise this far below the speech's RMS
MAX_LAG_FRAMES = 5  # MFCC compared up to a few frames of shift (training shifts by up to 8)
PREPARED_SIMILARITY = 0.9  # least cosine between a prepared clip's embedding and the clean one's
SIMILARITY_GAIN = 0.2  # how much nearer (median cosine) prepared clips are than padded ones
PREPARED_AGREEMENT = 0.75  # least share of prepared clips heard as the same intent as clean


def room_noise(n: int, level: float, rng: np.random.Generator) -> np.ndarray:
    """Pink-ish noise ``(n,)`` float32 with RMS ``level`` (a room's hum and hiss)."""
    spec = np.fft.rfft(rng.standard_normal(n))
    spec /= np.sqrt(np.arange(1, len(spec) + 1))
    y = np.fft.irfft(spec, n)
    return (level * y / np.std(y)).astype(np.float32)


def padded(y: np.ndarray, before_s: float, after_s: float, rng: np.random.Generator) -> np.ndarray:
    """``y`` between stretches of room noise, a button click, at a quieter level."""
    level = float(np.sqrt(np.mean(y**2))) * 10 ** (-ROOM_SNR_DB / 20)
    a, b = int(before_s * SR), int(after_s * SR)
    out = np.concatenate([room_noise(a, level, rng), y, room_noise(b, level, rng)])
    out[SR // 4 : SR // 4 + 40] += 0.5  # the record button's click, well before the command
    return 0.3 * out


def shift_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Relative L2 distance of two MFCC ``(l, m)``, minimised over small frame shifts."""
    return min(
        float(np.linalg.norm(a - np.roll(b, k, axis=0)) / np.linalg.norm(a))
        for k in range(-MAX_LAG_FRAMES, MAX_LAG_FRAMES + 1)
    )


def _own_similarity(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cosine similarity of each row of ``a`` ``(n, d)`` with the same row of ``b``: ``(n,)``."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return (a * b).sum(axis=1)


def _clips(root: Path, split: str) -> list[tuple[np.ndarray, str]]:
    return [
        (load_audio(root / c.path, SR), c.intent)
        for c in read_manifest(root / "manifest.csv")
        if c.split == split
    ]


def test_padded_clip_is_heard_as_the_clip(wordset: Path) -> None:
    train = _clips(wordset, "train")
    intents = sorted({i for _, i in train})
    x = np.stack([mfcc(y) for y, _ in train])
    labels = np.array([intents.index(i) for _, i in train])
    model, _ = train_sound_branch(x, labels, ProxyConfig(steps=60, seed=0))
    z = embed_sounds(model, x)
    cents = np.stack([z[labels == i].mean(0) for i in range(len(intents))])
    # the classifier must tell intents apart, or agreeing with it would mean nothing
    assert (nearest(z, cents) == labels).mean() > 0.6
    rng = np.random.default_rng(0)
    unseen = _clips(wordset, "unseen")
    clean = np.stack([mfcc(y) for y, _ in unseen])
    messy = [padded(y, 2.0, 2.0, rng) for y, _ in unseen]
    prepared = np.stack([mfcc(prepare_recording(m)) for m in messy])
    raw = np.stack([mfcc(m) for m in messy])
    z_clean = embed_sounds(model, clean)
    z_prep, z_raw = embed_sounds(model, prepared), embed_sounds(model, raw)
    # a prepared clip must sound to the sound branch like the clip itself: its embedding
    # next to the clean one's, and far nearer than the padded recording's. (Which intent a
    # 60-step classifier names is no test of this: where its two best intents are nearly
    # tied, a rounding difference between CPUs flips it.)
    own_prep, own_raw = _own_similarity(z_prep, z_clean), _own_similarity(z_raw, z_clean)
    assert own_prep.min() >= PREPARED_SIMILARITY, np.round(own_prep, 2)
    assert np.median(own_prep) - np.median(own_raw) >= SIMILARITY_GAIN, (own_prep, own_raw)
    heard = nearest(z_clean, cents)
    agree_prep = (nearest(z_prep, cents) == heard).mean()
    agree_raw = (nearest(z_raw, cents) == heard).mean()
    assert agree_prep >= PREPARED_AGREEMENT and agree_prep > agree_raw, (agree_prep, agree_raw)
    d_prep = np.array([shift_distance(c, p) for c, p in zip(clean, prepared, strict=True)])
    d_raw = np.array([shift_distance(c, r) for c, r in zip(clean, raw, strict=True)])
    d_other = np.median(
        [shift_distance(clean[i], clean[j]) for i in range(len(clean)) for j in range(i)]
    )
    assert (d_prep < d_raw).all()
    assert np.median(d_prep) < 0.75 * d_other, (np.median(d_prep), d_other)


@pytest.mark.parametrize(("before", "after"), [(0.8, 1.5), (2.0, 2.0), (30.0, 29.0)])
def test_command_found_in_the_middle(wordset: Path, before: float, after: float) -> None:
    rng = np.random.default_rng(1)
    for y, _ in _clips(wordset, "unseen")[:4]:
        seg = find_command(padded(y, before, after, rng), SR)
        start, end = int(before * SR), int(before * SR) + len(y)
        assert seg.found
        assert abs(seg.start - start) < 0.3 * SR and abs(seg.end - end) < 0.3 * SR, (
            seg,
            start,
            end,
        )
        out = prepare_recording(padded(y, before, after, rng))
        assert len(out) <= SR and np.isclose(np.abs(out).max(), 0.9, atol=1e-3)


def test_clicks_and_noise_alone_are_not_speech() -> None:
    rng = np.random.default_rng(2)
    y = room_noise(3 * SR, 0.01, rng)
    for k in range(5):  # isolated clicks
        y[(k + 1) * SR // 2 : (k + 1) * SR // 2 + 40] += 0.6
    assert speech_flags(y, SR).sum() <= 2 * 5  # at most the frames the clicks fall in
    seg = find_command(y, SR)
    assert not seg.found and seg.samples > 0  # energy-trim fallback keeps something
    quiet = prepare_recording(np.zeros(SR, np.float32))
    assert 0 < len(quiet) <= SR and not quiet.any()  # silence stays silence (the "no sound")


def test_user_recordings_are_prepared(tmp_path: Path, wordset: Path) -> None:
    from PIL import Image

    from difvar.representation.user_pairs import load_user_pairs

    y, _ = _clips(wordset, "unseen")[0]
    messy = padded(y, 2.0, 2.0, np.random.default_rng(3))
    sf.write(str(tmp_path / "a.wav"), messy, SR)
    Image.fromarray(np.zeros((64, 64, 3), np.uint8)).save(tmp_path / "a.png")
    pairs = load_user_pairs(tmp_path, image_size=64)
    assert np.allclose(pairs.sounds[0], mfcc(prepare_recording(load_audio(tmp_path / "a.wav"))))
    assert shift_distance(mfcc(y), pairs.sounds[0]) < shift_distance(mfcc(y), mfcc(messy))

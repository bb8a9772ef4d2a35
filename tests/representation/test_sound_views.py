"""Training views of a sound: the spectral view warps and band-limits the envelope, and the
acoustic variants swap a clip for its room and telephone versions; a hybrid view may keep
only its words or only its MFCC."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from difvar.audio.features import load_audio, mfcc
from difvar.audio.manifest import read_manifest
from difvar.config import RepModelConfig
from difvar.representation.generalisation import ProxyConfig, sound_proxy
from difvar.representation.sound_views import AcousticVariants, _dct, augment_mfcc, spectral_view


def test_spectral_view_warps_the_envelope(wordset: Path) -> None:
    import librosa

    clip = next(c for c in read_manifest(wordset / "manifest.csv"))
    y = load_audio(wordset / clip.path)
    x = torch.as_tensor(mfcc(y)[None])
    x[0, -10:] = 0  # padding frames (no sound) must stay zero
    gen = torch.Generator().manual_seed(0)
    same = spectral_view(x, gen, ProxyConfig(vtlp=1e-7))
    assert torch.allclose(same, x, atol=1e-2 * float(x.abs().max()))
    warped = spectral_view(x, gen, ProxyConfig(vtlp=0.2))
    phone = spectral_view(x, gen, ProxyConfig(band_limit_p=1.0))
    for v in (warped, phone):
        assert not v[0, -10:].any() and float((v - x).norm() / x.norm()) > 0.05
    d = _dct(x.shape[2], 64)
    before, after = (x @ d)[0, :-10].numpy(), (phone @ d)[0, :-10].numpy()
    high = librosa.mel_frequencies(64, fmax=8000) > 3400
    floor = before.min(axis=1, keepdims=True)
    # the high band's height above the frame's floor (dB) all but vanishes
    assert (after[:, high] - floor).mean() < 0.1 * (before[:, high] - floor).mean()


def test_acoustic_variants_swap_a_clip_for_its_room_and_line_versions(wordset: Path) -> None:
    clips = read_manifest(wordset / "manifest.csv")[:3]
    waves = [load_audio(wordset / c.path) for c in clips]
    dry = np.stack([mfcc(y) for y in waves])
    av = AcousticVariants.build(waves, rooms=True, phone=True, variants=2, n_rooms=3, seed=0)
    assert av.room is not None and av.phone is not None and av.room_phone is not None
    assert av.room.shape == (3, 2, *dry.shape[1:]) and av.phone.shape == dry.shape
    for heard in (av.room[:, 0], av.phone, av.room_phone[:, 1]):
        assert float(np.linalg.norm(heard - dry) / np.linalg.norm(dry)) > 0.05
    words = torch.rand(3, dry.shape[1], 5)  # a hybrid input's word columns ride along
    x = torch.cat([torch.as_tensor(dry), words], dim=-1)
    idx = torch.tensor([2, 0, 1])
    gen = torch.Generator().manual_seed(0)
    xb = x[idx]
    assert torch.equal(av.apply(xb, idx, gen, 0.0, 0.0), xb)
    for room_p, phone_p, source in (
        (1.0, 0.0, av.room),
        (0.0, 1.0, av.phone),
        (1.0, 1.0, av.room_phone),
    ):
        out = av.apply(xb, idx, gen, room_p, phone_p)
        assert torch.equal(out[..., -5:], xb[..., -5:])
        for r, i in enumerate(idx.tolist()):
            got = out[r, :, : dry.shape[2]].numpy()
            options = source[i] if source.ndim == 4 else source[i][None]
            assert any(np.array_equal(got, o) for o in options)


def test_the_proxy_trains_on_rooms_and_lines(wordset: Path) -> None:
    small = RepModelConfig(sound_channels=(8, 16), hidden_dim=32, proj_hidden=32, embed_dim=8)
    cfg = ProxyConfig(steps=30, batch=16, model=small, room_p=0.5, phone_p=0.3, rooms=2)
    dry = sound_proxy(wordset, cfg, kinds=("engine",))["leave_one_engine_out"]
    wet = sound_proxy(wordset, replace(cfg, test_in_rooms=True), kinds=("engine",))
    wet = wet["leave_one_engine_out"]
    engines = ("espeak-ng", "flite", "festival")
    assert set(dry) == set(wet) == {*engines, "worst"}
    assert all(0.0 <= r[e]["accuracy"] <= 1.0 for r in (dry, wet) for e in engines)
    # the same model (same seed and steps) hears the test clips in rooms: other predictions
    assert any(dry[e]["per_intent"] != wet[e]["per_intent"] for e in engines)


def test_branch_dropout_leaves_each_hybrid_view_one_part_or_both() -> None:
    gen = torch.Generator().manual_seed(0)
    m, words_n, n = 6, 4, 400
    mean, std = torch.linspace(-1, 1, m), torch.full((m,), 2.0)
    x = torch.cat([torch.randn(n, 10, m), torch.ones(n, 10, words_n)], dim=-1)
    plain = augment_mfcc(x, mean, std, torch.Generator().manual_seed(1), ProxyConfig())
    np.testing.assert_array_equal(plain[..., m:].numpy(), x[..., m:].numpy())  # words kept
    out = augment_mfcc(x, mean, std, gen, ProxyConfig(branch_dropout=0.5))
    no_words = (out[..., m:] == 0).all(dim=(1, 2))
    no_mfcc = (out[..., :m] == mean).all(dim=(1, 2))
    assert not (no_words & no_mfcc).any()  # never both blanked
    for share in (no_words, no_mfcc):  # a quarter of the views each
        assert 0.17 < float(share.float().mean()) < 0.33
    kept = ~no_words
    np.testing.assert_array_equal(out[kept][..., m:].numpy(), 1.0)

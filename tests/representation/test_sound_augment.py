"""Dif-VAR training with augmented sounds: which sounds change, and a real training with them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from checks import nearest_centroid_accuracy

from difvar.audio import SoundBank
from difvar.config import RepModelConfig, RepTrainConfig
from difvar.representation import load_representation, train_representation
from difvar.representation.model import DifVAR
from difvar.representation.train import augment_sounds


def _batch(wordset: Path, n: int = 32) -> tuple[torch.Tensor, torch.Tensor, DifVAR]:
    bank = SoundBank(wordset, "train")
    x = torch.as_tensor(bank.features[:n]).clone()
    has = torch.ones(n, dtype=torch.bool)
    has[::4] = False  # every fourth pair: "nothing here", a silent S
    x[~has] = 0.0
    model = DifVAR(RepModelConfig())
    model.f_sound.set_stats(bank.features.mean(axis=(0, 1)), bank.features.std(axis=(0, 1)))
    return x, has, model


def test_augment_sounds_changes_only_the_chosen_spoken_sounds(wordset: Path) -> None:
    x, has, model = _batch(wordset)
    gen = torch.Generator().manual_seed(0)
    assert augment_sounds(x, has, model, RepTrainConfig(), gen) is x  # off by default
    out = augment_sounds(x, has, model, RepTrainConfig(sound_augment=1.0), gen)
    assert out.shape == x.shape and out.dtype == torch.float32
    assert torch.equal(out[~has], x[~has])  # silence stays silence
    changed = (out[has] - x[has]).abs().flatten(1).amax(1) > 1e-3
    assert bool(changed.all())
    half = augment_sounds(x, has, model, RepTrainConfig(sound_augment=0.5), gen)
    frac = float(((half[has] - x[has]).abs().flatten(1).amax(1) > 1e-3).float().mean())
    assert 0.2 < frac < 0.8
    assert torch.isfinite(half).all()


def test_training_with_augmented_sounds(row_pairs, wordset: Path, tmp_path: Path) -> None:
    bank = SoundBank(wordset, "unseen")
    unseen = (bank.features, bank.labels)
    clean = train_representation(
        row_pairs,
        RepTrainConfig(epochs=2, batch_size=64),
        tmp_path / "clean",
        unseen,
        progress=False,
    )
    cfg = RepTrainConfig(epochs=2, batch_size=64, sound_augment=0.5)
    aug = train_representation(row_pairs, cfg, tmp_path / "aug", unseen, progress=False)
    assert np.isfinite(aug["final_loss"]) and aug["final_loss"] != clean["final_loss"]
    assert aug["sound_intent_acc_unseen"] == pytest.approx(
        nearest_centroid_accuracy(tmp_path / "aug" / "rep.pt", *unseen), abs=1e-6
    )
    assert load_representation(tmp_path / "aug" / "rep.pt").cfg == RepModelConfig()

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from checks import nearest_centroid_accuracy

from difvar.audio import SoundBank
from difvar.config import RepModelConfig, RepTrainConfig
from difvar.representation import (
    DifVAR,
    load_pairs,
    load_representation,
    save_pairs,
    train_representation,
)


def test_model_shapes_norms_and_gating() -> None:
    model = DifVAR(RepModelConfig()).eval()
    img = torch.randint(0, 256, (5, 3, 64, 64), dtype=torch.uint8)
    snd = torch.randn(5, 100, 40)
    snd[2] = 0
    out = model(img, snd)
    assert (
        out.z_image.shape == (5, 32)
        and out.z_sound.shape == (5, 32)
        and out.empty_logit.shape == (5,)
    )
    torch.testing.assert_close(out.z_image.norm(dim=1), torch.ones(5))
    vs = model.embed_sounds(snd)
    assert vs[2].abs().sum() == 0 and torch.all(vs[[0, 1, 3, 4]].norm(dim=1) > 0.99)
    vi = model.embed_images(img)
    gate = out.empty_logit >= 0
    assert torch.all((vi.norm(dim=1) > 0.99) == gate)


def test_pairs_roundtrip_and_errors(row_pairs, tmp_path: Path) -> None:
    path = tmp_path / "p.h5"
    save_pairs(path, row_pairs)
    back = load_pairs(path)
    np.testing.assert_array_equal(back.images, row_pairs.images)
    np.testing.assert_array_equal(back.intents, row_pairs.intents)
    assert back.n_intents == 4 and back.attrs["env"] == "RowEnv"
    assert set(np.unique(back.intents)) == {0, 1, 2, 3, 4}
    assert np.array_equal(back.empty, back.intents == 4)
    with h5py.File(tmp_path / "bad.h5", "w") as f:
        f.create_dataset("images", data=np.zeros((1, 3, 4, 4), np.uint8))
    with pytest.raises(ValueError, match="bad.h5"):
        load_pairs(tmp_path / "bad.h5")
    with pytest.raises(FileNotFoundError, match="missing.h5"):
        load_pairs(tmp_path / "missing.h5")


def test_pairs_from_before_an_option_match_its_default(row_pairs, tmp_path: Path) -> None:
    """A pairs file written before --near-miss, --word-bins and --env-option existed holds
    what a collection with their defaults would write; another value is named."""
    from difvar.representation.pairs import pairs_differences

    path = tmp_path / "old.h5"
    old = row_pairs.subset(np.arange(4))
    old.attrs = {k: v for k, v in old.attrs.items() if k not in ("near_miss", "word_bins")}
    old.attrs.pop("env_kwargs", None)
    save_pairs(path, old)
    want = {"n": 4, "near_miss": 0.0, "word_bins": 0, "env_option": "{}"}
    assert pairs_differences(path, want) == []
    diffs = pairs_differences(path, {**want, "word_bins": 256, "env_option": '{"a": 1}'})
    assert diffs == [
        f"--word-bins: 0 (in {path}) vs 256",
        f'--env-option: {{}} (in {path}) vs {{"a": 1}}',
    ]
    with pytest.raises(FileNotFoundError, match="missing.h5"):
        pairs_differences(tmp_path / "missing.h5", want)


def test_train_writes_checkpoint_metrics_and_resumes(
    tiny_rep: Path, row_pairs, wordset: Path
) -> None:
    for f in ("rep.pt", "last.pt", "config.yaml", "rep-metrics.json", "loss.png", "embeddings.png"):
        assert (tiny_rep / f).is_file(), f
    assert any((tiny_rep / "tb").iterdir())
    metrics = json.loads((tiny_rep / "rep-metrics.json").read_text())
    bank = SoundBank(wordset, "unseen")
    assert metrics["sound_intent_acc_unseen"] == pytest.approx(
        nearest_centroid_accuracy(tiny_rep, bank.features, bank.labels), abs=1e-6
    )
    assert metrics["unseen_clips"] == len(bank.labels)
    n = metrics["heldout_pairs"]  # the empty head is right on a whole number of held-out pairs
    assert n > 0 and metrics["image_empty_acc"] * n == pytest.approx(
        round(metrics["image_empty_acc"] * n), abs=1e-6
    )
    model = load_representation(tiny_rep)
    assert model.centroids.shape == (4, 32)
    # Resume: training again with the same config finds last.pt at the final epoch, trains nothing.
    before = (tiny_rep / "last.pt").stat().st_mtime
    train_representation(
        row_pairs, RepTrainConfig(epochs=3, batch_size=64), tiny_rep, progress=False
    )
    assert (tiny_rep / "last.pt").stat().st_mtime == before


def test_training_reduces_the_loss(tiny_rep: Path) -> None:
    """Real optimisation on tiny data: the loss of the last epoch is well below the first."""
    history = json.loads((tiny_rep / "history.json").read_text())
    assert len(history) == 3
    assert history[-1]["loss"] < history[0]["loss"] - 0.2


def test_group_norm_encoders_round_trip(tmp_path: Path) -> None:
    from difvar.representation.train import save_representation

    model = DifVAR(RepModelConfig(norm="group")).eval()
    assert any(isinstance(m, torch.nn.GroupNorm) for m in model.modules())
    img = torch.randint(0, 256, (4, 3, 64, 64), dtype=torch.uint8)
    snd = torch.randn(4, 100, 40)
    save_representation(model, tmp_path / "rep.pt")
    back = load_representation(tmp_path / "rep.pt")
    assert back.cfg.norm == "group"
    torch.testing.assert_close(back.embed_images(img), model.embed_images(img))
    torch.testing.assert_close(back.embed_sounds(snd), model.embed_sounds(snd))
    # checkpoints written before the field existed load without normalisation
    old = DifVAR(RepModelConfig(norm="none")).eval()
    payload = {"state_dict": old.state_dict(), "model_config": old.cfg.model_dump()}
    del payload["model_config"]["norm"]
    torch.save(payload, tmp_path / "old.pt")
    back_old = load_representation(tmp_path / "old.pt")
    assert back_old.cfg.norm == "none"
    torch.testing.assert_close(back_old.embed_images(img), old.embed_images(img))


def test_sound_only_training_keeps_the_image_branch(tiny_rep: Path, row_pairs, tmp_path) -> None:
    """train_branches='sound': f^S and g^S learn, every image-side weight (so h^I, v^I and the
    reward's image term) stays bit-identical; without init it is refused."""
    init = load_representation(tiny_rep)
    cfg = RepTrainConfig(epochs=2, batch_size=64, lr=3e-3, train_branches="sound")
    train_representation(row_pairs, cfg, tmp_path / "s", init=init, progress=False)
    after = load_representation(tmp_path / "s")
    before_sd, after_sd = init.state_dict(), after.state_dict()
    changed = {
        k for k in before_sd if k != "centroids" and not torch.equal(before_sd[k], after_sd[k])
    }
    assert changed and all(k.startswith(("f_sound.", "g_sound.")) for k in changed), changed
    assert any(k.startswith("f_sound.conv") for k in changed)
    img = torch.as_tensor(row_pairs.images[:16])
    torch.testing.assert_close(after.embed_images(img), init.embed_images(img), rtol=0, atol=0)
    with pytest.raises(ValueError, match="init"):
        train_representation(row_pairs, cfg, tmp_path / "t", progress=False)

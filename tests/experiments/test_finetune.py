import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
import soundfile as sf
from stable_baselines3 import PPO

from difvar.config import EvalConfig, FinetuneConfig
from difvar.experiments.finetune import finetune_experiment
from difvar.experiments.user import collect_user_pairs, goal_sounds_from_key, key_path
from difvar.methods import get_method
from difvar.representation.user_pairs import UserPairsError, load_user_pairs


def _tone(sr: int, seconds: float = 0.4) -> np.ndarray:
    t = np.arange(int(sr * seconds)) / sr
    return (0.3 * np.sin(2 * np.pi * 330 * t)).astype(np.float32)


def _image(path: Path, size: int) -> None:
    rng = np.random.default_rng(len(str(path)))
    imageio.imwrite(path, rng.integers(0, 255, (size, size, 3), dtype=np.uint8))


def test_folder_of_pairs_any_format(tmp_path: Path) -> None:
    _image(tmp_path / "lamp.png", 64)
    sf.write(tmp_path / "lamp.wav", _tone(16000), 16000)
    _image(tmp_path / "tv.jpg", 200)  # resized
    sf.write(tmp_path / "tv.wav", np.c_[_tone(44100), _tone(44100)], 44100)  # stereo 44.1 kHz
    _image(tmp_path / "nothing.png", 64)
    sf.write(tmp_path / "nothing.wav", np.zeros(8000, np.float32), 16000)  # silence = empty
    pairs = load_user_pairs(tmp_path)
    assert pairs.names == ["lamp", "nothing", "tv"]
    assert pairs.images.shape == (3, 3, 64, 64) and pairs.images.dtype == np.uint8
    assert pairs.sounds.shape == (3, 100, 40)
    assert pairs.empty.tolist() == [False, True, False]


def test_problems_are_listed_by_name(tmp_path: Path) -> None:
    _image(tmp_path / "a.png", 64)
    sf.write(tmp_path / "a.wav", _tone(16000), 16000)
    _image(tmp_path / "orphan.png", 64)
    sf.write(tmp_path / "lonely.wav", _tone(16000), 16000)
    (tmp_path / "broken.png").write_bytes(b"not a png")
    sf.write(tmp_path / "broken.wav", _tone(16000), 16000)
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(UserPairsError) as e:
        load_user_pairs(tmp_path)
    named = {f for f, _ in e.value.problems}
    assert named == {"orphan.png", "lonely.wav", "broken.png", "notes.txt"}
    kept = load_user_pairs(tmp_path, skip_bad=True)
    assert kept.names == ["a"] and len(kept.problems) == 4


def test_csv_manifest(tmp_path: Path) -> None:
    _image(tmp_path / "x.png", 32)
    sf.write(tmp_path / "x.wav", _tone(22050), 22050)
    (tmp_path / "pairs.csv").write_text("image,sound\nx.png,x.wav\nmissing.png,x.wav\n")
    with pytest.raises(UserPairsError, match="missing.png"):
        load_user_pairs(tmp_path / "pairs.csv")
    (tmp_path / "ok.csv").write_text("image,sound\nx.png,x.wav\n")
    assert len(load_user_pairs(tmp_path / "ok.csv")) == 1


def test_simulated_user_gives_unlabelled_pairs(wordset: Path, tmp_path: Path) -> None:
    folder = collect_user_pairs("row", tmp_path / "user", 10, seed=3, negatives=True)
    files = sorted(p.name for p in folder.iterdir())
    assert len([f for f in files if f.endswith(".png")]) == 10
    assert all(f.startswith("pair_") for f in files), "no intent in the file names"
    assert key_path(folder).is_file() and not (folder / key_path(folder).name).exists()
    pairs = load_user_pairs(folder)
    assert pairs.negative_sounds is not None and pairs.negative_sounds.shape == pairs.sounds.shape
    feats, labels = goal_sounds_from_key(folder, pairs.names, pairs.sounds)
    assert np.array_equal(labels == 4, pairs.empty)
    # the user's voices are unseen speakers
    key = json.loads(key_path(folder).read_text())
    assert all(p["clip"] is None or "/unseen/" in p["clip"] for p in key["pairs"])


def test_finetune_run_and_label_usage(tiny_run: Path, wordset: Path, tmp_path: Path) -> None:
    folder = collect_user_pairs("row", tmp_path / "user", 12, seed=1)
    pairs = load_user_pairs(folder)
    goals = goal_sounds_from_key(folder, pairs.names, pairs.sounds)
    cfg = FinetuneConfig(
        old_pairs=64, rep_epochs=1, batch_size=32, rl_steps=64, n_envs=2, rl_learning_rate=5e-5
    )
    out = tmp_path / "ft"
    method = get_method("difvar-flat")
    info = method.finetune(tiny_run, pairs, out, cfg, goal_sounds=goals, progress=False)
    assert info["label_usage"]["total"] == 12 and info["domain"] == "unseen"
    # PPO continues with the fine-tuning step size, not the trained policy's own.
    trained, tuned = PPO.load(tiny_run / "policy.zip"), PPO.load(out / "policy.zip")
    assert trained.learning_rate != 5e-5 and trained.target_kl is None
    assert tuned.learning_rate == 5e-5 and tuned.target_kl == cfg.rl_target_kl == 0.02
    assert tuned.lr_schedule(1.0) == 5e-5
    for f in (
        "rep.pt",
        "policy.zip",
        "config.yaml",
        "run.json",
        "finetune.json",
        "goal_sounds.npz",
    ):
        assert (out / f).is_file(), f
    ft = json.loads((out / "finetune.json").read_text())
    assert ft["user_pairs"] == 12 and ft["old_pairs"] == 64
    ev = method.evaluate(
        out, EvalConfig(domain="unseen", episodes_per_intent=1, seeds=1), progress=False
    )
    assert ev["label_usage"]["total"] == 12


def test_sound_only_finetune_keeps_the_policy(
    tiny_run: Path, wordset: Path, tmp_path: Path
) -> None:
    """train_branches='sound' + rl_steps 0: a person's voice taught without RL. The policy file
    is the trained one, byte for byte; the image side of Dif-VAR is unchanged, its sound side
    is not; the run evaluates; the methods that cannot do it say so."""
    import torch

    from difvar.representation import load_representation

    folder = collect_user_pairs("row", tmp_path / "user", 12, seed=2)
    pairs = load_user_pairs(folder)
    cfg = FinetuneConfig(
        old_pairs=64, rep_epochs=2, batch_size=32, rl_steps=0, train_branches="sound", n_envs=2
    )
    out = tmp_path / "voice"
    method = get_method("difvar-flat")
    info = method.finetune(tiny_run, pairs, out, cfg, progress=False)
    assert (out / "policy.zip").read_bytes() == (tiny_run / "policy.zip").read_bytes()
    assert info["label_usage"]["total"] == 12 and info["label_usage"]["rl_steps"] == 0
    assert info["finetuned_from"] == str(tiny_run)
    before, after = load_representation(tiny_run / "rep.pt"), load_representation(out / "rep.pt")
    b, a = before.state_dict(), after.state_dict()
    assert all(
        torch.equal(b[k], a[k]) for k in b if k.startswith(("f_image.", "g_image.", "b_image."))
    )
    assert any(not torch.equal(b[k], a[k]) for k in b if k.startswith("f_sound."))
    ev = method.evaluate(
        out, EvalConfig(domain="original", episodes_per_intent=1, seeds=1), progress=False
    )
    assert ev["label_usage"]["total"] == 12
    with pytest.raises(ValueError, match="train_branches"):
        FinetuneConfig(rl_steps=0)
    with pytest.raises(ValueError, match="--train-branches sound"):
        get_method("var").check_finetune(cfg)
    with pytest.raises(ValueError, match="--rl-steps 0"):
        get_method("difvar-hier").check_finetune(cfg)


def test_finetune_experiment_table(tiny_run: Path, wordset: Path, tmp_path: Path) -> None:
    res = finetune_experiment(
        tiny_run,
        tmp_path / "exp",
        [0, 8],
        rl_steps=64,
        episodes_per_intent=1,
        finetune=FinetuneConfig(old_pairs=32, rep_epochs=1, batch_size=16, n_envs=2),
        progress=False,
    )
    assert set(res["cells"]) == {"0/0", "8/0"}
    assert res["cells"]["0/0"]["label_usage"] == 0 and res["cells"]["8/0"]["label_usage"] == 8
    table = (tmp_path / "exp" / "table.md").read_text()
    assert "| 0 |" in table and "| 8 |" in table
    assert (tmp_path / "exp" / "success_vs_labels.png").is_file()


@pytest.mark.parametrize(
    ("field", "branch"), [("sound_augment", "f_sound"), ("image_augment", "f_image")]
)
def test_finetuning_can_see_augmented_views(
    tiny_run: Path, wordset: Path, tmp_path: Path, field: str, branch: str
) -> None:
    """FinetuneConfig.sound_augment / image_augment reach Dif-VAR's fine-tuning: recorded in
    its config, and with the same seed and data only the augmented views make the encoders
    differ."""
    import torch
    import yaml

    from difvar.methods.finetune import FINETUNE_REP_DIR, finetune_representation
    from difvar.representation import load_representation

    pairs = load_user_pairs(collect_user_pairs("row", tmp_path / "user", 8, seed=2))
    weights = {}
    for share in (0.0, 0.5):
        cfg = FinetuneConfig(old_pairs=64, rep_epochs=1, batch_size=32, **{field: share})
        rep, _ = finetune_representation(tiny_run, pairs, tmp_path / f"ft-{share}", cfg, False)
        saved = yaml.safe_load((rep.parent / "config.yaml").read_text())
        assert saved[field] == share and rep.parent.name == FINETUNE_REP_DIR
        weights[share] = load_representation(rep).state_dict()
    differ = [k for k in weights[0.0] if not torch.equal(weights[0.0][k], weights[0.5][k])]
    assert any(k.startswith(branch) for k in differ)


def test_a_later_setting_at_its_default_keeps_finished_cells() -> None:
    kw = FinetuneConfig().cell_kwargs()
    assert "sound_augment" not in kw and "rl_steps" not in kw and "seed" not in kw
    assert FinetuneConfig(**kw) == FinetuneConfig()  # a cell rebuilds the same settings
    assert "image_augment" not in kw
    changed = FinetuneConfig(sound_augment=0.5).cell_kwargs()
    assert changed["sound_augment"] == 0.5 and FinetuneConfig(**changed).sound_augment == 0.5
    changed = FinetuneConfig(image_augment=0.5).cell_kwargs()
    assert changed["image_augment"] == 0.5 and "sound_augment" not in changed

"""Nothing lost, nothing mixed (issue 16): run folders that resume or refuse, inputs that must
agree, checkpoints that survive a kill, truncated files named, destinations checked first.

Tiny budgets: the trained representation and run of ``conftest.py``, PPO runs of a few
hundred steps.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from difvar.cli import app
from difvar.config import FinetuneConfig, PPOConfig, RLConfig
from difvar.methods.base import run_config
from difvar.methods.finetune import check_finetune_inputs
from difvar.representation import load_pairs, load_representation, save_pairs
from difvar.rl.ppo import checkpoint_interval, latest_checkpoint
from difvar.rl.train import rep_mismatches, train_rl
from difvar.utils import path_sha256, prepare_run_folder, read_json, write_json

runner = CliRunner()


def _cli(args: list[str]) -> tuple[int, str]:
    res = runner.invoke(app, [str(a) for a in args])
    return res.exit_code, res.output.strip()


def _refused(args: list[str], *needles: str) -> str:
    code, out = _cli(args)
    assert code == 2, (code, out)
    assert "Traceback" not in out, out
    line = out.splitlines()[-1]  # earlier lines say what was read (e.g. the user pairs)
    assert line.startswith("error:") and out.count("error:") == 1, out
    for n in needles:
        assert n in line, (n, out)
    return line


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.fixture
def pairs_file(row_pairs, tmp_path: Path) -> Path:
    path = tmp_path / "pairs.h5"
    save_pairs(path, row_pairs.subset(list(range(160))))
    return path


# ---------------------------------------------------------------- run folders: resume or refuse


def test_finetune_never_writes_into_its_input_run(tiny_run: Path, tmp_path: Path) -> None:
    before = path_sha256(tiny_run / "policy.zip"), path_sha256(tiny_run / "rep.pt")
    (tmp_path / "p").mkdir()
    _refused(["finetune", "--run", tiny_run, "--pairs", tmp_path / "p", "--out", tiny_run],
             "is the trained run")  # fmt: skip
    _refused(["finetune", "--run", tiny_run, "--pairs", tmp_path / "p", "--out", tiny_run.parent],
             "is the trained run")  # fmt: skip
    assert (path_sha256(tiny_run / "policy.zip"), path_sha256(tiny_run / "rep.pt")) == before
    with pytest.raises(ValueError, match="cannot be the trained run"):
        from difvar.methods import get_method

        get_method("difvar-flat").finetune(tiny_run, None, tiny_run, FinetuneConfig())  # type: ignore[arg-type]


def test_run_record_resumes_or_names_what_differs(tmp_path: Path) -> None:
    out = tmp_path / "run"
    rec = {"command": "train-rl", "options": {"reward": "ic+", "steps": 10},
           "inputs": {"rep": {"path": "/a", "sha256": "1" * 64}}}  # fmt: skip
    assert prepare_run_folder(out, rec, resumable=("steps",)) == "new"
    (out / "policy.zip").write_bytes(b"old policy")
    more = {**rec, "options": {"reward": "ic+", "steps": 20}}
    assert prepare_run_folder(out, more, resumable=("steps",)) == "resume"
    assert (out / "policy.zip").is_file() and read_json(out / "made-by.json") == more
    other = {"command": "train-rl", "options": {"reward": "i", "steps": 20},
             "inputs": {"rep": {"path": "/b", "sha256": "2" * 64}}}  # fmt: skip
    with pytest.raises(ValueError) as e:
        prepare_run_folder(out, other, resumable=("steps",))
    assert "--reward: ic+ (in the folder) vs i" in str(e.value) and "--rep: /a" in str(e.value)
    assert "--force" in str(e.value) and (out / "policy.zip").is_file()
    assert prepare_run_folder(out, other, force=True) == "replaced"
    assert sorted(p.name for p in out.iterdir()) == ["made-by.json"]
    # a folder of other files is never emptied, not even with --force
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("x")
    with pytest.raises(ValueError, match="no record"):
        prepare_run_folder(mine, rec, force=True)
    assert (mine / "thesis.tex").is_file()


def test_a_record_from_before_an_option_existed_resumes_with_its_default(tmp_path: Path) -> None:
    out = tmp_path / "run"
    old = {"command": "train-rl", "options": {"steps": 10, "ppo": {"ent_coef": 0.01}}, "inputs": {}}
    prepare_run_folder(out, old)
    (out / "policy.zip").write_bytes(b"old policy")
    defaults = {"steps": 1, "ppo": {"ent_coef": 0.01, "ent_coef_final": None}}
    now = {**old, "options": {"steps": 10, "ppo": {"ent_coef": 0.01, "ent_coef_final": None}}}
    assert prepare_run_folder(out, now, defaults=defaults) == "resume"
    assert read_json(out / "made-by.json") == now  # the record now names the new option
    other = {**old, "options": {"steps": 10, "ppo": {"ent_coef": 0.01, "ent_coef_final": 0.0}}}
    with pytest.raises(ValueError, match="--ppo: "):
        prepare_run_folder(out, other, defaults=defaults)
    assert (out / "policy.zip").is_file()


def test_train_rl_cli_resumes_and_refuses_other_arguments(tiny_rep: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    base = ["train-rl", "--out", out, "--rep", tiny_rep, "--steps", "64", "--n-envs", "1"]
    code, text = _cli(base)
    assert code == 0, text
    assert read_json(out / "made-by.json")["options"]["reward"] == "ic+"
    code, text = _cli(base)  # same arguments: resumes (nothing left to train)
    assert code == 0 and "continuing" in text, text
    policy = path_sha256(out / "policy.zip")
    _refused([*base, "--reward", "i"], "--reward: ic+ (in the folder) vs i", "--force")
    other_rep = tmp_path / "rep2"
    shutil.copytree(tiny_rep, other_rep)
    torch.save({**torch.load(other_rep / "rep.pt", weights_only=False), "x": 1},
               other_rep / "rep.pt")  # fmt: skip
    _refused(["train-rl", "--out", out, "--rep", other_rep, "--steps", "64", "--n-envs", "1"],
             "--rep:", "sha256")  # fmt: skip
    assert path_sha256(out / "policy.zip") == policy
    assert run_config(out).reward == "ic+"
    (tmp_path / "afile").write_text("x")
    _refused(["train-rl", "--out", tmp_path / "afile", "--rep", tiny_rep], "existing file")


def test_train_rl_cli_trains_a_features_policy_that_remembers_views(
    tiny_rep: Path, tmp_path: Path
) -> None:
    out = tmp_path / "fs"
    base = ["train-rl", "--out", out, "--rep", tiny_rep, "--steps", "64", "--n-envs", "1",
            "--extractor", "features", "--scale-embeddings"]  # fmt: skip
    code, text = _cli([*base, "--frame-stack", "2"])
    assert code == 0, text
    ppo = run_config(out).ppo
    assert (ppo.extractor, ppo.scale_embeddings, ppo.frame_stack) == ("features", True, 2)
    _refused([*base, "--frame-stack", "3"], "frame_stack", "--force")


def test_train_rl_cli_trains_a_policy_on_dif_var_s_convolution_map(
    tiny_rep: Path, tmp_path: Path
) -> None:
    """--image-features map: the features policy reads the encoder's last convolution map,
    recorded in the run's config; asked of an image extractor, one line and exit 2."""
    from stable_baselines3 import PPO

    from difvar.representation import load_representation

    out = tmp_path / "map"
    base = ["train-rl", "--out", out, "--rep", tiny_rep, "--steps", "64", "--n-envs", "1"]
    code, text = _cli([*base, "--extractor", "features", "--image-features", "map"])
    assert code == 0, text
    assert run_config(out).ppo.image_features == "map"
    map_dim = load_representation(tiny_rep).image_features_dim("map")
    assert map_dim != load_representation(tiny_rep).feature_dim
    assert PPO.load(out / "policy.zip").observation_space["h_image"].shape == (map_dim,)
    _refused([*base, "--extractor", "features"], "image_features", "--force")
    code, text = _cli(["train-rl", "--out", tmp_path / "kp", "--rep", tiny_rep,
                       "--extractor", "keypoints", "--image-features", "map"])  # fmt: skip
    assert code == 2 and "--image-features map needs --extractor features" in text, text
    assert not (tmp_path / "kp").exists()


def test_train_rep_init_goes_on_from_the_given_weights(
    tiny_rep: Path, pairs_file: Path, tmp_path: Path
) -> None:
    """--init: one epoch at a tiny learning rate stays next to the given Dif-VAR (a fresh
    network would not), the input is recorded, and its config is the one trained."""
    out = tmp_path / "cont"
    args = ["train-rep", "--pairs", pairs_file, "--out", out, "--epochs", "1", "--lr", "1e-7"]
    code, text = _cli([*args, "--init", tiny_rep])
    assert code == 0, text
    start, cont = load_representation(tiny_rep), load_representation(out)
    w0, w1 = dict(start.named_parameters()), dict(cont.named_parameters())  # not BN stats
    drift = max(float((w0[k].float() - w1[k].float()).abs().max().detach()) for k in w0)
    assert read_json(out / "made-by.json")["inputs"]["init"]["sha256"] == path_sha256(
        tiny_rep / "rep.pt"
    )
    fresh = tmp_path / "fresh"
    assert _cli([*args[:4], fresh, *args[5:], "--seed", "1"])[0] == 0
    w2 = dict(load_representation(fresh).named_parameters())
    assert drift < 0.01 * max(float((w0[k].float() - w2[k].float()).abs().max()) for k in w0)


# ---------------------------------------------------------------- inputs that must agree


def test_inputs_of_another_sound_set_env_or_size_are_refused(
    tiny_rep: Path, pairs_file: Path, tmp_path: Path, tiny_run: Path
) -> None:
    _refused(["train-rep", "--pairs", pairs_file, "--out", tmp_path / "r", "--sounds",
              "gsc-objects"], "--sounds gsc-objects", "wordset")  # fmt: skip
    _refused(["train-rl", "--out", tmp_path / "r", "--rep", tiny_rep, "--sounds", "gsc-objects"],
             "sound set: wordset", "vs gsc-objects")  # fmt: skip
    _refused(["train-rl", "--out", tmp_path / "r", "--rep", tiny_rep, "--env", "desk"],
             "env: RowEnv", "desk", "intents")  # fmt: skip
    assert not (tmp_path / "r").exists()
    (bad,) = rep_mismatches(tiny_rep, RLConfig(image_size=32))
    assert bad.startswith("image size: 64") and "vs 32" in bad
    with pytest.raises(ValueError, match="sound set"):
        train_rl(RLConfig(sounds="gsc-objects"), tiny_rep, tmp_path / "lib", progress=False)
    # fine-tuning's old pairs (D_old) of another sound set
    other = load_pairs(pairs_file)
    other.attrs["sounds"] = "gsc-objects"
    save_pairs(tmp_path / "other.h5", other)
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    write_json(
        run / "run.json", {**read_json(run / "run.json"), "pairs_file": str(tmp_path / "other.h5")}
    )
    with pytest.raises(ValueError, match="gsc-objects"):
        check_finetune_inputs(run, run_config(run), FinetuneConfig())


# ---------------------------------------------------------------- checkpoints that survive a kill


def test_short_runs_checkpoint_and_skip_a_truncated_one(
    tiny_rep: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    ppo = PPOConfig(n_steps=32, batch_size=32, n_epochs=1)
    cfg = RLConfig(steps=128, n_envs=2, vec_env="dummy", ppo=ppo)
    assert checkpoint_interval(cfg) == 64  # one rollout; 128 // 10 would be smaller
    assert checkpoint_interval(cfg.model_copy(update={"steps": 10**7})) == 50_000
    run = tmp_path / "run"
    train_rl(cfg, tiny_rep, run, progress=False)
    ck = sorted(p.name for p in (run / "checkpoints").glob("*.zip"))
    assert ck == ["ppo_128_steps.zip", "ppo_64_steps.zip"]
    assert not list((run / "checkpoints").glob(".*")), "no temporaries left"
    _truncate(run / "checkpoints" / "ppo_128_steps.zip")
    assert latest_checkpoint(run) == run / "checkpoints" / "ppo_64_steps.zip"
    info = train_rl(cfg.model_copy(update={"steps": 192}), tiny_rep, run, progress=False)
    err = capfd.readouterr().err
    assert "ppo_128_steps.zip is not a complete zip file" in err
    assert "resuming from step 64 of 192" in err
    assert info["steps"] == 192


def test_truncated_files_are_named_with_what_to_do(
    tiny_rep: Path, pairs_file: Path, row_pairs, tmp_path: Path
) -> None:
    rep = tmp_path / "rep.pt"
    shutil.copyfile(tiny_rep / "rep.pt", rep)
    _truncate(rep)
    with pytest.raises(ValueError, match=r"rep\.pt: unreadable checkpoint .*train-rep"):
        load_representation(rep)
    _truncate(pairs_file)
    with pytest.raises(ValueError, match=r"pairs\.h5: unreadable pairs file.*difvar collect"):
        load_pairs(pairs_file)
    out = tmp_path / "train"
    out.mkdir()
    shutil.copyfile(tiny_rep / "rep.pt", out / "last.pt")
    _truncate(out / "last.pt", 0.3)
    from difvar.config import RepTrainConfig
    from difvar.representation import train_representation

    with pytest.raises(ValueError, match=r"last\.pt: unreadable checkpoint.*delete it"):
        train_representation(
            row_pairs, RepTrainConfig(epochs=1, batch_size=64), out, progress=False
        )


def test_finetune_checks_every_input_before_work(tiny_run: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    _truncate(run / "policy.zip")
    (tmp_path / "p").mkdir()
    _refused(["finetune", "--run", run, "--pairs", tmp_path / "p", "--out", tmp_path / "ft"],
             "policy.zip", "not a complete")  # fmt: skip
    shutil.copyfile(tiny_run / "policy.zip", run / "policy.zip")
    _truncate(run / "rep.pt")
    _refused(["finetune", "--run", run, "--pairs", tmp_path / "p", "--out", tmp_path / "ft"],
             "rep.pt", "unreadable")  # fmt: skip
    assert not (tmp_path / "ft").exists()


def test_a_killed_pairs_save_leaves_nothing_behind(row_pairs, tmp_path: Path) -> None:
    target = tmp_path / "pairs.h5"
    # what a save killed mid-write leaves: atomic_path's hidden temporary of this target
    stale = tmp_path / ".pairs.h5.k1ll3d.h5"
    stale.write_bytes(b"\0" * 1000)
    unrelated = tmp_path / ".other.h5.x.h5"
    unrelated.write_bytes(b"keep")
    save_pairs(target, row_pairs.subset(list(range(20))))
    assert not stale.exists() and unrelated.exists()
    assert len(load_pairs(target)) == 20


def test_a_really_killed_save_is_cleaned_by_the_next(row_pairs, tmp_path: Path) -> None:
    big = tmp_path / "big.h5"
    save_pairs(big, row_pairs)
    code = (
        "import sys, numpy as np; from difvar.representation import load_pairs, save_pairs;"
        "from difvar.representation.pairs import PairData;"
        f"d = load_pairs({str(big)!r}); d = PairData.concat([d] * 15);"
        "print('go', flush=True);"
        f"save_pairs({str(tmp_path / 'p.h5')!r}, d)"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2] / "src")}
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env)
    assert proc.stdout is not None and proc.stdout.readline().strip() == b"go"
    import time

    deadline = time.time() + 60
    while not list(tmp_path.glob(".p.h5.*")) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.005)
    proc.kill()
    proc.wait()
    if not list(tmp_path.glob(".p.h5.*")):
        pytest.skip("the save finished before it could be killed")
    save_pairs(tmp_path / "p.h5", row_pairs.subset(list(range(10))))
    assert not list(tmp_path.glob(".p.h5.*")) and len(load_pairs(tmp_path / "p.h5")) == 10


def test_finetune_cli_resumes_and_refuses_other_pairs(tiny_run: Path, wordset: Path,
                                                      tmp_path: Path) -> None:  # fmt: skip
    from difvar.experiments.user import collect_user_pairs

    p1 = collect_user_pairs("row", tmp_path / "u1", 12, seed=1)
    p2 = collect_user_pairs("row", tmp_path / "u2", 6, seed=2)
    before = path_sha256(tiny_run / "policy.zip")
    out = tmp_path / "ft"
    args = ["finetune", "--run", tiny_run, "--out", out, "--old-pairs", "32", "--rep-epochs", "1",
            "--rl-steps", "64"]  # fmt: skip
    code, text = _cli([*args, "--pairs", p1])
    assert code == 0 and "fine-tuned" in text, text
    assert read_json(out / "made-by.json")["inputs"]["pairs"]["path"] == str(p1.resolve())
    code, text = _cli([*args, "--pairs", p1])
    assert code == 0 and "continuing" in text, text
    policy = path_sha256(out / "policy.zip")
    _refused([*args, "--pairs", p2], "--pairs:", str(p1.resolve()), str(p2.resolve()))
    assert path_sha256(out / "policy.zip") == policy
    assert path_sha256(tiny_run / "policy.zip") == before


def test_collect_does_not_replace_other_pairs(wordset: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.h5"
    code, text = _cli(["collect", "--out", out, "--n", "20"])
    assert code == 0 and "wrote 20 pairs" in text, text
    before = path_sha256(out)
    code, text = _cli(["collect", "--out", out, "--n", "20"])
    assert code == 0 and "nothing to do" in text and path_sha256(out) == before, text
    _refused(["collect", "--out", out, "--n", "30", "--seed", "1"], "--n: 20", "vs 30", "--seed")
    assert path_sha256(out) == before
    code, text = _cli(["collect", "--out", out, "--n", "30", "--force"])
    assert code == 0 and len(load_pairs(out)) == 30, text


def test_a_run_from_before_run_records_resumes_only_if_it_matches(tiny_rep: Path,
                                                                  tmp_path: Path) -> None:  # fmt: skip
    from difvar.config import save_config

    legacy = tmp_path / "legacy"
    legacy.mkdir()
    save_config(RLConfig(steps=64, n_envs=1, checkpoint_every=50_000), legacy / "config.yaml")
    shutil.copyfile(tiny_rep / "rep.pt", legacy / "rep.pt")
    other = tmp_path / "other"
    shutil.copytree(legacy, other)
    args = ["--rep", tiny_rep, "--steps", "64", "--n-envs", "1"]
    _refused(["train-rl", "--out", other, *args, "--reward", "i"], "no record", "--force")
    code, text = _cli(["train-rl", "--out", legacy, *args])
    assert code == 0 and "continuing" in text, text
    assert (legacy / "policy.zip").is_file() and (legacy / "made-by.json").is_file()

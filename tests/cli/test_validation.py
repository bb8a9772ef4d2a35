"""Every number and name is checked where it enters: one line, exit 2, no traceback (issue 16).

These run the real CLI (Typer's runner) and stop before any work, so each takes well under a
second; the last ones use the tiny trained representation and run of ``conftest.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from difvar.cli import app
from difvar.config import EvalConfig, RLConfig, save_config
from difvar.rl.evaluate import summarize
from difvar.utils import write_json

runner = CliRunner()


def _refused(args: list[str], *needles: str) -> str:
    """Run ``difvar ARGS``: exit 2, one line, naming each of ``needles``; returns the line."""
    res = runner.invoke(app, args)
    out = res.output.strip()
    assert res.exit_code == 2, (res.exit_code, out, res.exception)
    assert "Traceback" not in out and len(out.splitlines()) == 1, out
    for n in needles:
        assert n in out, (n, out)
    return out


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["collect", "--out", "x.h5", "--n", "0"], ["--n", "greater than or equal to 1", "0"]),
        (["collect", "--out", "x.h5", "--n", "-3"], ["--n", "-3"]),
        (["collect", "--out", "x.h5", "--image-size", "0"], ["--image-size", "16"]),
        (["collect", "--out", "x.h5", "--domain", "nosuch"], ["--domain", "'original'"]),
        (["collect", "--out", "x.h5", "--env", "nosuch"], ["--env", "nosuch", "row"]),
        (["collect", "--out", "x.h5", "--sounds", "nosuch"], ["--sounds", "wordset"]),
        (["collect", "--out", "x.h5", "--near-miss", "0.3"], ["--near-miss", "only row-real"]),
        (["collect", "--out", "x.h5", "--near-miss", "2"], ["--near-miss"]),
        (["collect", "--out", "x.h5", "--env-option", "nosuch=1"], ["--env-option", "nosuch"]),
        (["train-rl", "--out", "r", "--rep", "none", "--steps", "-5"], ["--steps", "-5"]),
        (["train-rl", "--out", "r", "--rep", "none", "--n-envs", "0"], ["--n-envs"]),
        (["train-rl", "--out", "r", "--rep", "none", "--reward", "nosuch"], ["--reward", "'ic+'"]),
        (["train-rl", "--out", "r", "--env", "nosuch"], ["--env", "nosuch"]),
        (["train-rl", "--out", "r", "--method", "nosuch"], ["--method", "difvar-flat"]),
        (["train-rl", "--out", "r"], ["--rep", "train-rep"]),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--method", "difvar-hier"]
            + ["--goal-sampling", "by_failure"],
            ["--goal-sampling by_failure", "difvar-hier", "fixed goal"],
        ),
        (["train-rl", "--out", "r", "--rep", "no/such/rep"], ["no/such/rep", "no such"]),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--checkpoint-every", "0"],
            ["--checkpoint-every"],
        ),
        (["train-rep", "--pairs", "p.h5", "--out", "o", "--epochs", "0"], ["--epochs"]),
        (["train-rep", "--pairs", "p.h5", "--out", "o", "--batch-size", "0"], ["--batch-size"]),
        (["train-rep", "--pairs", "no/such.h5", "--out", "o"], ["no/such.h5", "not found"]),
        (
            ["train-rep", "--pairs", "p.h5", "--out", "o", "--init", "no/such"],
            ["--init", "no/such", "no Dif-VAR checkpoint"],
        ),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--method", "e2e", "--action-memory", "2"],
            ["--action-memory", "e2e", "difvar-flat"],
        ),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--method", "e2e", "--self-imitation", "1"],
            ["--self-imitation", "e2e", "difvar-flat"],
        ),
        (["train-rl", "--out", "r", "--rep", "x", "--self-imitation", "-1"], ["--self-imitation"]),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--method", "e2e", "--goal-augment", "0.5"],
            ["--goal-augment", "e2e", "difvar-flat"],
        ),
        (["train-rl", "--out", "r", "--rep", "x", "--goal-augment", "2"], ["--goal-augment"]),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--env", "desk", "--env-option", "nosuch=1"],
            ["--env-option nosuch", "no such option", "start_path_remaining"],
        ),
        (
            ["train-rl", "--out", "r", "--rep", "x", "--env", "home", "--env-option", "visit"],
            ["--env-option 'visit'", "KEY=VALUE"],
        ),
        (
            ["finetune", "--run", "r", "--pairs", "p", "--out", "o", "--rl-steps", "-1"],
            ["--rl-steps"],
        ),
        (["finetune", "--run", "r", "--pairs", "p", "--out", "o", "--rl-lr", "0"], ["--rl-lr"]),
        (
            ["finetune", "--run", "r", "--pairs", "p", "--out", "o", "--rl-steps", "0"],
            ["--rl-steps 0", "--train-branches sound"],
        ),
        (
            ["finetune", "--run", "r", "--pairs", "p", "--out", "o", "--train-branches", "eyes"],
            ["--train-branches"],
        ),
        (["train-rep", "--pairs", "p.h5", "--out", "o", "--train-branches", "sound"], ["--init"]),
        (["finetune", "--run", "no/such", "--pairs", ".", "--out", "o"], ["no/such", "no such"]),
        (["finetune", "--run", ".", "--pairs", "no/such", "--out", "o"], ["--pairs", "no/such"]),
        (["evaluate", "--run", "r", "--episodes-per-intent", "0"], ["--episodes-per-intent"]),
        (["evaluate", "--run", "r", "--seeds", "0"], ["--seeds"]),
        (["evaluate", "--run", "r", "--domain", "nosuch"], ["--domain"]),
        (["evaluate", "--run", "r", "--method", "nosuch"], ["--method"]),
        (["collect-user-pairs", "--env", "nosuch", "--out", "u", "--labels", "3"], ["--env"]),
        (["collect-user-pairs", "--env", "row", "--out", "u", "--labels", "0"], ["--n"]),
        (["demo", "--rl-steps", "0"], ["--rl-steps"]),
        (["demo", "--rep-threads", "0"], ["--rep-threads"]),
    ],
)
def test_bad_values_are_one_line_errors(
    args: list[str], needles: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    _refused(args, *needles)
    assert not any(tmp_path.iterdir()), "nothing is written before the inputs are checked"


def test_no_json_file_holds_nan(tmp_path: Path) -> None:
    res = summarize(
        {"a": [], "b": []}, EvalConfig.model_construct(episodes_per_intent=0), "row", "m"
    )
    write_json(tmp_path / "e.json", {**res, "inf": float("inf"), "arr": np.array([np.nan, 1.0])})

    def refuse(name: str) -> None:
        raise AssertionError(f"{name} in JSON")

    data = json.loads((tmp_path / "e.json").read_text(), parse_constant=refuse)
    assert data["success_rate"] is None and data["inf"] is None and data["arr"] == [None, 1.0]


def test_evaluate_refuses_folders_without_a_policy(tiny_rep: Path, tmp_path: Path) -> None:
    killed = tmp_path / "killed"
    killed.mkdir()
    save_config(RLConfig(), killed / "config.yaml")  # what a killed train-rl left
    _refused(["evaluate", "--run", str(killed)], "no trained policy", "resume")
    _refused(["evaluate", "--run", str(tiny_rep)], "train-rep", "not a", "train-rl --rep")
    _refused(["evaluate", "--run", str(tmp_path / "nosuch")], "no such folder")


def test_evaluate_refuses_a_run_whose_env_was_changed(tiny_run: Path, tmp_path: Path) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    cfg = RLConfig.model_validate(
        {**__import__("yaml").safe_load((run / "config.yaml").read_text()), "env": "desk"}
    )
    save_config(cfg, run / "config.yaml")
    _refused(["evaluate", "--run", str(run)], "config.yaml and rep.pt disagree", "desk")


def test_collect_user_pairs_never_replaces_a_folder_of_other_files(tmp_path: Path) -> None:
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.jpg").write_bytes(b"x")
    _refused(["collect-user-pairs", "--env", "row", "--out", str(photos), "--labels", "3"],
             "holds other files", "new or empty")  # fmt: skip
    assert (photos / "holiday.jpg").read_bytes() == b"x"


def test_quiet_output_silences_pybullet_c_prints(capfd: pytest.CaptureFixture[str]) -> None:
    import pybullet as p
    from pybullet_utils import bullet_client

    from difvar.utils import quiet_output

    with quiet_output():
        client = bullet_client.BulletClient(connection_mode=p.DIRECT)
    print("still here")
    client.disconnect()
    out = capfd.readouterr().out
    assert "argv[0]=" not in out and "still here" in out
    loud = bullet_client.BulletClient(connection_mode=p.DIRECT)  # the check can fail
    loud.disconnect()
    assert "argv[0]=" in capfd.readouterr().out


def test_world_options_are_the_env_s_keywords_read_as_json_and_checked_by_the_world(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from difvar.envs.options import check_world, world_options

    got = world_options("home", ["visit_memory=true", "episode_length=40"])
    assert got == {"visit_memory": True, "episode_length": 40}
    assert world_options("desk", ["start_path_remaining=100"]) == {"start_path_remaining": 100}
    assert world_options("row", []) == {}
    with pytest.raises(typer.Exit) as exit_info:
        check_world("desk", "mix-desk", {"start_path_remaining": 0})
    assert exit_info.value.exit_code == 2
    printed = capsys.readouterr()
    line = (printed.err or printed.out).strip()
    assert "--env-option: start_path_remaining must be >= 1" in line and len(line.splitlines()) == 1

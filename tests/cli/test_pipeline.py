import json
import os
from pathlib import Path

import yaml
from checks import assert_rates_add_up
from typer.testing import CliRunner

from difvar.cli import app
from difvar.pipeline import DemoBudget, run_demo


def test_demo_end_to_end_tiny(wordset: Path, tmp_path: Path) -> None:
    """The main job on a tiny budget: every stage runs and the summary is written."""
    out = tmp_path / "demo"
    summary = run_demo(
        out,
        DemoBudget(pairs=300, rep_epochs=1, rl_steps=512, n_envs=2, episodes_per_intent=1),
        progress=False,
    )
    saved = json.loads((out / "demo.json").read_text())
    assert saved["budget"]["rl_steps"] == 512 and saved["run_dir"].endswith("policy")
    evaluation = json.loads((out / "policy" / "eval-unseen.json").read_text())
    assert_rates_add_up(evaluation)  # 1 episode per intent: each intent 0 or 1
    assert summary["success_rate_unseen"] == evaluation["success_rate"]
    assert saved["per_intent"] == evaluation["per_intent"]
    rep_cfg = yaml.safe_load((out / "rep" / "config.yaml").read_text())
    assert rep_cfg["num_threads"] == min(DemoBudget().rep_threads, os.cpu_count() or 1)


def test_cli_collect_train_evaluate(wordset: Path, tiny_run: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["collect", "--out", str(tmp_path / "p.h5"), "--n", "60"])
    assert res.exit_code == 0, res.output
    assert "wrote 60 pairs" in res.output
    res = runner.invoke(
        app, ["evaluate", "--run", str(tiny_run), "--episodes-per-intent", "1", "--seeds", "1"]
    )
    assert res.exit_code == 0, res.output
    assert (tiny_run / "eval-unseen.json").is_file()
    res = runner.invoke(app, ["evaluate", "--run", str(tmp_path)])
    assert res.exit_code == 2 and "not a run" in res.output


def test_cli_collect_keeps_the_world_options(wordset: Path, tmp_path: Path) -> None:
    """--env-option reaches the world and the pairs file; the same file asked for without it
    is refused with the option named, not silently reused."""
    from difvar.representation.pairs import pairs_info

    runner = CliRunner()
    pairs = tmp_path / "p.h5"
    args = ["collect", "--out", str(pairs), "--n", "20", "--env-option", "aligned_start=false"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert json.loads(str(pairs_info(pairs)["env_kwargs"])) == {"aligned_start": False}
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "nothing to do" in res.output
    res = runner.invoke(app, args[:5])
    assert res.exit_code == 2 and "--env-option" in res.output, res.output


def test_cli_finetune_reports_bad_files(tiny_run: Path, tmp_path: Path) -> None:
    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "a.png").write_bytes(b"junk")
    res = CliRunner().invoke(
        app,
        ["finetune", "--run", str(tiny_run), "--pairs", str(folder), "--out", str(tmp_path / "o")],
    )
    assert res.exit_code == 2
    assert "a.png" in res.output

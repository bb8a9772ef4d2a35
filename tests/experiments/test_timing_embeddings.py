"""The experiments run as Ray grids on tiny budgets: Fig. 15 panels, Table 5 timing, Table 3
(methods x label budgets), success vs labels x RL steps, and the CLI's one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from checks import assert_whole_fraction
from typer.testing import CliRunner

from difvar.config import FinetuneConfig
from difvar.experiments.cli import app
from difvar.experiments.grid import GridOptions
from difvar.utils import read_json

ROW_RUN = Path(__file__).resolve().parents[2] / "checkpoints" / "row-wordset"

GRID = GridOptions(max_retries=0)
TINY_FT = FinetuneConfig(old_pairs=32, rep_epochs=1, batch_size=16, n_envs=2)


def test_embeddings_panels(tiny_rep: Path, row_pairs, tmp_path: Path) -> None:
    from difvar.experiments.embeddings import run_embeddings
    from difvar.representation import save_pairs

    save_pairs(tmp_path / "pairs.h5", row_pairs)
    res = run_embeddings(
        {"Dif-VAR": tiny_rep, "again": tiny_rep / "rep.pt"},
        tmp_path / "pairs.h5",
        tmp_path / "fig",
        n=120,
        grid=GRID,
        progress=False,
    )
    assert set(res["panels"]) == {"Dif-VAR", "again"} and not res["failed"]
    acc = res["panels"]["Dif-VAR"]["sound_to_image_centroid_acc"]
    assert acc == res["panels"]["again"]["sound_to_image_centroid_acc"]
    cell = json.loads((tmp_path / "fig" / "cells" / "fig15" / "Dif-VAR.json").read_text())
    pts = cell["result"]
    assert_whole_fraction(acc, len(pts["sound_xy"]))  # a share of the panel's sounds
    assert len(pts["image_xy"]) == 120 and len(pts["image_intent"]) == 120
    n_sounds = int((np.abs(row_pairs.sounds.reshape(len(row_pairs), -1)).max(1) > 0).sum())
    assert 0 < len(pts["sound_xy"]) <= n_sounds and len(pts["sound_xy"][0]) == 2
    for f in ("fig15.png", "fig15-Dif-VAR.png", "fig15-again.png"):
        assert (tmp_path / "fig" / f).stat().st_size > 5000, f


def test_timing_table5(tiny_rep: Path, wordset: Path, tmp_path: Path) -> None:
    from difvar.experiments.timing import run_timing

    res = run_timing(
        tmp_path / "t5",
        ["oracle", "difvar-flat"],
        episodes=2,
        rep=tiny_rep,
        grid=GRID,
        progress=False,
    )
    rows = {r["key"]: r for r in res["rows"]}
    assert set(rows) == {"cpu/oracle", "cpu/difvar-flat"}
    for r in rows.values():
        assert r["device"] == "cpu" and r["torch_threads"] == 1
        assert r["actions_timed"] == 1 * 20 * 4 and r["batch"] == 4  # Row: T = 20, 4 intents
        assert 0 < r["seconds_per_action_with_env"] < 1.0
        assert np.isfinite(r["seconds_per_action"])
    md = (tmp_path / "t5" / "table5.md").read_text()
    assert "| Ours (F) |" in md and "| 0.022 |" in md and "| Oracle |" in md


def test_table3_and_labels(tiny_run: Path, wordset: Path, tmp_path: Path) -> None:
    from difvar.experiments.labels import run_labels
    from difvar.experiments.table3 import run_table3

    table1 = tmp_path / "t1"
    (table1 / "difvar-flat").mkdir(parents=True)
    (table1 / "difvar-flat" / "seed0").symlink_to(tiny_run, target_is_directory=True)
    res = run_table3(
        table1,
        tmp_path / "t3",
        [0, 6],
        rl_steps=64,
        episodes_per_intent=1,
        finetune=TINY_FT,
        grid=GRID,
        progress=False,
    )
    by = res["rows"][0]["by_labels"]
    assert res["rows"][0]["method"] == "difvar-flat" and set(by) == {"0", "6"}
    assert by["6"]["label_usage"] == [6] and by["0"]["label_usage"] == [0]
    md = (tmp_path / "t3" / "table3.md").read_text()
    assert "| Ours (F) |" in md and "(6)" in md
    assert (tmp_path / "t3" / "table3.png").is_file()

    lab = run_labels(
        tiny_run,
        tmp_path / "lab",
        [0, 6],
        [32, 64],
        episodes_per_intent=1,
        finetune=TINY_FT,
        grid=GRID,
        progress=False,
    )
    pts = {(p["labels"], p["rl_steps"]): p for p in lab["points"]}
    assert set(pts) == {(0, 0), (6, 32), (6, 64)}
    # Dif-VAR's fine-tuning continues: one run to N = 64, tested at 32 on its way
    cells = sorted(f.name for f in (tmp_path / "lab" / "cells").glob("*-seed0.json"))
    assert cells == ["k0-rl0-seed0.json", "k6-rl64-seed0.json"]
    runs = read_json(tmp_path / "lab" / "cells" / "k6-rl64-seed0.json")["result"]["curve"]
    assert [p["rl_steps"] for p in runs] == [32, 64]
    # kept beside the fine-tuned run, so that a resumed cell does not test N = 32 on a later policy
    kept = read_json(tmp_path / "lab" / "k6-rl64-seed0" / "finetune-curve.json")["points"]
    assert kept == runs
    for p in pts.values():  # 1 seed, 1 episode for each of Row's 4 intents
        assert_whole_fraction(p["sr_mean"] / 100, 4)
    assert pts[(6, 64)]["label_usage"] == [6]
    md = (tmp_path / "lab" / "labels.md").read_text()
    assert "N = 32" in md and "N = 64" in md and "| 6 (6) |" in md
    assert (tmp_path / "lab" / "labels.png").stat().st_size > 5000


def test_cli_bad_options_are_one_line(tmp_path: Path) -> None:
    r = CliRunner()
    cases = [
        (["table1", "--env", "moon", "--out", str(tmp_path)], "unknown world"),
        (["table1", "--cpus-per-cell", "0", "--out", str(tmp_path)], "--cpus-per-cell"),
        (["labels", "--run", str(tmp_path), "--out", str(tmp_path)], "not a run folder"),
        (["table3", "--table1", str(tmp_path / "none")], "no such folder"),
        (["embeddings", "--rep", "x", "--pairs", str(tmp_path / "p.h5")], "NAME=DIR"),
        (["timing", "--methods", "clip"], "not built"),
        (["finetune", "--run", str(tmp_path), "--labels", "a,b"], "whole numbers"),
        (["labels", "--run", str(ROW_RUN), "--rl-lr", "-1", "--out", str(tmp_path)], "--rl-lr"),
        (["finetune", "--run", str(ROW_RUN), "--rep-epochs", "0", "--out", str(tmp_path)], "--rep"),
        (
            ["labels", "--run", str(ROW_RUN), "--image-augment", "2", "--out", str(tmp_path)],
            "--ima",
        ),
    ]
    for args, msg in cases:
        res = r.invoke(app, args)
        assert res.exit_code == 2, (args, res.output)
        assert msg in res.output and "Traceback" not in res.output, (args, res.output)


def test_cli_unreachable_cluster(tmp_path: Path, wordset: Path) -> None:
    res = CliRunner().invoke(
        app,
        ["table1", "--methods", "oracle", "--address", "127.0.0.1:1", "--out", str(tmp_path)],
    )
    assert res.exit_code == 2, res.output
    assert "cannot start or join Ray at 127.0.0.1:1" in res.output

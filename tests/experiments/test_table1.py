"""``difvar experiment table1`` on a tiny budget: shared pairs/Dif-VAR, table, resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from checks import assert_whole_fraction
from typer.testing import CliRunner

from difvar.config_methods import Table1Config
from difvar.experiments.cli import app
from difvar.experiments.table1 import run_table1
from difvar.representation import load_pairs


def test_table1_tiny(wordset: Path, tmp_path: Path) -> None:
    cfg = Table1Config(
        methods=["oracle", "difvar-flat"],
        steps=64,
        pairs=120,
        rep_epochs=1,
        n_envs=2,
        vec_env="dummy",
        episodes_per_intent=1,
    )
    out = tmp_path / "t1"
    res = run_table1(cfg, out, progress=False)
    rows = {r["method"]: r for r in res["rows"]}
    assert rows["oracle"]["paper_sr"] == 98.0 and rows["difvar-flat"]["paper_sr"] == 98.0
    assert_whole_fraction(rows["oracle"]["sr_mean"] / 100, 4)  # 1 seed, 1 episode per intent
    assert rows["clip"]["sr_mean"] is None and "offline" in rows["clip"]["note"]
    md = (out / "table1.md").read_text()
    assert "| Ours (F) | 98.0 |" in md and "64 PPO env steps" in md
    # cells trained in one go: their time is all counted (train from run.json, then the test)
    cell = rows["difvar-flat"]["cells"][0]
    assert cell["seconds_complete"] and cell["seconds"] >= cell["train_seconds"] > 0
    assert "≥" not in md
    # Table 1's test: the original place, commands of unseen speakers
    test = out / "oracle" / "seed0" / "eval-original.json"
    saved = json.loads(test.read_text())
    assert (saved["domain"], saved["voices"]) == ("original", "unseen")
    assert "unseen speakers in the original place" in md
    # rerun: finished methods are skipped, the numbers stay
    stamp = test.stat().st_mtime_ns
    again = run_table1(cfg, out, progress=False)
    assert test.stat().st_mtime_ns == stamp
    assert json.dumps(again["rows"]) == json.dumps(res["rows"])
    # a given Dif-VAR is reused; VAR learns from the pairs it was trained on
    reuse = cfg.model_copy(update={"methods": ["var"], "rep": str(out / "shared" / "rep-s0")})
    run_table1(reuse, tmp_path / "t2", progress=False)
    assert not (tmp_path / "t2" / "shared" / "pairs-s0.h5").exists()
    var_metrics = json.loads((tmp_path / "t2/var/seed0/rep-var/rep-metrics.json").read_text())
    assert var_metrics["pairs_file"] == str((out / "shared" / "pairs-s0.h5").resolve())
    assert "reused from" in (tmp_path / "t2" / "table1.md").read_text()
    # a clone of the folder without its pairs file (not kept in git): VAR rebuilds the pairs
    pairs = out / "shared" / "pairs-s0.h5"
    before = load_pairs(pairs).sounds[:3].copy()
    pairs.unlink()
    res = run_table1(cfg.model_copy(update={"methods": ["var"]}), out, progress=False)
    assert next(r for r in res["rows"] if r["method"] == "var")["sr_mean"] is not None
    np.testing.assert_array_equal(load_pairs(pairs).sounds[:3], before)  # the same seed's pairs


def test_cli_rejects_unknown_methods(tmp_path: Path) -> None:
    r = CliRunner().invoke(app, ["table1", "--methods", "nope", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "unknown method" in r.output

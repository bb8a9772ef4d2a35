"""The Ray grid on a local Ray: skip finished cells, resume after a dead worker, failures
recorded (and shown in Table 1), the same cell never computed twice at once, stale locks."""

from __future__ import annotations

import json
import os
import socket
import threading
from pathlib import Path

import pytest

from difvar.experiments.grid import Cell, CellLock, GridOptions, read_cell, run_grid

TESTS = Path(__file__).resolve().parents[1]  # tests/, which holds grid_cells.py
SRC = TESTS.parent / "src"


@pytest.fixture(scope="module")
def local_ray():
    """A small local Ray whose workers can import difvar and tests/grid_cells.py."""
    ray = pytest.importorskip("ray")
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(SRC), str(TESTS), old) if p)
    from difvar.experiments.grid import connect

    assert connect(GridOptions(num_cpus=2, object_store_mb=80))  # retries a slow start
    yield ray
    ray.shutdown()
    if old is None:
        os.environ.pop("PYTHONPATH", None)
    else:
        os.environ["PYTHONPATH"] = old


def _log(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()] if path.is_file() else []


def test_skip_finished_and_spec_change(local_ray, tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    cells = [
        Cell(f"sq/v{v}", "grid_cells:logged_cell", {"log": str(log), "seconds": 0, "value": v})
        for v in (2, 3)
    ]
    recs = run_grid(cells, tmp_path / "exp", GridOptions(max_retries=0))
    assert {k: r["result"]["square"] for k, r in recs.items()} == {"sq/v2": 4, "sq/v3": 9}
    assert all(r["result"]["device"] == "cpu" for r in recs.values())
    assert all(r["result"]["cuda_visible"] == "" for r in recs.values())
    assert len(_log(log)) == 2
    again = run_grid(cells, tmp_path / "exp", GridOptions(max_retries=0))
    assert len(_log(log)) == 2, "finished cells were run again"
    assert again["sq/v2"]["finished"] == recs["sq/v2"]["finished"]
    changed = [Cell("sq/v2", "grid_cells:logged_cell", {"log": str(log), "seconds": 0, "value": 5})]
    assert run_grid(changed, tmp_path / "exp")["sq/v2"]["result"]["square"] == 25
    assert len(_log(log)) == 3


def test_dead_worker_is_retried_and_resumes(local_ray, tmp_path: Path) -> None:
    cell = Cell("crash", "grid_cells:crash_once_cell", {"steps": 10})
    rec = run_grid([cell], tmp_path, GridOptions(max_retries=2))["crash"]
    assert rec["status"] == "done" and rec["attempts"] == 2
    assert rec["result"] == {"done": 10, "resumed_from": 5}
    assert not (tmp_path / "cells" / "crash.lock").exists()


def test_failure_is_recorded_with_its_error(local_ray, tmp_path: Path) -> None:
    cells = [
        Cell("bad", "grid_cells:failing_cell", {"why": "no such sound set 'nope'"}),
        Cell("after-bad", "grid_cells:failing_cell", {"why": "unused"}, deps=("bad",)),
    ]
    recs = run_grid(cells, tmp_path, GridOptions(max_retries=1))
    assert recs["bad"]["status"] == "failed"
    assert recs["bad"]["error"] == "ValueError: no such sound set 'nope'"
    assert len(recs["bad"]["attempt_errors"]) == 2  # first try + 1 retry
    assert read_cell(tmp_path, "bad")["status"] == "failed"
    assert recs["after-bad"]["status"] == "failed" and "nope" in recs["after-bad"]["error"]
    # a failed cell is not "finished": the next run tries it again
    recs = run_grid(cells[:1], tmp_path, GridOptions(max_retries=0))
    assert len(read_cell(tmp_path, "bad")["attempt_errors"]) == 3


def test_same_cell_never_runs_twice_at_once(local_ray, tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    cells = [
        Cell(f"c{v}", "grid_cells:logged_cell", {"log": str(log), "seconds": 1.5, "value": v})
        for v in (1, 2)
    ]
    out: dict[int, dict] = {}

    def driver(i: int) -> None:
        out[i] = run_grid(cells, tmp_path / "exp", GridOptions(max_retries=0))

    threads = [threading.Thread(target=driver, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    runs = _log(log)
    assert sorted(Path(r["work"]).name for r in runs) == ["c1", "c2"], runs
    assert (
        out[0]["c1"]["result"]
        == out[1]["c1"]["result"]
        == read_cell(tmp_path / "exp", "c1")["result"]
    )
    assert {r["status"] for d in out.values() for r in d.values()} == {"done"}


def test_stale_lock_rule(tmp_path: Path) -> None:
    path = tmp_path / "x.lock"
    a = CellLock(path, stale_after_s=3600, heartbeat_s=3600)
    assert a.try_acquire()
    b = CellLock(path, stale_after_s=3600, heartbeat_s=3600)
    assert not b.try_acquire(), "a live holder's lock was taken"
    a.release()
    assert not path.exists()
    # a lock left by a process that is gone (same host) is taken over at once
    path.write_text(json.dumps({"host": socket.gethostname(), "pid": 2**22 + 7, "token": "t"}))
    assert b.is_stale() and b.try_acquire()
    assert json.loads(path.read_text())["token"] == b.token
    b.release()
    # another host's lock: stale only once its heartbeat is older than stale_after_s
    path.write_text(json.dumps({"host": "elsewhere", "pid": 1, "token": "t"}))
    assert not CellLock(path, 3600, 1).is_stale()
    os.utime(path, (0, 0))
    assert CellLock(path, 3600, 1).is_stale()


def test_table1_shows_a_failed_cell(wordset: Path, tmp_path: Path) -> None:
    """A method whose cell fails after its retries is in the table as failed, with its error."""
    from difvar.config_methods import Table1Config
    from difvar.experiments.table1 import run_table1

    broken = tmp_path / "broken-rep"
    broken.mkdir()
    (broken / "rep.pt").write_bytes(b"this is not a checkpoint")
    (broken / "config.yaml").write_text("epochs: 1\n")
    pairs = tmp_path / "pairs.h5"
    pairs.write_bytes(b"")
    cfg = Table1Config(
        methods=["oracle", "difvar-flat"],
        steps=64,
        n_envs=2,
        vec_env="dummy",
        episodes_per_intent=1,
        rep=str(broken),
        rep_pairs=str(pairs),
    )
    res = run_table1(cfg, tmp_path / "t1", progress=False, grid=GridOptions(max_retries=1))
    rows = {r["method"]: r for r in res["rows"]}
    assert rows["oracle"]["sr_mean"] is not None
    assert rows["difvar-flat"]["sr_mean"] is None and rows["difvar-flat"]["failed"] == 1
    md = (tmp_path / "t1" / "table1.md").read_text()
    assert "| Ours (F) | 98.0 | failed |" in md
    assert "Ours (F): seed 0 FAILED after 2 attempt(s)" in md
    assert (tmp_path / "t1" / "table1.png").stat().st_size > 1000

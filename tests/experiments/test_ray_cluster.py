"""A real two-node Ray cluster on loopback: a tiny Table 1 grid joins it with ``--address``,
one node's worker is killed mid-grid, and the grid still completes with every cell exactly
once. The cluster is stopped (and no raylet left behind) also when the test fails."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

RAY = Path(sys.executable).with_name("ray")
ROOT = Path(__file__).resolve().parents[2]
OBJECT_STORE = 80 * 1024 * 1024  # bytes per node: cells pass small dicts only
SEEDS = 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cluster_pids(marks: list[str]) -> list[int]:
    """Processes whose command line names this cluster (its GCS address or temp dir)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if any(m in cmd for m in marks):
            pids.append(int(d.name))
    return pids


@pytest.fixture
def cluster(wordset: Path):
    if not RAY.is_file():
        pytest.skip(f"no ray command beside {sys.executable}")
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's socket paths are limited
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
        "OMP_NUM_THREADS": "1",
        "RAY_USAGE_STATS_ENABLED": "0",
    }
    common = [
        "--num-cpus",
        "1",
        "--object-store-memory",
        str(OBJECT_STORE),
        "--node-ip-address",
        "127.0.0.1",
        "--disable-usage-stats",
    ]
    address = f"127.0.0.1:{port}"
    marks = [address, temp]
    try:
        for args in (
            ["--head", "--port", str(port), "--temp-dir", temp, "--include-dashboard=false"],
            ["--address", address],
        ):
            subprocess.run(
                [str(RAY), "start", *args, *common],
                env=env,
                check=True,
                capture_output=True,
                timeout=180,
            )
        yield address, env
    finally:
        subprocess.run([str(RAY), "stop", "--force"], env=env, capture_output=True, timeout=120)
        for pid in _cluster_pids(marks):  # anything `ray stop` missed
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.5)
        assert not _cluster_pids(marks), "a Ray process of the test cluster survived"


def test_grid_on_two_nodes_survives_a_killed_worker(cluster, tmp_path: Path) -> None:
    address, env = cluster
    out = tmp_path / "t1"
    cmd = [
        sys.executable,
        "-m",
        "difvar.cli",
        "experiment",
        "table1",
        "--methods",
        "oracle",
        "--seeds",
        str(SEEDS),
        "--steps",
        "256",
        "--n-envs",
        "2",
        "--episodes-per-intent",
        "1",
        "--out",
        str(out),
        "--address",
        address,
        "--retries",
        "2",
    ]
    t0 = time.time()
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    killed = None
    try:
        while killed is None and time.time() - t0 < 240 and proc.poll() is None:
            locks = sorted((out / "cells").rglob("*.lock")) if (out / "cells").is_dir() else []
            for lock in locks:
                if time.time() - lock.stat().st_ctime < 2:  # let it get going first
                    continue
                info = json.loads(lock.read_text())
                os.kill(int(info["pid"]), signal.SIGKILL)  # a worker process of the cluster
                killed = lock.relative_to(out / "cells").as_posix().removesuffix(".lock")
                break
            time.sleep(0.2)
        stdout, _ = proc.communicate(timeout=400)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert killed is not None, "no cell was running to kill"
    assert proc.returncode == 0, stdout
    recs = {p.name: json.loads(p.read_text()) for p in (out / "cells" / "oracle").glob("*.json")}
    want = {f"seed{k}.json" for k in range(SEEDS)} | {
        f"seed{k}.attempts.json" for k in range(SEEDS)
    }
    assert set(recs) == want
    done = [recs[f"seed{k}.json"] for k in range(SEEDS)]
    assert all(r["status"] == "done" for r in done)
    assert recs[f"{killed.split('/')[1]}.json"]["attempts"] == 2, "the killed cell was not retried"
    assert len({r["node"] for r in done}) == 2, "the cells did not use both nodes"
    rows = {r["method"]: r for r in json.loads((out / "table1.json").read_text())["rows"]}
    assert len(rows["oracle"]["sr_per_seed"]) == SEEDS  # every cell exactly once
    assert [c["seed"] for c in rows["oracle"]["cells"]] == list(range(SEEDS))
    assert "FAILED" not in stdout and "Traceback" not in stdout
    assert "INFO" not in stdout and "dashboard" not in stdout.lower(), stdout

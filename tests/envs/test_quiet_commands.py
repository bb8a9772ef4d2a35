"""A command prints what it does, not PyBullet's banner or its ``argv[0]=`` lines."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def test_render_prints_no_simulator_noise(wordset: Path, data_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "row.gif"
    cmd = [sys.executable, "-m", "difvar.cli", "render", "--env", "row", "--sounds", "wordset"]
    r = subprocess.run(
        [*cmd, "--size", "16", "--out", str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "DIFVAR_DATA": str(data_root)},
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "wrote 21 frames" in r.stdout and out.is_file()
    for noise in ("pybullet build time", "argv[0]="):
        assert noise not in r.stdout and noise not in r.stderr, noise


def test_env_workers_print_no_simulator_noise(wordset: Path) -> None:
    """The sharded VecEnv of training: each worker process imports PyBullet and builds envs."""
    script = (
        "from difvar.rl.vec import make_vec_env\n"
        f"v = make_vec_env('row', 2, kind='sharded', env_kwargs={{'sounds_dir': {str(wordset)!r}}})\n"
        "v.reset(); v.close(); print('done')\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "done", r.stderr
    for noise in ("pybullet build time", "argv[0]="):
        assert noise not in r.stdout and noise not in r.stderr, noise

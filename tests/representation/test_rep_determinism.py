"""train-rep on CPU: the same seed gives the same bits, and a killed run resumed from last.pt
ends bit-identical to one that was never interrupted (issue 16). Tiny budget: 160 pairs."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import torch
from typer.testing import CliRunner

from difvar.cli import app
from difvar.representation import save_pairs

ARGS = ["--epochs", "4", "--batch-size", "32", "--seed", "3"]


def _weights(folder: Path) -> dict[str, torch.Tensor]:
    return torch.load(folder / "rep.pt", weights_only=False)["state_dict"]


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_train_rep_is_deterministic_and_resumes_bit_identically(
    row_pairs, wordset: Path, tmp_path: Path
) -> None:
    pairs = tmp_path / "pairs.h5"
    save_pairs(pairs, row_pairs.subset(list(range(160))))
    runner = CliRunner()
    for name in ("a", "b"):
        res = runner.invoke(
            app, ["train-rep", "--pairs", str(pairs), "--out", str(tmp_path / name), *ARGS]
        )
        assert res.exit_code == 0, res.output
    assert _same(_weights(tmp_path / "a"), _weights(tmp_path / "b"))

    # a run killed after its first epoch's last.pt, then rerun with the same arguments
    killed = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2] / "src")}
    cmd = [
        sys.executable,
        "-m",
        "difvar.cli",
        "train-rep",
        "--pairs",
        str(pairs),
        "--out",
        str(killed),
        *ARGS,
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not (killed / "last.pt").is_file() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    epoch = torch.load(killed / "last.pt", weights_only=False)["epoch"]
    assert not (killed / "rep.pt").is_file() and epoch < 4, "killed before the end"
    res = runner.invoke(app, ["train-rep", "--pairs", str(pairs), "--out", str(killed), *ARGS])
    assert res.exit_code == 0 and "continuing" in res.output, res.output
    assert _same(_weights(killed), _weights(tmp_path / "a"))
    # other arguments into the same folder are refused, naming the field
    res = runner.invoke(
        app, ["train-rep", "--pairs", str(pairs), "--out", str(killed), "--epochs", "5"]
    )
    assert res.exit_code == 2 and "--epochs: 4 (in the folder) vs 5" in res.output, res.output

"""Destinations that cannot be written (read-only, immutable, full, a file where a folder is
meant) are refused before the work with one line, and output files follow the umask (issue 16).

Read-only and full disks are real small tmpfs mounts, immutable folders ``chattr +i``; those
tests are skipped where the machine does not allow them (not root, no CAP_SYS_ADMIN).
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from difvar.audio.convert import replace_dir
from difvar.cli import app
from difvar.utils import write_json

runner = CliRunner()


def _refused(args: list[object], *needles: str) -> str:
    res = runner.invoke(app, [str(a) for a in args])
    out = res.output.strip()
    assert res.exit_code == 2, (res.exit_code, out, res.exception)
    assert "Traceback" not in out, out
    assert out.splitlines()[-1].startswith("error:"), out
    for n in needles:
        assert n in out, (n, out)
    return out


@pytest.fixture
def mount_tmpfs(tmp_path: Path) -> Iterator:
    mounted: list[Path] = []

    def mount(name: str, options: str) -> Path:
        where = tmp_path / name
        where.mkdir()
        res = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                             capture_output=True)  # fmt: skip
        if res.returncode:
            pytest.skip(f"cannot mount a tmpfs here: {res.stderr.decode().strip()}")
        mounted.append(where)
        return where

    yield mount
    for m in mounted:
        subprocess.run(["umount", str(m)], check=False)


@pytest.fixture
def immutable(tmp_path: Path) -> Iterator:
    made: list[Path] = []

    def make(path: Path) -> Path:
        res = subprocess.run(["chattr", "+i", str(path)], capture_output=True)
        if res.returncode:
            pytest.skip(f"chattr +i not possible here: {res.stderr.decode().strip()}")
        made.append(path)
        return path

    yield make
    for p in made:
        subprocess.run(["chattr", "-i", str(p)], check=False)


def test_read_only_and_immutable_destinations(mount_tmpfs, immutable, tiny_run: Path,
                                              tmp_path: Path) -> None:  # fmt: skip
    ro = mount_tmpfs("ro", "ro,size=1m")
    _refused(["collect", "--out", ro / "p.h5", "--n", "5"], "read-only file system")
    _refused(["train-rl", "--out", ro / "run", "--rep", tiny_run], "read-only file system")
    imm = tmp_path / "imm"
    imm.mkdir()
    immutable(imm)
    _refused(["collect", "--out", imm / "p.h5", "--n", "5"], "not permitted")
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    immutable(run)
    _refused(["evaluate", "--run", run, "--episodes-per-intent", "1", "--seeds", "1"],
             "eval-unseen.json", "cannot write")  # fmt: skip


def test_output_paths_of_the_wrong_kind(tmp_path: Path) -> None:
    _refused(["collect", "--out", tmp_path, "--n", "5"], "names a folder")
    (tmp_path / "f").write_text("x")
    _refused(["collect", "--out", tmp_path / "f" / "sub" / "p.h5", "--n", "5"], "is a file")
    _refused(["train-rep", "--pairs", tmp_path / "f", "--out", "o"], "unreadable pairs file")


def test_a_full_disk_is_one_line_and_leaves_no_temporary(
    mount_tmpfs, wordset: Path, tmp_path: Path
) -> None:
    full = mount_tmpfs("full", "size=64k")
    with pytest.raises(OSError):
        (full / "filler").write_bytes(b"\0" * 10**6)
    _refused(["collect", "--out", full / "p.h5", "--n", "5"], "disk is full")
    # room for the check but not for the pairs: the write itself fails, cleanly
    small = mount_tmpfs("small", "size=48k")
    _refused(["collect", "--out", small / "p.h5", "--n", "300"], "disk is full")
    assert list(small.iterdir()) == [], "no half-written or hidden file is left"


def test_output_files_and_set_folders_follow_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_json(tmp_path / "x.json", {"a": 1})
        staging = Path(tempfile.mkdtemp(dir=tmp_path))
        replace_dir(staging, tmp_path / "set")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "x.json").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "set").stat().st_mode) == 0o755

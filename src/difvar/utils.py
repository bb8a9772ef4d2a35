"""Small shared helpers: atomic writes, seeding, thread limits, JSON/YAML I/O, devices, and the
checks that keep run folders safe (destinations writable before the work, file hashes,
stale temporary files of killed writes)."""

from __future__ import annotations

import ctypes
import errno
import hashlib
import json
import math
import os
import random
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import numpy as np

PathLike = str | os.PathLike[str]


@contextmanager
def atomic_path(path: PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` if the block succeeds.

    Readers never see a half-written file: either the old file or the complete new one.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=suffix or target.suffix or ".tmp", dir=target.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, umask_mode(0o666))  # mkstemp makes 0600; the user's umask decides
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text_atomic(path: PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def umask_mode(mode: int) -> int:
    """``mode`` with the process umask applied (e.g. 0o666 -> 0o644 under umask 022)."""
    current = os.umask(0)
    os.umask(current)
    return mode & ~current


def finite_json(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, inf) replaced by ``None`` (valid JSON)."""
    if isinstance(data, float | np.floating):
        return float(data) if math.isfinite(float(data)) else None
    if isinstance(data, dict):
        return {k: finite_json(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [finite_json(v) for v in data]
    if isinstance(data, np.ndarray):
        return finite_json(data.tolist())
    return data


def write_json(path: PathLike, data: Any) -> None:
    """Write ``data`` as indented JSON, atomically; NaN / inf are written as ``null``."""
    text = json.dumps(
        finite_json(data), indent=2, sort_keys=False, default=_json_default, allow_nan=False
    )
    write_text_atomic(path, text + "\n")


def read_json(path: PathLike) -> Any:
    """Read a JSON file; the error names the file when it is missing or malformed."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from exc


def read_json_if_present(path: PathLike) -> dict[str, Any]:
    """The JSON object in ``path``, or ``{}`` when there is no such file (e.g. a new run's
    ``run.json``); a malformed file still raises as in :func:`read_json`."""
    return read_json(path) if Path(path).is_file() else {}


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot serialise {type(obj).__name__} to JSON")


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch (CPU and CUDA)."""
    import torch

    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch.manual_seed(seed)


def limit_threads(n: int = 1) -> None:
    """Limit BLAS/OpenMP and torch intra-op threads (call in env worker processes).

    On a 2-core machine oversubscription costs up to 100x; env workers should use 1 thread.
    """
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(n)
    try:
        import torch

        torch.set_num_threads(n)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass


def resolve_device(device: str = "auto") -> str:
    """Map ``"auto"`` to ``"cuda"`` when a GPU is present, else ``"cpu"``."""
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError(f"device={device!r} requested but CUDA is not available; use 'cpu'")
    return device


def project_root() -> Path:
    """The repository root when running from a checkout, else the current directory."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file() and (parent / "src" / "difvar").is_dir():
            return parent
    return Path.cwd()


def data_dir() -> Path:
    """Where generated data lives (``$DIFVAR_DATA`` or ``<root>/data``)."""
    env = os.environ.get("DIFVAR_DATA")
    return Path(env) if env else project_root() / "data"


def file_sha256(path: PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes (reads ``chunk`` bytes at a time)."""
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def check_destination(path: PathLike, *, folder: bool, what: str = "output") -> Path:
    """Fail early, with one line, when ``path`` cannot be written; call before the work.

    ``folder``: ``path`` is a folder to create or fill (else a file to write). Checks that a
    file destination is not a folder (and the reverse), that the nearest existing parent is a
    folder, and that a probe file can be created and written there (catches read-only,
    immutable and full file systems). Raises ``ValueError`` naming the path and what to do.
    """
    p = Path(path)
    if folder and p.exists() and not p.is_dir():
        raise ValueError(f"{p}: the {what} folder is an existing file; choose another path")
    if not folder and p.is_dir():
        raise ValueError(f"{p}: the {what} file names a folder; give a file path (e.g. {p}/x)")
    base = p if folder else p.parent
    probe_dir = base
    while not probe_dir.exists():
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        raise ValueError(f"{p}: {probe_dir} is a file, not a folder; choose another {what} path")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".difvar-probe.", dir=probe_dir)
        try:
            os.write(fd, b"\0" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        raise ValueError(f"{p}: cannot write the {what} there ({describe_os_error(exc)})") from exc
    return p


def describe_os_error(exc: OSError) -> str:
    """A short, user-facing reason for a failed write (full disk, read-only, permission)."""
    reasons = {
        errno.ENOSPC: "the disk is full; free space or choose another folder",
        errno.EDQUOT: "the disk quota is exceeded; free space or choose another folder",
        errno.EROFS: "read-only file system; choose another folder",
        errno.EACCES: "permission denied; choose a folder you can write",
        errno.EPERM: "operation not permitted (immutable?); choose another folder",
    }
    return reasons.get(exc.errno or 0, exc.strerror or str(exc))


def remove_stale_temps(path: PathLike) -> list[Path]:
    """Delete the hidden temporaries (``.NAME.*``) that a killed atomic write of ``path`` left.

    Only files named like :func:`atomic_path`'s temporaries of this very target are touched.
    Returns the files removed.
    """
    target = Path(path)
    if not target.parent.is_dir():
        return []
    removed = []
    for tmp in target.parent.glob(f".{target.name}.*"):
        if tmp.is_file() and not tmp.is_symlink():
            tmp.unlink()
            removed.append(tmp)
    return removed


RUN_RECORD = "made-by.json"


def path_sha256(path: PathLike) -> str:
    """SHA-256 of a file, or of a folder's files (relative names and bytes, sorted)."""
    p = Path(path)
    if p.is_file():
        return file_sha256(p)
    h = hashlib.sha256()
    for f in sorted(q for q in p.rglob("*") if q.is_file()):
        h.update(f.relative_to(p).as_posix().encode() + b"\0" + file_sha256(f).encode())
    return h.hexdigest()


def with_defaults(options: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """``options`` with every key of ``defaults`` it lacks (nested dicts too) set to the default:
    a run recorded before an option existed ran with that option's default."""
    out = dict(options)
    for k, v in defaults.items():
        if k not in out:
            out[k] = v
        elif isinstance(v, dict) and isinstance(out[k], dict):
            out[k] = with_defaults(out[k], v)
    return out


def record_differences(
    old: dict[str, Any],
    new: dict[str, Any],
    resumable: tuple[str, ...] = (),
    defaults: dict[str, Any] | None = None,
) -> list[str]:
    """What differs between two run records (see :func:`prepare_run_folder`), one line each.

    ``resumable`` options may differ (e.g. a larger ``steps`` budget continues a run);
    ``defaults`` (the options of a default config) fill what an older record lacks.
    """
    out = []
    if old.get("command") != new.get("command"):
        out.append(f"command: {old.get('command')} (in the folder) vs {new.get('command')} (now)")
    o_opt, n_opt = old.get("options", {}), new.get("options", {})
    if defaults:
        o_opt, n_opt = with_defaults(o_opt, defaults), with_defaults(n_opt, defaults)
    for k in sorted(set(o_opt) | set(n_opt)):
        if k not in resumable and o_opt.get(k) != n_opt.get(k):
            out.append(f"--{k.replace('_', '-')}: {o_opt.get(k)} (in the folder) vs {n_opt.get(k)}")
    o_in, n_in = old.get("inputs", {}), new.get("inputs", {})
    for k in sorted(set(o_in) | set(n_in)):
        a, b = o_in.get(k) or {}, n_in.get(k) or {}
        if a.get("sha256") != b.get("sha256"):
            out.append(
                f"--{k.replace('_', '-')}: {a.get('path')} (sha256 {str(a.get('sha256'))[:12]}, "
                f"in the folder) vs {b.get('path')} (sha256 {str(b.get('sha256'))[:12]})"
            )
    return out


def prepare_run_folder(
    out: PathLike,
    record: dict[str, Any],
    *,
    force: bool = False,
    resumable: tuple[str, ...] = (),
    legacy_match: Callable[[Path], bool] | None = None,
    defaults: dict[str, Any] | None = None,
) -> str:
    """Make ``out`` ready for a run made by ``record``; never mixes two runs in one folder.

    ``record`` = ``{"command": str, "options": {...}, "inputs": {name: {"path", "sha256"}}}``,
    written to ``out/made-by.json``. Returns ``"new"`` (empty or missing folder), ``"resume"``
    (the folder's record matches: the run continues where it stopped) or ``"replaced"``
    (``force``: the folder's old contents were removed). Raises ``ValueError`` naming the
    fields that differ, or when ``out`` holds files that no difvar command made.

    ``legacy_match(out)``: for a folder made before run records existed (``config.yaml``, no
    ``made-by.json``), whether its config and inputs are this run's; then it resumes.
    ``defaults``: the options of a default config; a record written before an option existed
    counts as having its default (see :func:`with_defaults`).
    """
    p = check_destination(out, folder=True)
    rec_path = p / RUN_RECORD
    status = "new"
    if p.is_dir() and any(p.iterdir()):
        if rec_path.is_file():
            old = read_json(rec_path)
            diffs = record_differences(old, record, resumable, defaults)
            if not diffs:
                status = "resume"
            elif not force:
                raise ValueError(
                    f"{p} was made by other arguments ({'; '.join(diffs)}); rerun with the "
                    "same ones to resume, choose a new --out, or pass --force to start it over"
                )
        elif legacy_match is not None and (p / "config.yaml").is_file() and legacy_match(p):
            status = "resume"
        elif not force or not (p / "config.yaml").is_file():
            hint = (
                "pass --force to replace it or choose a new --out"
                if (p / "config.yaml").is_file()
                else "choose a new or empty --out"
            )
            raise ValueError(
                f"{p}: not empty and holds no record ({RUN_RECORD}) of what made it; {hint}"
            )
        if status != "resume":
            import shutil

            for child in p.iterdir():
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child)
                else:
                    child.unlink()
            status = "replaced"
    p.mkdir(parents=True, exist_ok=True)
    write_json(rec_path, record)
    return status


@contextmanager
def quiet_output() -> Iterator[None]:
    """Silence the process's stdout and stderr (fds 1 and 2, C-level writes included).

    For libraries that print from C: PyBullet's ``pybullet build time`` banner on import
    (:mod:`difvar.envs.bullet` imports it so). Python-level output inside the
    block is flushed first and then silenced too; does nothing when the fds cannot be
    duplicated.
    """
    import sys

    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
    except (OSError, ValueError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        with suppress(OSError, AttributeError):  # C stdio buffers: to /dev/null, not later to fd 1
            ctypes.CDLL(None).fflush(None)
        for fd, old in zip((1, 2), saved, strict=True):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)

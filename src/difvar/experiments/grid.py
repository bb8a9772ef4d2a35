"""Experiment grids on Ray: every cell of a table is a Ray task writing its own result file.

A :class:`Cell` names a module-level function (``"module:function"``) and its keyword
arguments. :func:`run_grid` submits the cells that are not finished yet as Ray tasks
(local ``ray.init`` on this machine's cores by default, or an existing cluster via
``GridOptions.address``) and waits for them. Layout in the experiment folder:

* ``cells/<key>.json``: the cell's record, written atomically —
  ``{"key", "status": "done" | "failed", "spec", "result", "error", "attempts", "seconds",
  "host", "device"}``. A ``done`` record whose ``spec`` equals the cell's is skipped on reruns;
  a ``failed`` one is run again.
* ``cells/<key>.lock``: held while the cell runs (created with ``O_EXCL``, heartbeat by
  touching it). The same cell never runs twice at once: a second runner waits for the first's
  result. A lock is stale (taken over) when its process is gone (same host) or when its
  heartbeat is older than ``GridOptions.stale_after_s`` (another host).
* ``cells/<key>.attempts.json``: one entry per start (host, pid, time, error if it failed).
* ``cells/<key>.log``: what the cell printed (Python's stdout and stderr).

The cell function is called as ``fn(work=Path, device=str, **kwargs)`` and returns a JSON-able
dict. ``work`` is ``<folder>/<key>`` (its checkpoints live there, so a retried or re-run cell
resumes from them); ``device`` is ``"cuda"`` when Ray gave the cell a GPU, else ``"cpu"`` (and
CUDA is hidden from the cell). Exceptions are retried (Ray ``max_retries`` with
``retry_exceptions``; a killed worker is retried too); after the last attempt the cell is
recorded as ``failed`` with its error, so a table shows it instead of silently missing it.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import logging
import os
import re
import socket
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from difvar.utils import PathLike, read_json, write_json

CELLS_DIR = "cells"
KEY_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+=/-]*$")
POLL_S = 1.0  # how often a runner waiting for another's lock looks again
CONNECT_TIMEOUT_S = 5.0  # TCP check of --address HOST:PORT before ray.init
WORKER_REGISTER_S = 600  # a new worker may take minutes to import on a loaded machine (Ray: 60)
LOCAL_START_TRIES = 3  # Ray gives its raylet 30 s to start; a loaded machine may need more


class GridError(ValueError):
    """Bad grid options or an unreachable cluster (the CLI prints it as one line, exit 2)."""


@dataclass(frozen=True)
class GridOptions:
    """How the cells run (``--address``, ``--cpus-per-cell``, ``--gpus-per-cell``, ...)."""

    address: str | None = None  # None: a local Ray on this machine; "auto" or "HOST:PORT"
    cpus_per_cell: float = 1.0
    gpus_per_cell: float = 0.0
    max_retries: int = 2  # extra attempts after a failure (exception or dead worker)
    num_cpus: int | None = None  # local Ray only; None = os.cpu_count()
    object_store_mb: int = 256  # local Ray only: cells pass small dicts, not arrays
    stale_after_s: float = 300.0  # a lock whose heartbeat is older is taken over
    heartbeat_s: float = 15.0
    report_every_s: float = 300.0  # a status line while no cell finishes
    env_vars: dict[str, str] = field(default_factory=dict)  # set in every cell's process


@dataclass(frozen=True)
class Cell:
    """One cell: ``fn`` ("module:function") called with ``kwargs``; ``deps`` run before it."""

    key: str
    fn: str
    kwargs: dict[str, Any]
    deps: tuple[str, ...] = ()
    title: str = ""
    gpus: float | None = None  # overrides GridOptions.gpus_per_cell (e.g. CPU vs CUDA timing)

    @property
    def spec(self) -> str:
        """Hash of what the result depends on (function and arguments)."""
        blob = json.dumps({"fn": self.fn, "kwargs": self.kwargs}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cell_file(folder: PathLike, key: str, suffix: str = ".json") -> Path:
    """``<folder>/cells/<key><suffix>``."""
    return Path(folder) / CELLS_DIR / f"{key}{suffix}"


def read_cell(folder: PathLike, key: str) -> dict[str, Any] | None:
    """The record of a cell, or ``None`` when it has none yet."""
    f = cell_file(folder, key)
    return read_json(f) if f.is_file() else None


def finished(folder: PathLike, cell: Cell) -> dict[str, Any] | None:
    """The cell's ``done`` record when it was computed with the same spec, else ``None``."""
    rec = read_cell(folder, cell.key)
    if rec and rec.get("status") == "done" and rec.get("spec") == cell.spec:
        return rec
    return None


# ------------------------------------------------------------------------------------- locks
class CellLock:
    """An exclusive per-cell lock file with a heartbeat and a stale-lock rule."""

    def __init__(self, path: Path, stale_after_s: float, heartbeat_s: float) -> None:
        self.path = path
        self.stale_after_s = stale_after_s
        self.heartbeat_s = heartbeat_s
        self.token = uuid.uuid4().hex
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _create(self) -> bool:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        info = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "token": self.token,
            "started": time.time(),
        }
        with os.fdopen(fd, "w") as f:
            json.dump(info, f)
        return True

    def holder(self) -> dict[str, Any] | None:
        """The lock's content (``None`` when there is no lock or it is being written)."""
        try:
            return json.loads(self.path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def is_stale(self) -> bool:
        """Its process is gone (same host) or its heartbeat is older than ``stale_after_s``."""
        try:
            age = time.time() - self.path.stat().st_mtime
        except FileNotFoundError:
            return False
        info = self.holder()
        if info is None:  # unreadable: only its age can tell
            return age > self.stale_after_s
        if info.get("host") == socket.gethostname():
            try:
                os.kill(int(info["pid"]), 0)
            except ProcessLookupError:
                return True
            except PermissionError:
                pass
        return age > self.stale_after_s

    def _break(self) -> None:
        """Move a stale lock aside; put it back if it turned out not to be the stale one."""
        seen = self.holder()
        aside = self.path.with_name(f"{self.path.name}.stale-{uuid.uuid4().hex[:8]}")
        try:
            os.rename(self.path, aside)
        except FileNotFoundError:
            return
        try:
            moved = json.loads(aside.read_text())
        except (OSError, json.JSONDecodeError):
            moved = None
        if seen is not None and moved is not None and moved.get("token") != seen.get("token"):
            # someone else broke it and locked in between: restore their lock
            with contextlib.suppress(FileExistsError):
                os.link(aside, self.path)
        aside.unlink(missing_ok=True)

    def try_acquire(self) -> bool:
        """Take the lock if it is free or stale; start the heartbeat."""
        if not self._create():
            if not self.is_stale():
                return False
            self._break()
            if not self._create():
                return False
        self._thread = threading.Thread(target=self._beat, daemon=True)
        self._thread.start()
        return True

    def _beat(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            try:
                os.utime(self.path)
            except FileNotFoundError:
                return

    def release(self) -> None:
        """Stop the heartbeat and remove the lock if it is still ours."""
        self._stop.set()
        info = self.holder()
        if info is not None and info.get("token") == self.token:
            self.path.unlink(missing_ok=True)


# ------------------------------------------------------------------------------ the cell task
def _attempt(folder: Path, key: str, entry: dict[str, Any]) -> int:
    """Append ``entry`` to the cell's attempts file; returns the number of attempts so far."""
    f = cell_file(folder, key, ".attempts.json")
    past = read_json(f) if f.is_file() else []
    past.append(entry)
    write_json(f, past)
    return len(past)


def _resolve(fn: str) -> Callable[..., dict[str, Any]]:
    module, name = fn.split(":")
    return getattr(importlib.import_module(module), name)


def execute_cell(
    folder: str, cell: Cell, opts: GridOptions, gpu: bool, *_deps: Any
) -> dict[str, Any]:
    """Run one cell under its lock (the body of the Ray task); returns its ``done`` record.

    ``_deps`` are the records of the cells it depends on (Ray waits for them first).
    """
    root = Path(folder)
    if not gpu:
        os.environ["CUDA_VISIBLE_DEVICES"] = ""  # a cell without a GPU never touches one
    os.environ.update(opts.env_vars)
    lock = CellLock(cell_file(root, cell.key, ".lock"), opts.stale_after_s, opts.heartbeat_s)
    while True:
        done = finished(root, cell)
        if done is not None:  # finished meanwhile by another runner
            return {**done, "skipped": True}
        if lock.try_acquire():
            break
        time.sleep(POLL_S)
    entry = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time()}
    try:
        done = finished(root, cell)
        if done is not None:
            return {**done, "skipped": True}
        n = _attempt(root, cell.key, entry)
        device = "cuda" if gpu else "cpu"
        t0 = time.time()
        log = cell_file(root, cell.key, ".log")
        try:
            with (
                open(log, "a", encoding="utf-8") as out,
                contextlib.redirect_stdout(out),
                contextlib.redirect_stderr(out),
            ):
                result = _resolve(cell.fn)(work=root / cell.key, device=device, **cell.kwargs)
        except BaseException as exc:
            _attempt(root, cell.key, {**entry, "error": f"{type(exc).__name__}: {exc}"})
            raise
        record = {
            "key": cell.key,
            "status": "done",
            "spec": cell.spec,
            "fn": cell.fn,
            "kwargs": cell.kwargs,
            "result": result,
            "attempts": n,
            "seconds": round(time.time() - t0, 2),
            "host": entry["host"],
            "node": _node_id(),
            "device": device,
            "finished": time.time(),
        }
        write_json(cell_file(root, cell.key), record)
        return record
    finally:
        lock.release()


def _node_id() -> str | None:
    """The Ray node this process runs on (``None`` outside Ray)."""
    try:
        import ray

        return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None
    except Exception:  # noqa: BLE001 - only informative
        return None


def _failed_record(folder: Path, cell: Cell, error: str) -> dict[str, Any]:
    f = cell_file(folder, cell.key, ".attempts.json")
    attempts = read_json(f) if f.is_file() else []
    return {
        "key": cell.key,
        "status": "failed",
        "spec": cell.spec,
        "fn": cell.fn,
        "kwargs": cell.kwargs,
        "error": error,
        "attempts": len([a for a in attempts if "error" not in a]),
        "attempt_errors": [a["error"] for a in attempts if "error" in a],
        "finished": time.time(),
    }


def _error_line(exc: BaseException) -> str:
    """The innermost error of a Ray exception as one line (type: message)."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, BaseException) and cause is not exc:
        return _error_line(cause)
    text = str(exc).strip().splitlines()
    last = next((ln for ln in reversed(text) if ln.strip()), type(exc).__name__)
    return last if ":" in last else f"{type(exc).__name__}: {last}"


# ------------------------------------------------------------------------------------ Ray
def connect(opts: GridOptions) -> bool:
    """Connect to Ray quietly (no dashboard, no worker logs); True when this call started it.

    Raises :class:`GridError` when the cluster cannot be reached or cannot fit a cell.
    """
    import ray

    if ray.is_initialized():
        return False
    common: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.ERROR,
        "configure_logging": True,
    }
    env = {"OMP_NUM_THREADS": str(max(1, int(opts.cpus_per_cell))), **opts.env_vars}
    if os.environ.get("DIFVAR_DATA"):
        env.setdefault("DIFVAR_DATA", os.environ["DIFVAR_DATA"])
    # Ray always starts a small API server; on a loaded machine it may come up late, and Ray
    # then logs "Failed to start the dashboard" with 20 lines of its log. Nothing needs it.
    logging.getLogger("ray._private.services").setLevel(logging.CRITICAL)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    if opts.address and opts.address != "auto":
        _reachable(opts.address)
    if opts.address:
        try:
            ray.init(address=opts.address, runtime_env={"env_vars": env}, **common)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise GridError(
                f"cannot start or join Ray at {opts.address} ({_error_line(exc)}); check "
                "--address (start a cluster with `ray start --head`) or leave it out to run locally"
            ) from exc
    else:
        for attempt in range(1, LOCAL_START_TRIES + 1):
            try:
                # local workers inherit this process's environment: no runtime_env needed
                # (it would add a setup process per worker)
                os.environ.update(env)
                ray.init(
                    num_cpus=opts.num_cpus or os.cpu_count() or 1,
                    object_store_memory=opts.object_store_mb * 1024 * 1024,
                    _system_config={"worker_register_timeout_seconds": WORKER_REGISTER_S},
                    **common,
                )
                break
            except Exception as exc:  # noqa: BLE001 - Ray raises a bare Exception on timeouts
                ray.shutdown()  # stop what did start
                if attempt == LOCAL_START_TRIES:
                    raise GridError(
                        f"a local Ray did not start in {LOCAL_START_TRIES} tries "
                        f"({_error_line(exc)}); the machine may be overloaded: try again, or "
                        "join a running cluster with --address"
                    ) from exc
    try:
        _check_fits(opts)
    except GridError:
        ray.shutdown()
        raise
    return True


def _reachable(address: str) -> None:
    """Fail fast (Ray itself retries for minutes) when nothing listens at HOST:PORT."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise GridError(f"--address {address}: give auto or HOST:PORT (e.g. 10.0.0.5:6379)")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise GridError(
            f"cannot start or join Ray at {address} ({exc.strerror or exc}); check --address "
            "(start a cluster with `ray start --head`) or leave it out to run locally"
        ) from exc


def _check_fits(opts: GridOptions) -> None:
    import ray

    nodes = [n for n in ray.nodes() if n.get("Alive")]
    cpus = max((n["Resources"].get("CPU", 0.0) for n in nodes), default=0.0)
    gpus = max((n["Resources"].get("GPU", 0.0) for n in nodes), default=0.0)
    if opts.cpus_per_cell > cpus:
        raise GridError(
            f"--cpus-per-cell {opts.cpus_per_cell:g} is more than any Ray node has "
            f"({cpus:g}); use --cpus-per-cell {max(cpus, 1):g} or fewer"
        )
    if opts.gpus_per_cell > gpus:
        raise GridError(
            f"--gpus-per-cell {opts.gpus_per_cell:g} but the Ray nodes have {gpus:g} GPU(s); "
            "use --gpus-per-cell 0 here (CPU) or join a cluster with GPUs via --address"
        )


def _held(root: Path, key: str, opts: GridOptions) -> bool:
    """Whether cell ``key`` is running now: its lock is there and not stale (a lock left by a
    cell that was killed in an earlier run is not a running cell)."""
    lock = CellLock(cell_file(root, key, ".lock"), opts.stale_after_s, opts.heartbeat_s)
    return lock.path.is_file() and not lock.is_stale()


def run_grid(
    cells: list[Cell],
    folder: PathLike,
    opts: GridOptions | None = None,
    *,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """Run the unfinished ``cells`` as Ray tasks; returns every cell's record by key.

    Finished cells (same spec) are skipped. ``on_record`` is called after each cell finishes
    or fails (e.g. to rewrite the table); ``log`` gets one line per cell.
    """
    opts = opts or GridOptions()
    root = Path(folder).resolve()
    say = log or (lambda _msg: None)
    keys = [c.key for c in cells]
    if len(set(keys)) != len(keys):
        raise GridError(f"duplicate cell keys in the grid: {sorted(keys)}")
    by_key = {c.key: c for c in cells}
    for c in cells:
        if not KEY_RE.match(c.key) or ".." in c.key:
            raise GridError(f"cell key {c.key!r}: use letters, digits and . _ + = / - only")
        missing = [d for d in c.deps if d not in by_key]
        if missing:
            raise GridError(f"cell {c.key}: unknown dependencies {missing}")
    records: dict[str, dict[str, Any]] = {}
    todo = []
    for c in cells:
        done = finished(root, c)
        if done is not None:
            records[c.key] = done
            say(f"{c.key}: done earlier (skipped)")
        else:
            todo.append(c)
    if not todo:
        return records
    import ray

    started = connect(opts)
    try:
        task = ray.remote(max_calls=1)(execute_cell)  # a fresh process per cell
        refs: dict[str, Any] = {}
        pending = list(todo)
        while pending:  # submit in dependency order
            ready = [c for c in pending if all(d in refs or d in records for d in c.deps)]
            if not ready:
                raise GridError(f"dependency cycle among {[c.key for c in pending]}")
            for c in ready:
                gpus = opts.gpus_per_cell if c.gpus is None else c.gpus
                refs[c.key] = task.options(
                    num_cpus=opts.cpus_per_cell,
                    num_gpus=gpus,
                    max_retries=opts.max_retries,
                    retry_exceptions=True,
                    name=f"cell:{c.key}",
                ).remote(str(root), c, opts, gpus > 0, *[refs[d] for d in c.deps if d in refs])
                pending.remove(c)
        say(f"running {len(todo)} cell(s) on Ray ({len(records)} done earlier)")
        waiting = {ref: key for key, ref in refs.items()}
        t_start = time.time()
        while waiting:
            ready_refs, _ = ray.wait(list(waiting), num_returns=1, timeout=opts.report_every_s)
            if not ready_refs:
                running = [k for k in waiting.values() if _held(root, k, opts)]
                say(
                    f"{len(waiting)} cell(s) to go after {(time.time() - t_start) / 60:.0f} min, "
                    f"running: {', '.join(running) or 'none yet'} (logs: cells/<key>.log)"
                )
                continue
            key = waiting.pop(ready_refs[0])
            try:
                rec = ray.get(ready_refs[0])
                say(f"{key}: done in {rec.get('seconds', 0):.0f} s")
            except Exception as exc:  # retries exhausted: record the failure
                rec = finished(root, by_key[key]) or _failed_record(
                    root, by_key[key], _error_line(exc)
                )
                if rec["status"] == "failed":
                    write_json(cell_file(root, key), rec)
                    say(f"{key}: FAILED after {opts.max_retries + 1} attempt(s): {rec['error']}")
            records[key] = rec
            if on_record is not None:
                on_record(rec)
    finally:
        if started:
            ray.shutdown()
    return records

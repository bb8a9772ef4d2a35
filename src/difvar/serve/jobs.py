"""Fine-tuning jobs: one at a time in a worker process, the rest queued, all state on disk.

A job is a folder ``STATE/jobs/<id>/`` holding ``job.json`` (written by the server: options,
the run it starts from, ``status`` queued / running / cancelled / done / failed, the worker's
pid), the job's own copy of the pairs (``pairs/``), and what the worker writes
(``progress.json``, ``worker.log``, the new run in ``run/``). Since everything is in files, a
page reload or a server restart shows each job as it is: a worker keeps running when the
server dies (its own session), and a restarted server finds it by pid (checked against the
process's command line) or, if it is gone without a result, reports it as stopped.
"""

from __future__ import annotations

import os
import re
import secrets
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from difvar.serve.pair_store import PairStore
from difvar.serve.settings import JobOptions
from difvar.serve.worker import JOB_FILE, LOG_FILE, PAIRS_DIR, PROGRESS_FILE, RUN_DIR
from difvar.utils import read_json, read_json_if_present, write_json

JOB_PATTERN = re.compile(r"^job-\d{8}T\d{12}-[0-9a-f]{8}$")  # sorts by creation time (us)
ACTIVE = ("queued", "running")
FINISHED = ("done", "failed", "cancelled")
CANCEL_GRACE_S = 5.0


class JobError(ValueError):
    """A job request that cannot be honoured (``status``: HTTP code)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


def _alive(pid: int | None, job_dir: Path) -> bool:
    """True when ``pid`` runs this job's worker (not a reused pid)."""
    if not pid:
        return False
    try:
        os.kill(pid, 0)
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, ProcessLookupError):
        return False
    return str(job_dir) in cmd and stat[0] != "Z"


class JobManager:
    """Creates, runs, cancels and reports fine-tuning jobs.

    Args:
        root: ``STATE/jobs``.
        store: the pairs folder (snapshotted into each job when it starts).
        run_from: the run the jobs fine-tune.
        poll_s: how often the supervisor thread looks at the worker (s).
    """

    def __init__(self, root: Path, store: PairStore, run_from: Path, poll_s: float) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.store = store
        self.run_from = Path(run_from).resolve()
        self.poll_s = poll_s
        self._lock = threading.RLock()
        self._procs: dict[str, subprocess.Popen[bytes]] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Check the jobs left by an earlier server, then supervise in a background thread."""
        self.tick()
        self._thread = threading.Thread(target=self._loop, name="difvar-jobs", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop supervising (running workers go on; a restarted server finds them)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _loop(self) -> None:
        while not self._stop.wait(self.poll_s):
            try:
                self.tick()
            except Exception as exc:  # keep supervising; the next tick retries
                print(f"difvar serve: job supervisor: {exc}", file=sys.stderr)

    # ------------------------------------------------------------------ queries
    def job_dir(self, job_id: str) -> Path:
        if not JOB_PATTERN.match(job_id) or not (self.root / job_id / JOB_FILE).is_file():
            raise JobError(404, f"no job {job_id!r}")
        return self.root / job_id

    def ids(self) -> list[str]:
        return sorted(p.name for p in self.root.iterdir() if JOB_PATTERN.match(p.name))

    def get(self, job_id: str) -> dict[str, Any]:
        """A job's state for the pages: job.json merged with the worker's progress."""
        d = self.job_dir(job_id)
        job = read_json(d / JOB_FILE)
        prog = read_json_if_present(d / PROGRESS_FILE)
        out = {**job, "progress": {k: v for k, v in prog.items() if k != "status"}}
        if job["status"] == "queued":
            ahead = [j for j in self.ids() if j < job_id and self._status(j) in ACTIVE]
            out["position"] = len(ahead)
        return out

    def list(self) -> list[dict[str, Any]]:
        return [self.get(j) for j in self.ids()]

    def _status(self, job_id: str) -> str:
        return str(read_json(self.root / job_id / JOB_FILE)["status"])

    def runs(self) -> list[dict[str, Any]]:
        """Fine-tuned runs of finished jobs (newest last)."""
        return [
            {"id": j["id"], "path": str(self.root / j["id"] / RUN_DIR), "created": j["created"]}
            for j in self.list()
            if j["status"] == "done"
        ]

    # ------------------------------------------------------------------ actions
    def submit(self, options: JobOptions) -> dict[str, Any]:
        """Queue a job on the pairs there are now; it starts when no other job runs."""
        if not self.store.list():
            raise JobError(409, "there are no pairs yet; teach the robot on the Teach page first")
        now = time.time()
        stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime(now)) + f"{int(now * 1e6) % 10**6:06d}"
        job_id = f"job-{stamp}-{secrets.token_hex(4)}"
        d = self.root / job_id
        d.mkdir()
        n = self.store.snapshot(d / PAIRS_DIR)
        job = {
            "id": job_id,
            "status": "queued",
            "created": time.time(),
            "options": options.model_dump(),
            "run_from": str(self.run_from),
            "pairs": n,
        }
        write_json(d / JOB_FILE, job)
        self.tick()
        return self.get(job_id)

    def cancel(self, job_id: str) -> dict[str, Any]:
        """Cancel a queued or running job (its worker and the worker's children are stopped)."""
        with self._lock:
            d = self.job_dir(job_id)
            job = read_json(d / JOB_FILE)
            if job["status"] in FINISHED:
                raise JobError(409, f"job {job_id} has already {job['status']}")
            if job["status"] == "running":
                self._kill(job_id, job.get("pid"))
            job.update(status="cancelled", finished=time.time())
            write_json(d / JOB_FILE, job)
        self.tick()
        return self.get(job_id)

    def _kill(self, job_id: str, pid: int | None) -> None:
        d = self.root / job_id
        if not _alive(pid, d):
            return
        assert pid is not None
        try:
            os.killpg(pid, signal.SIGTERM)  # the worker leads its own session: its envs go too
        except ProcessLookupError:
            return
        deadline = time.time() + CANCEL_GRACE_S
        while time.time() < deadline and _alive(pid, d):
            proc = self._procs.get(job_id)
            if proc is not None:
                proc.poll()
            time.sleep(0.05)
        if _alive(pid, d):
            os.killpg(pid, signal.SIGKILL)
        proc = self._procs.pop(job_id, None)
        if proc is not None:
            proc.wait(timeout=CANCEL_GRACE_S)

    def tick(self) -> None:
        """Finish jobs whose worker ended, then start the oldest queued job if none runs."""
        with self._lock:
            running = None
            for job_id in self.ids():
                d = self.root / job_id
                job = read_json(d / JOB_FILE)
                if job["status"] != "running":
                    continue
                proc = self._procs.get(job_id)
                if (
                    proc is not None
                    and proc.poll() is None
                    or proc is None
                    and _alive(job.get("pid"), d)
                ):
                    running = job_id
                    continue
                self._finish(d, job, proc.returncode if proc is not None else None)
                self._procs.pop(job_id, None)
            if running is not None:
                return
            queued = [j for j in self.ids() if self._status(j) == "queued"]
            if queued:
                self._launch(queued[0])

    def _finish(self, d: Path, job: dict[str, Any], code: int | None) -> None:
        prog = read_json_if_present(d / PROGRESS_FILE)
        if prog.get("status") in ("done", "failed"):
            job["status"] = prog["status"]
            if prog.get("error"):
                job["error"] = prog["error"]
        else:
            job["status"] = "failed"
            how = f"with exit code {code}" if code is not None else "while the server was down"
            job["error"] = (
                f"the fine-tuning process stopped {how} before it finished (see {d / LOG_FILE})"
            )
        job["finished"] = time.time()
        write_json(d / JOB_FILE, job)

    def _launch(self, job_id: str) -> None:
        d = self.root / job_id
        job = read_json(d / JOB_FILE)
        env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
        src = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
        with (d / LOG_FILE).open("ab") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", "difvar.serve.worker", str(d.resolve())],
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                env=env,
            )
        self._procs[job_id] = proc
        job.update(status="running", started=time.time(), pid=proc.pid)
        write_json(d / JOB_FILE, job)

    def run_path(self, job_id: str) -> Path:
        """The new run of a finished job."""
        d = self.job_dir(job_id)
        if read_json(d / JOB_FILE)["status"] != "done":
            raise JobError(409, f"job {job_id} has not finished")
        return d / RUN_DIR

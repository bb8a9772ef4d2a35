"""Helpers of the ``difvar serve`` tests: a real server in a subprocess on a free port.

``running_server`` starts ``python -m difvar.cli serve`` (the command users run), waits for
``/api/v1/health``, and always stops it — and any fine-tuning worker it started — when the
block ends, failed or not.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import soundfile as sf

REPO = Path(__file__).resolve().parents[1]
CHECKPOINT = REPO / "checkpoints" / "row-wordset"
START_TIMEOUT_S = 300.0  # a loaded 2-core machine can take minutes to start a server
HTTP_TIMEOUT_S = 60.0  # generous: the tests share 2 cores with a training job
http = httpx.Client(timeout=HTTP_TIMEOUT_S)  # thread-safe; the tests' one HTTP client
TINY_JOB = {"rl_steps": 64, "rep_epochs": 1, "old_pairs": 32, "n_envs": 1, "eval_episodes": 2}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wav_bytes(y: np.ndarray, sr: int = 16000) -> bytes:
    buf = io.BytesIO()
    sf.write(buf, y, sr, format="WAV", subtype="PCM_16")
    return buf.getvalue()


def webm_opus(y: np.ndarray, sr: int) -> bytes:
    """``y`` encoded as a browser's MediaRecorder sends it: WebM with Opus at 48 kHz."""
    import av

    buf = io.BytesIO()
    with av.open(buf, "w", format="webm") as box:
        stream = box.add_stream("libopus", rate=48000)
        stream.layout = "mono"
        frame = av.AudioFrame.from_ndarray(y[None].astype(np.float32), format="flt", layout="mono")
        frame.sample_rate = sr
        for f in av.AudioResampler(format="s16", layout="mono", rate=48000).resample(frame):
            for packet in stream.encode(f):
                box.mux(packet)
        for packet in stream.encode(None):
            box.mux(packet)
    return buf.getvalue()


def corpus_clip(wordset: Path, intent: str, split: str = "unseen", k: int = 0) -> Path:
    """The k-th clip of ``intent`` in a split of the test wordset."""
    import csv

    with (wordset / "manifest.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["intent"] == intent and r["split"] == split]
    return wordset / rows[k]["path"]


def kill_workers(state: Path) -> None:
    """Stop the process group of every job worker recorded under ``state``."""
    for job in (state / "jobs").glob("job-*/job.json"):
        pid = json.loads(job.read_text()).get("pid")
        if pid:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGKILL)


@contextlib.contextmanager
def running_server(
    pairs: Path, state: Path, run: Path = CHECKPOINT, stop_workers: bool = True
) -> Iterator[tuple[str, subprocess.Popen[bytes]]]:
    """``(base URL, process)`` of a fresh ``difvar serve`` on a free loopback port."""
    port = free_port()
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": str(REPO / "src"),
        "PYTHONUNBUFFERED": "1",
    }
    log = (state.parent / f"server-{port}.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "difvar.cli", "serve", "--run", str(run), "--port", str(port),
         "--pairs", str(pairs), "--state", str(state)],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        cwd=REPO,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + START_TIMEOUT_S
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"server exited {proc.returncode}: {log.name}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(base + "/api/v1/health", timeout=5).status_code == 200:
                    break
            if time.time() > deadline:
                raise RuntimeError(f"server did not start in {START_TIMEOUT_S} s: {log.name}")
            time.sleep(0.3)
        yield base, proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if stop_workers:
            kill_workers(state)
        log.close()


def wait_job(base: str, job_id: str, timeout: float = 600.0) -> dict:
    """Poll a job until it has finished (done, failed or cancelled)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        job = http.get(f"{base}/api/v1/jobs/{job_id}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            return job
        time.sleep(0.5)
    raise TimeoutError(f"job {job_id} still {job['status']} after {timeout} s")

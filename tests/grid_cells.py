"""Cell functions for the grid tests (imported by the Ray workers via PYTHONPATH)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any


def logged_cell(work: Path, device: str, log: str, seconds: float, value: int) -> dict[str, Any]:
    """Append (key, pid, start, end) to ``log``; return ``value`` squared and the device seen."""
    t0 = time.time()
    time.sleep(seconds)
    with open(log, "a") as f:
        f.write(json.dumps({"work": str(work), "pid": os.getpid(), "t0": t0, "t1": time.time()}))
        f.write("\n")
    return {
        "square": value * value,
        "device": device,
        "cuda_visible": os.environ.get("CUDA_VISIBLE_DEVICES"),
    }


def crash_once_cell(work: Path, device: str, steps: int) -> dict[str, Any]:
    """Half-way through its first attempt the process dies; the retry resumes the checkpoint."""
    work.mkdir(parents=True, exist_ok=True)
    ckpt = work / "checkpoint.json"
    done = json.loads(ckpt.read_text())["done"] if ckpt.is_file() else 0
    resumed = done
    for i in range(done, steps):
        ckpt.write_text(json.dumps({"done": i + 1}))
        if i + 1 == steps // 2 and resumed == 0:
            os._exit(1)  # the worker dies like a killed process (no exception, no cleanup)
    return {"done": steps, "resumed_from": resumed}


def failing_cell(work: Path, device: str, why: str) -> dict[str, Any]:
    """Always fails with a clear error."""
    raise ValueError(why)

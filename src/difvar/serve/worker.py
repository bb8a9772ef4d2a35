"""The fine-tuning worker: ``python -m difvar.serve.worker JOB_DIR`` (one process per job).

It runs Alg. 1 (``Method.finetune``, what ``difvar finetune`` calls) on the job's snapshot of
the pairs, evaluates the run it started from and the new run in the deployment domain, and
reports to ``JOB_DIR/progress.json`` (atomic writes) as it goes: the phase, the overall
fraction done, and at the end the success before and after, or why it failed. The server
never computes in its own thread; it only reads that file.

The run it starts from is only read: the new run is written to ``JOB_DIR/run``.
"""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from difvar.utils import read_json, read_json_if_present, write_json

JOB_FILE = "job.json"
PROGRESS_FILE = "progress.json"
PAIRS_DIR = "pairs"
RUN_DIR = "run"
LOG_FILE = "worker.log"
WORKER_NICE = 10  # the web server (and the robot API) keep priority over training
REPORT_EVERY_S = 0.5
# Share of the job's time per phase, for one progress bar.
PHASES = {"before": (0.0, 0.05), "rep": (0.05, 0.35), "rl": (0.35, 0.9), "after": (0.9, 1.0)}
PHASE_TEXT = {
    "before": "testing the robot before fine-tuning",
    "rep": "learning from your pairs",
    "rl": "practising on its own",
    "after": "testing the fine-tuned robot",
}


class Reporter:
    """Writes ``progress.json``: ``status``, ``phase``, ``message``, ``fraction`` in [0, 1], results."""

    def __init__(self, job_dir: Path) -> None:
        self.path = job_dir / PROGRESS_FILE
        self.state: dict[str, Any] = {"status": "running", "fraction": 0.0, "pid": os.getpid()}
        self._last = 0.0
        self._lock = threading.Lock()

    def update(self, force: bool = False, **fields: Any) -> None:
        with self._lock:
            self.state.update(fields, updated=time.time())
            if force or time.time() - self._last >= REPORT_EVERY_S:
                write_json(self.path, self.state)
                self._last = time.time()

    def phase(self, name: str, within: float = 0.0, detail: str = "") -> None:
        lo, hi = PHASES[name]
        msg = PHASE_TEXT[name] + (f" ({detail})" if detail else "")
        self.update(phase=name, message=msg, fraction=round(lo + (hi - lo) * within, 4))


@contextmanager
def rl_progress(report: Callable[[int, int], None]) -> Iterator[None]:
    """Report PPO's env steps while ``train_rl`` runs (it takes no callback of ours).

    Wraps ``PPO.learn`` in this worker process only, adding a callback that calls
    ``report(steps done, steps total)`` after every env step batch.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    class _Progress(BaseCallback):
        def __init__(self, total: int) -> None:
            super().__init__()
            self.total = total
            self.start = 0

        def _on_training_start(self) -> None:
            self.start = int(self.model.num_timesteps)

        def _on_step(self) -> bool:
            report(int(self.model.num_timesteps) - self.start, self.total)
            return True

    original = PPO.learn

    def learn(self: PPO, total_timesteps: int, callback: Any = None, **kw: Any) -> PPO:
        cb = _Progress(int(total_timesteps))
        callback = CallbackList([callback, cb]) if callback is not None else cb
        return original(self, total_timesteps, callback=callback, **kw)

    PPO.learn = learn  # type: ignore[method-assign]
    try:
        yield
    finally:
        PPO.learn = original  # type: ignore[method-assign]


def _watch_rep(last_pt: Path, epochs: int, rep: Reporter, stop: threading.Event) -> None:
    """Report Dif-VAR fine-tuning epochs from its per-epoch checkpoint ``last.pt``."""
    import torch

    seen = 0.0
    while not stop.wait(REPORT_EVERY_S):
        try:
            mtime = last_pt.stat().st_mtime
        except FileNotFoundError:
            continue
        if mtime == seen:
            continue
        seen = mtime
        try:
            epoch = int(torch.load(last_pt, map_location="cpu", weights_only=False)["epoch"])
        except Exception:  # replaced while reading: the next poll gets it
            continue
        rep.phase("rep", epoch / max(1, epochs), f"round {epoch} of {epochs}")


def _success(run: Path, domain: str, episodes: int) -> dict[str, Any]:
    """Success in ``domain`` with ``episodes`` per intent (EvalConfig's held-out env seeds)."""
    from difvar.config import EvalConfig
    from difvar.methods import get_method
    from difvar.methods.base import run_config

    cfg = EvalConfig(domain=domain, episodes_per_intent=episodes, seeds=1)  # type: ignore[arg-type]
    res = get_method(run_config(run).method).evaluate_run(run, cfg, progress=False)
    return {
        "success_rate": res["success_rate"],
        "per_intent": res["per_intent"],
        "episodes": res["episodes"],
    }


def run_job(job_dir: Path) -> dict[str, Any]:
    """Run the job in ``job_dir`` (see the module docstring); returns the final progress."""
    import torch

    from difvar.audio.words import run_hearing_lm
    from difvar.config import FinetuneConfig
    from difvar.methods import get_method
    from difvar.methods.base import run_config
    from difvar.methods.finetune import FINETUNE_REP_DIR
    from difvar.representation.user_pairs import load_user_pairs
    from difvar.serve.settings import JobOptions
    from difvar.utils import limit_threads

    limit_threads(1)
    torch.set_num_threads(1)
    job = read_json(job_dir / JOB_FILE)
    opts = JobOptions(**job["options"])
    run_from = Path(job["run_from"])
    out = job_dir / RUN_DIR
    rep = Reporter(job_dir)
    rep.update(force=True, message="starting", phase="before")
    rl = run_config(run_from)
    if opts.eval_episodes:
        rep.phase("before")
        before = _success(run_from, opts.domain, opts.eval_episodes)
        rep.update(force=True, before=before)
    lm = run_hearing_lm(rl.sounds, rl.word_bins, rl.word_lm)
    pairs = load_user_pairs(job_dir / PAIRS_DIR, rl.image_size, word_bins=rl.word_bins, lm=lm)
    rep.update(force=True, pairs=len(pairs), nothing_pairs=int(pairs.empty.sum()))
    cfg = FinetuneConfig(
        old_pairs=opts.old_pairs,
        rep_epochs=opts.rep_epochs,
        rl_steps=opts.rl_steps,
        train_branches=opts.train_branches,
        domain=opts.domain,  # type: ignore[arg-type]
        n_envs=opts.n_envs,
        seed=opts.seed,
        device="cpu",
    )
    stop = threading.Event()
    rep.phase("rep", 0.0, "collecting the robot's old examples")
    watcher = threading.Thread(
        target=_watch_rep,
        args=(out / FINETUNE_REP_DIR / "last.pt", opts.rep_epochs, rep, stop),
        daemon=True,
    )
    watcher.start()
    started_rl = threading.Event()

    def on_rl(done: int, total: int) -> None:
        if not started_rl.is_set():
            started_rl.set()
            stop.set()
        rep.phase("rl", min(1.0, done / max(1, total)), f"{min(done, total):,} of {total:,} steps")

    try:
        with rl_progress(on_rl):
            info = get_method(rl.method).finetune(run_from, pairs, out, cfg, progress=False)
    finally:
        stop.set()
    result: dict[str, Any] = {"steps": info.get("steps"), "label_usage": info.get("label_usage")}
    if opts.eval_episodes:
        rep.phase("after")
        result["after"] = _success(out, opts.domain, opts.eval_episodes)
    rep.update(force=True, status="done", fraction=1.0, message="finished", run=str(out), **result)
    return rep.state


def main(argv: list[str]) -> int:
    """Entry point; exit 0 when the job finished, 1 when it failed (reason in progress.json)."""
    if len(argv) != 1:
        print("usage: python -m difvar.serve.worker JOB_DIR", file=sys.stderr)
        return 2
    job_dir = Path(argv[0])
    os.nice(WORKER_NICE)
    try:
        run_job(job_dir)
    except Exception as exc:
        traceback.print_exc()
        state = read_json_if_present(job_dir / PROGRESS_FILE)
        state.update(
            status="failed",
            error=f"{type(exc).__name__}: {exc}".strip(),
            message="failed",
            updated=time.time(),
        )
        write_json(job_dir / PROGRESS_FILE, state)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover - run as a process by the job manager
    sys.exit(main(sys.argv[1:]))

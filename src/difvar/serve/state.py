"""What one server holds: the run(s), the pairs folder, jobs, open worlds and goal ids."""

from __future__ import annotations

import secrets
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from difvar.audio.features import DEFAULT_MFCC, mfcc
from difvar.config import RLConfig
from difvar.serve.jobs import JobError, JobManager
from difvar.serve.pair_store import PairStore
from difvar.serve.robot import EpisodeMemory, Robot, World, action_names
from difvar.serve.settings import ServeConfig
from difvar.utils import read_json, write_json

ORIGINAL = "original"
ACTIVE_FILE = "active.json"
MAX_ROBOTS = 3  # loaded runs kept in memory (the original and the latest fine-tuned ones)


@dataclass(frozen=True)
class Goal:
    """A command given to the robot API: which run embedded it, v^S_g ``(d,)``, nearest intent.

    A goal is one episode: ``memory`` holds the views its ``/act`` calls showed and the actions
    they answered, for a policy that remembers views or actions (``None`` otherwise); a new
    ``/goal`` starts a new episode."""

    run: str
    v: np.ndarray
    intent: int
    similarity: float
    memory: EpisodeMemory | None = None


def warm_up_decoders() -> None:
    """Import and run the audio stack once, so the first upload is not seconds slower."""
    import librosa

    y = np.sin(np.linspace(0, 400, 4000, dtype=np.float32))
    librosa.resample(y, orig_sr=8000, target_sr=16000, res_type="soxr_hq")
    librosa.effects.trim(y)
    mfcc(y)


class ServeState:
    """Everything the routes share.

    Args:
        run: the trained run folder the server starts from.
        pairs: the pairs folder (``NAME.png`` + ``NAME.wav``).
        state: where jobs and the active run are kept.
    """

    def __init__(self, run: Path, pairs: Path, state: Path, cfg: ServeConfig) -> None:
        from difvar.methods.base import run_config

        self.cfg = cfg
        self.run = Path(run).resolve()
        self.rl: RLConfig = run_config(self.run)
        self.mfcc = DEFAULT_MFCC
        self.store = PairStore(pairs, self.mfcc.sample_rate)
        self.recovered = self.store.recover()
        self.state_dir = Path(state)
        self.state_dir.mkdir(parents=True, exist_ok=True)
        self.jobs = JobManager(self.state_dir / "jobs", self.store, self.run, cfg.job_poll_seconds)
        self.actions = action_names(self.rl.env)
        self._robots: OrderedDict[str, Robot] = OrderedDict()
        self._worlds: OrderedDict[str, World] = OrderedDict()
        self._goals: OrderedDict[str, Goal] = OrderedDict()
        self._lock = threading.RLock()
        self._robot_lock = threading.Lock()
        warm_up_decoders()

    # ------------------------------------------------------------------ runs
    def run_path(self, run_id: str) -> Path:
        if run_id == ORIGINAL:
            return self.run
        try:
            return self.jobs.run_path(run_id)
        except JobError as exc:
            raise JobError(404, f"no fine-tuned robot {run_id!r}") from exc

    def runs(self) -> list[dict[str, object]]:
        return [{"id": ORIGINAL, "path": str(self.run), "created": None}, *self.jobs.runs()]

    @property
    def active(self) -> str:
        f = self.state_dir / ACTIVE_FILE
        run_id = read_json(f).get("run", ORIGINAL) if f.is_file() else ORIGINAL
        try:
            self.run_path(run_id)
        except JobError:
            return ORIGINAL
        return run_id

    def set_active(self, run_id: str) -> None:
        self.run_path(run_id)
        write_json(self.state_dir / ACTIVE_FILE, {"run": run_id})

    def robot(self, run_id: str) -> Robot:
        """The loaded run ``run_id`` (loaded on first use; a few kept)."""
        with self._robot_lock:
            if run_id in self._robots:
                self._robots.move_to_end(run_id)
                return self._robots[run_id]
            r = Robot(
                self.run_path(run_id),
                self.cfg.mask_failed_actions,
                self.cfg.mask_tried_actions,
                self.cfg.revisit_tolerance,
            )
            self._robots[run_id] = r
            while len(self._robots) > MAX_ROBOTS:
                self._robots.popitem(last=False)
            return r

    # ------------------------------------------------------------------ worlds
    def new_world(self, domain: str) -> str:
        world_id = secrets.token_hex(8)
        w = World(self.rl, domain, seed=int(time.time_ns() % 2**31))
        with self._lock:
            self._worlds[world_id] = w
            while len(self._worlds) > self.cfg.max_worlds:
                _, old = self._worlds.popitem(last=False)
                with old.lock:
                    old.close()
        return world_id

    def world(self, world_id: str) -> World:
        with self._lock:
            w = self._worlds.get(world_id)
            if w is None:
                raise JobError(404, "this view has expired; reload the page for a new one")
            self._worlds.move_to_end(world_id)
            return w

    # ------------------------------------------------------------------ goals
    def add_goal(self, goal: Goal) -> str:
        goal_id = secrets.token_hex(8)
        with self._lock:
            self._goals[goal_id] = goal
            while len(self._goals) > self.cfg.max_goals:
                self._goals.popitem(last=False)
        return goal_id

    def goal(self, goal_id: str) -> Goal:
        with self._lock:
            g = self._goals.get(goal_id)
        if g is None:
            raise JobError(404, f"unknown goal id {goal_id!r}; POST a recording to /api/v1/goal")
        return g

    def close(self) -> None:
        self.jobs.stop()
        with self._lock:
            for w in self._worlds.values():
                w.close()
            self._worlds.clear()

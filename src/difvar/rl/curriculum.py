"""Where training episodes start: an adaptive reverse curriculum over start states.

Desk's policies learn the last few steps of a task and not the approach before them
(``docs/desk.md``): the value earned near done does not spread back to starts farther out,
because a fixed start distribution puts too few starts just beyond what the policy can do.
:class:`StartCurriculum` (after Florensa et al. 2017, "Reverse curriculum generation") starts a
share of the *training* episodes (``StartCurriculumConfig.share``) ``j`` scripted-solver steps
short of the goal's own task done, ``j`` uniform in ``[1, reach_g]``, or for a ``frontier``
share of them in the band ``[ceil(reach_g / growth), reach_g]``, so that a reach past the
path's length trains from the free start itself; after every rollout it moves each goal's
reach from the success of its last ``window`` curriculum episodes (the frontier's, when
``frontier`` > 0):

    rate >= raise_at:  reach_g <- min(max_reach, ceil(reach_g * growth))
    rate <  lower_at:  reach_g <- max(first_reach, floor(reach_g / growth))

(the window is emptied after each change). The reward stays Dif-VAR's and the other episodes
start as the world's evaluation does; evaluation (:mod:`difvar.rl.evaluate`) makes its own
envs, which never start by the curriculum. The reaches and their history are written to
``start_curriculum.json`` in the run folder after every change, and a resumed run starts from
them (they may be a little ahead of the checkpoint it resumes from); a run that continues
another's policy (fine-tuning) starts from that run's reaches.
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from difvar.config import StartCurriculumConfig
from difvar.envs.desk.env import CURRICULUM_START, FRONTIER_START
from difvar.utils import read_json_if_present, write_json

__all__ = ["CURRICULUM_FILE", "StartCurriculum", "next_reach"]

CURRICULUM_FILE = "start_curriculum.json"


def next_reach(reach: int, rate: float, cfg: StartCurriculumConfig) -> int:
    """A goal's next reach (solver steps, ``>= 1``) from its curriculum episodes' success
    ``rate`` in ``[0, 1]`` at ``reach``."""
    if rate >= cfg.raise_at:
        return min(cfg.max_reach, max(reach + 1, math.ceil(reach * cfg.growth)))
    if rate < cfg.lower_at:
        return max(cfg.first_reach, min(reach - 1, math.floor(reach / cfg.growth)))
    return reach


class StartCurriculum(BaseCallback):
    """Sets the training envs' curriculum (``env_method("set_start_curriculum", ...)``) and moves
    each goal's reach after every rollout; reads ``infos[k]["start_kind"]``, ``["goal"]`` and
    ``["is_success"]`` of every finished episode. Logs ``curriculum/reach_<g>`` and
    ``curriculum/success_<g>`` to TensorBoard."""

    def __init__(
        self,
        cfg: StartCurriculumConfig,
        n_intents: int,
        run_dir: Path,
        continued_from: Path | None = None,
    ) -> None:
        """``continued_from``: the folder of the policy this run continues (its
        ``start_curriculum.json`` gives the first reaches when this run has none yet)."""
        super().__init__()
        self.cfg = cfg
        self.path = Path(run_dir) / CURRICULUM_FILE
        saved = read_json_if_present(self.path)
        if not saved and continued_from is not None:
            saved = {
                "reaches": read_json_if_present(continued_from / CURRICULUM_FILE).get("reaches")
            }
        reaches = saved.get("reaches")
        if not (isinstance(reaches, list) and len(reaches) == n_intents):
            reaches = [cfg.first_reach] * n_intents
        self.reaches = [min(cfg.max_reach, max(cfg.first_reach, int(r))) for r in reaches]
        self.history: list[dict[str, Any]] = list(saved.get("history", []))
        self.outcomes: list[deque[bool]] = [deque(maxlen=cfg.window) for _ in range(n_intents)]

    def lows(self) -> list[int]:
        """Each goal's nearest frontier start ``ceil(reach / growth)`` (solver steps)."""
        return [min(r, max(1, math.ceil(r / self.cfg.growth))) for r in self.reaches]

    def _send(self) -> None:
        self.training_env.env_method(
            "set_start_curriculum", self.cfg.share, self.reaches, self.cfg.frontier, self.lows()
        )

    def _on_training_start(self) -> None:
        self._send()

    def _on_step(self) -> bool:
        dones: np.ndarray = self.locals["dones"]
        infos: list[dict[str, Any]] = self.locals["infos"]
        counted = FRONTIER_START if self.cfg.frontier > 0 else CURRICULUM_START
        for k in np.flatnonzero(dones):
            if infos[k].get("start_kind") == counted:
                goal = int(infos[k]["goal"])
                self.outcomes[goal].append(bool(infos[k].get("is_success", False)))
        return True

    def _on_rollout_end(self) -> None:
        changed = False
        for g, outcomes in enumerate(self.outcomes):
            if len(outcomes) < self.cfg.window:
                continue
            rate = float(np.mean(outcomes))
            self.logger.record(f"curriculum/success_{g}", rate)
            new = next_reach(self.reaches[g], rate, self.cfg)
            outcomes.clear()
            if new != self.reaches[g]:
                self.history.append(
                    {"step": int(self.num_timesteps), "goal": g, "reach": new, "rate": rate}
                )
                self.reaches[g], changed = new, True
        for g, r in enumerate(self.reaches):
            self.logger.record(f"curriculum/reach_{g}", r)
        if changed:
            self._send()
            write_json(
                self.path,
                {"config": self.cfg.model_dump(), "reaches": self.reaches, "history": self.history},
            )

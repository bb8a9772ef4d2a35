"""Which goal the robot practises: per-intent training success, and goals drawn by failure.

With the goal drawn uniformly, a multi-goal policy can settle on the intents it already reaches
and starve the one it fails on (Row-real's "first object", ``docs/worlds.md``).
:class:`GoalSampling` counts, from the episodes PPO collects, each goal intent's training
success over its last ``window`` episodes, logs it to TensorBoard (``goals/success_<i>``) and,
with ``RLConfig.goal_sampling == "by_failure"``, sets the envs' goal weights after every rollout
to

    w_i = floor + (1 - success_i),   p_i = w_i / sum_j w_j

(an intent with fewer than ``min_episodes`` counted episodes gets ``w_i = 1 + floor``). The
reward is untouched: only how often each command is given in training changes. Evaluation
(:mod:`difvar.rl.evaluate`) makes its own envs, which draw goals uniformly or per intent.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from difvar.config import RLConfig

__all__ = ["GoalSampling", "goal_weights"]


def goal_weights(success: list[float | None], floor: float) -> np.ndarray:
    """Sampling probabilities ``(n_intents,)`` float64 from per-intent success rates in
    ``[0, 1]`` (``None`` = not enough episodes yet, weighted as never reached)."""
    w = np.array([1.0 + floor if s is None else floor + (1.0 - s) for s in success])
    return w / w.sum()


class GoalSampling(BaseCallback):
    """Per-intent training success; with ``by_failure`` it also sets the goal weights.

    Reads ``infos[k]["goal"]`` and ``infos[k]["is_success"]`` of every finished episode.
    The counts live in memory: a resumed run starts again from uniform weights and refills
    them within a few rollouts.
    """

    def __init__(self, cfg: RLConfig, n_intents: int) -> None:
        super().__init__()
        self.active = cfg.goal_sampling == "by_failure"
        self.floor = cfg.goal_sampling_floor
        self.min_episodes = cfg.goal_sampling_min_episodes
        self.outcomes: list[deque[bool]] = [
            deque(maxlen=cfg.goal_sampling_window) for _ in range(n_intents)
        ]
        self.weights = np.full(n_intents, 1.0 / n_intents)

    def success_rates(self) -> list[float | None]:
        """Each intent's success rate over its counted episodes; ``None`` below the minimum."""
        return [float(np.mean(o)) if len(o) >= self.min_episodes else None for o in self.outcomes]

    def _on_step(self) -> bool:
        dones: np.ndarray = self.locals["dones"]
        infos: list[dict[str, Any]] = self.locals["infos"]
        for k in np.flatnonzero(dones):
            goal = infos[k].get("goal")
            if goal is not None:
                self.outcomes[int(goal)].append(bool(infos[k].get("is_success", False)))
        return True

    def _on_rollout_end(self) -> None:
        rates = self.success_rates()
        for i, r in enumerate(rates):
            if r is not None:
                self.logger.record(f"goals/success_{i}", r)
        if not self.active:
            return
        self.weights = goal_weights(rates, self.floor)
        self.training_env.env_method("set_goal_weights", self.weights)
        for i, w in enumerate(self.weights):
            self.logger.record(f"goals/weight_{i}", float(w))

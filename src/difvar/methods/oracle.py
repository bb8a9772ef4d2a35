"""Oracle (Sec. 4.2 (6)): perfect ASR and NLU — the ground-truth intent and the task reward.

The policy sees the camera image, the robot state and the goal's true intent as a one-hot
vector, and learns from the simulator's hand-tuned reward with the view-intent auxiliary loss.
Its success rate is the ceiling of what a policy of this size learns in the step budget.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from difvar.config import RLConfig
from difvar.methods.task_reward import EnvFacts, IntentFn, TaskRewardMethod


class Oracle(TaskRewardMethod):
    """Ground-truth intent (one-hot) + hand-tuned reward (the paper's "Oracle")."""

    name = "oracle"

    def intent_fn(
        self, run: Path, rl: RLConfig, env_kwargs: dict[str, Any], facts: EnvFacts, mode: str
    ) -> IntentFn | None:
        return facts.labeler

    def intent_is_label(self, mode: str) -> bool:
        return True

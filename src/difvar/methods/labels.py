"""Label usage (LU), counted as the paper defines it ("Definition of labels", Sec. 4.2).

* Dif-VAR: 1 label per (I, S, y) training pair or (I, S) fine-tuning pair.
* VAR: 2 labels per (I, S+, S-) triplet (the positive and the negative).
* E2E: about 3 labels per RL step (target-state check, distance measure, one-hot label).
* ANR / Oracle: the simulator's reward (state check + distance) per RL step, 2 each.

RL with the current-sound reward r^ic uses the simulator's sound trigger S_t at each step; we
count it separately (``sound_trigger_steps``), since the paper's LU does not include it.
"""

from __future__ import annotations

from typing import Any

E2E_LABELS_PER_STEP = 3
REWARD_LABELS_PER_STEP = 2
VAR_LABELS_PER_TRIPLET = 2


def difvar_training_labels(n_pairs: int, rl_steps: int, reward: str) -> dict[str, Any]:
    """LU of training Dif-VAR on ``n_pairs`` pairs and RL with reward ``i`` or ``ic``."""
    return {
        "total": int(n_pairs),
        "pairs": int(n_pairs),
        "rl_steps": int(rl_steps),
        "sound_trigger_steps": int(rl_steps) if reward == "ic" else 0,
    }


def difvar_finetune_labels(n_user_pairs: int, rl_steps: int, reward: str) -> dict[str, Any]:
    """LU of Alg. 1: one label per user pair; self-supervised RL with r^i uses none."""
    return {
        "total": int(n_user_pairs),
        "pairs": int(n_user_pairs),
        "rl_steps": int(rl_steps),
        "sound_trigger_steps": int(rl_steps) if reward == "ic" else 0,
    }

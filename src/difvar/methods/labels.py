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
        "sound_trigger_steps": int(rl_steps) if reward.startswith("ic") else 0,
    }


def difvar_finetune_labels(n_user_pairs: int, rl_steps: int, reward: str) -> dict[str, Any]:
    """LU of Alg. 1: one label per user pair; self-supervised RL with r^i uses none."""
    return {
        "total": int(n_user_pairs),
        "pairs": int(n_user_pairs),
        "rl_steps": int(rl_steps),
        "sound_trigger_steps": int(rl_steps) if reward.startswith("ic") else 0,
    }


# ---------------------------------------------------------------------- baselines (issue 6)

ONE_HOT_LABELS_PER_STEP = 1  # the one-hot label of the auxiliary losses (paper: "a one-hot label")


def episodes_in(rl_steps: int, n_envs: int, episode_length: int) -> int:
    """Episodes started by ``n_envs`` envs in ``rl_steps`` total steps of fixed-length episodes."""
    per_env = -(-int(rl_steps) // max(1, int(n_envs)))
    return int(n_envs) * -(-per_env // max(1, int(episode_length)))


def task_reward_labels(
    rl_steps: int,
    *,
    one_hot_per_step: int,
    intent_labels: int = 0,
    nlu_labels: int = 0,
) -> dict[str, Any]:
    """LU of PPO on the simulator's reward (E2E, ANR, Oracle; training or fine-tuning).

    Args:
        rl_steps: env steps; each costs the reward's 2 labels (state check + distance).
        one_hot_per_step: 1 with auxiliary classification losses (a one-hot label per step), 0
            without.
        intent_labels: ground-truth intent ids given to the policy (Oracle: one per episode).
        nlu_labels: (transcript, intent) examples the ANR's text classifier was trained on.
    """
    reward = REWARD_LABELS_PER_STEP * int(rl_steps)
    one_hot = int(one_hot_per_step) * int(rl_steps)
    return {
        "total": reward + one_hot + int(intent_labels) + int(nlu_labels),
        "reward_labels": reward,
        "one_hot_labels": one_hot,
        "intent_labels": int(intent_labels),
        "nlu_labels": int(nlu_labels),
        "rl_steps": int(rl_steps),
        "labels_per_step": REWARD_LABELS_PER_STEP + int(one_hot_per_step),
    }


def var_labels(n_triplets: int, n_empty: int, rl_steps: int, reward: str) -> dict[str, Any]:
    """LU of VAR: 2 per (I, S+, S-) triplet, 1 per empty-view pair (its e label)."""
    return {
        "total": VAR_LABELS_PER_TRIPLET * int(n_triplets) + int(n_empty),
        "triplets": int(n_triplets),
        "empty_pairs": int(n_empty),
        "rl_steps": int(rl_steps),
        "sound_trigger_steps": int(rl_steps) if reward.startswith("ic") else 0,
    }

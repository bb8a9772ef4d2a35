"""Label usage (LU), counted as the paper defines it ("Definition of labels", Sec. 4.2).

* Dif-VAR: 1 label per (I, S, y) training pair or (I, S) fine-tuning pair.
* VAR: 2 labels per (I, S+, S-) triplet (the positive and the negative).
* E2E: about 3 labels per RL step (target-state check, distance measure, one-hot label).
* ANR / Oracle: the simulator's reward (state check + distance) per RL step, 2 each.

RL with a reward that adds the current sound (r^ic, ``REWARD_KINDS[kind].current_sound``) uses
the simulator's sound trigger S_t at each step; we count it separately
(``sound_trigger_steps``), since the paper's LU does not include it.
"""

from __future__ import annotations

from typing import Any

from difvar.config import REWARD_KINDS, RewardKind

E2E_LABELS_PER_STEP = 3
REWARD_LABELS_PER_STEP = 2
VAR_LABELS_PER_TRIPLET = 2


def sound_trigger_steps(rl_steps: int, reward: RewardKind) -> int:
    """RL steps that read the simulator's sound trigger S_t: all of them for the rewards that
    add the current sound (``REWARD_KINDS[reward].current_sound``), none otherwise."""
    return int(rl_steps) if REWARD_KINDS[reward].current_sound else 0


def difvar_labels(n_pairs: int, rl_steps: int, reward: RewardKind) -> dict[str, Any]:
    """LU of Dif-VAR: one label per pair, the ``n_pairs`` (I, S, y) training pairs or (I, S)
    user pairs of Alg. 1; RL with Dif-VAR's reward uses none."""
    return {
        "total": int(n_pairs),
        "pairs": int(n_pairs),
        "rl_steps": int(rl_steps),
        "sound_trigger_steps": sound_trigger_steps(rl_steps, reward),
    }


# ---------------------------------------------------------------------- baselines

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


def var_labels(n_triplets: int, n_empty: int, rl_steps: int, reward: RewardKind) -> dict[str, Any]:
    """LU of VAR: 2 per (I, S+, S-) triplet, 1 per empty-view pair (its e label)."""
    return {
        "total": VAR_LABELS_PER_TRIPLET * int(n_triplets) + int(n_empty),
        "triplets": int(n_triplets),
        "empty_pairs": int(n_empty),
        "rl_steps": int(rl_steps),
        "sound_trigger_steps": sound_trigger_steps(rl_steps, reward),
    }

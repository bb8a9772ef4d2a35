"""E2E (Sec. 4.2 (1), Chang et al. 2020): end-to-end PPO from the raw image and goal MFCC.

The policy reads the camera image (NatureCNN), the robot state and the goal command's MFCC (a
small CNN), and learns from the simulator's hand-tuned reward. Two auxiliary classification
heads, trained on every rollout (:class:`difvar.methods.task_reward.AuxPPO`), give it the
supervision the paper lists: the intent of the current view (image, with the empty intent) and
the intent of the goal command (sound). Label usage: about 3 labels per step (the reward's
state check and distance, a one-hot label), plus the goal intent once per episode.

Fine-tuning (App. F): the whole policy continues end-to-end in the new domain with the same
losses and labels, until the label budget ``len(pairs)`` is spent.
"""

from __future__ import annotations

from difvar.methods.task_reward import TaskRewardMethod


class E2E(TaskRewardMethod):
    """End-to-end RL with auxiliary image and sound losses (the paper's "E2E")."""

    name = "e2e"
    sound_input = True
    aux_goal = True

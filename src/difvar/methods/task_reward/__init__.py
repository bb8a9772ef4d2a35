"""Task-reward baselines (E2E, ANR, Oracle): PPO on the simulator's hand-tuned reward with
auxiliary classification losses.

* :mod:`.observations`: the policy's observations and the labels of the auxiliary losses
  (:class:`TaskObsVecEnv`), and :class:`ClipIntents` (goal MFCC -> intent).
* :mod:`.policy`: the networks (:class:`TaskFeatures`, :class:`AuxPolicy`) and :class:`AuxPPO`.
* :mod:`.method`: :class:`TaskRewardMethod`, what E2E, ANR and Oracle share (train, fine-tune
  within a label budget, evaluate).
"""

from difvar.methods.task_reward.method import (
    TASK_CONFIG_FILE,
    EnvFacts,
    TaskRewardMethod,
    label_budget_steps,
    probe_env,
)
from difvar.methods.task_reward.observations import (
    LABEL_PREFIX,
    UNKNOWN,
    ClipIntents,
    IntentFn,
    TaskObsVecEnv,
)
from difvar.methods.task_reward.policy import AuxPolicy, AuxPPO, TaskFeatures, make_aux_ppo

__all__ = [
    "LABEL_PREFIX",
    "TASK_CONFIG_FILE",
    "UNKNOWN",
    "AuxPPO",
    "AuxPolicy",
    "ClipIntents",
    "EnvFacts",
    "IntentFn",
    "TaskFeatures",
    "TaskObsVecEnv",
    "TaskRewardMethod",
    "label_budget_steps",
    "make_aux_ppo",
    "probe_env",
]

"""RL on top of a representation: intrinsic-reward VecEnv, PPO training, evaluation."""

from difvar.rl.reward import IntrinsicRewardVecEnv
from difvar.rl.train import train_rl
from difvar.rl.vec import make_vec_env

__all__ = ["IntrinsicRewardVecEnv", "make_vec_env", "train_rl"]

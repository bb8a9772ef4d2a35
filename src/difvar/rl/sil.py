"""Self-imitation (Oh et al. 2018, "Self-Imitation Learning"): PPO that replays its own good
episodes.

Under Dif-VAR's intrinsic reward a world like Desk pays only once a task is done, and a policy
that succeeds in a few of its episodes learns from each success once, in the PPO update of that
rollout, then never again. :class:`SelfImitationPPO` keeps the transitions of the episodes whose
summed intrinsic reward reached ``PPOConfig.sil_min_return`` in a buffer, with their discounted
returns ``R_t``, and after each PPO update takes ``sil_batches`` extra gradient steps on

    L_sil = - log pi(a_t | s_t) (R_t - V(s_t))_+ / mean((R - V)_+)  +  c_v  0.5 (R_t - V(s_t))_+^2

over batches drawn from it: the policy imitates its own past actions only where they did
better than it now expects (the clipped advantage), and the value learns those returns. The
reward is untouched: the same intrinsic reward, its episodes replayed. ``self_imitation`` = 0 (the
default, the paper) is plain PPO. The buffer is not saved with the policy: a resumed run starts
it empty.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from torch import nn

from difvar.config import PPOConfig


class EpisodeReplay:
    """A ring buffer of transitions ``(observation, action, discounted return)``.

    Args:
        capacity: transitions kept (the oldest go first).
        gamma: the discount of the returns.
        min_return: episodes whose summed reward is below this are not kept.
    """

    def __init__(self, capacity: int, gamma: float, min_return: float) -> None:
        self.capacity = int(capacity)
        self.gamma = float(gamma)
        self.min_return = float(min_return)
        self.obs: dict[str, np.ndarray] = {}
        self.actions = np.zeros(self.capacity, np.int64)
        self.returns = np.zeros(self.capacity, np.float32)
        self.size = 0
        self.episodes = 0
        self._next = 0

    def add_episode(
        self, obs: dict[str, np.ndarray], actions: np.ndarray, rewards: np.ndarray
    ) -> bool:
        """Keep one episode (``obs`` of ``(T, ...)`` arrays, ``actions`` and ``rewards`` of
        ``(T,)``) if its summed reward reaches ``min_return``; returns whether it was kept."""
        if float(rewards.sum()) < self.min_return:
            return False
        returns = np.zeros(len(rewards), np.float32)
        running = 0.0
        for t in range(len(rewards) - 1, -1, -1):
            running = float(rewards[t]) + self.gamma * running
            returns[t] = running
        if not self.obs:
            self.obs = {k: np.zeros((self.capacity, *v.shape[1:]), v.dtype) for k, v in obs.items()}
        idx = (self._next + np.arange(len(rewards))) % self.capacity
        for k, v in obs.items():
            self.obs[k][idx] = v
        self.actions[idx] = actions
        self.returns[idx] = returns
        self._next = int((idx[-1] + 1) % self.capacity)
        self.size = min(self.capacity, self.size + len(rewards))
        self.episodes += 1
        return True

    def sample(
        self, n: int, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """``n`` transitions drawn uniformly: observations, actions ``(n,)``, returns ``(n,)``."""
        idx = rng.integers(0, self.size, n)
        return {k: v[idx] for k, v in self.obs.items()}, self.actions[idx], self.returns[idx]


class SelfImitationPPO(PPO):
    """SB3 PPO plus the self-imitation update (module docstring); Discrete actions only.

    Args:
        sil_coef: weight of L_sil (``PPOConfig.self_imitation``).
        sil_batches: SIL gradient steps after each PPO update, of ``batch_size`` each.
        sil_value_coef: c_v, the value term's weight.
        sil_capacity: transitions the replay keeps.
        sil_min_return: an episode's summed reward needed to keep it.
    """

    def __init__(
        self,
        *args: Any,
        sil_coef: float = 1.0,
        sil_batches: int = 4,
        sil_value_coef: float = 0.01,
        sil_capacity: int = 50_000,
        sil_min_return: float = 1.0,
        **kwargs: Any,
    ) -> None:
        self.sil_coef = float(sil_coef)
        self.sil_batches = int(sil_batches)
        self.sil_value_coef = float(sil_value_coef)
        self.sil_capacity = int(sil_capacity)
        self.sil_min_return = float(sil_min_return)
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        self._replay = EpisodeReplay(self.sil_capacity, self.gamma, self.sil_min_return)
        self._open: list[dict[str, list[Any]]] = [self._new_episode() for _ in range(self.n_envs)]
        self._sil_rng = np.random.default_rng(self.seed)
        self.sil_steps = 0  # self-imitation gradient steps taken (this process)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_replay", "_open", "_sil_rng", "sil_steps"]

    @staticmethod
    def _new_episode() -> dict[str, list[Any]]:
        return {"obs": [], "actions": [], "rewards": []}

    def _harvest(self) -> None:
        """Cut the rollout buffer into episodes (per env, carried across rollouts) and keep
        the good ones. An episode ends where the next step starts a new one."""
        buf = self.rollout_buffer
        obs = buf.observations
        assert isinstance(obs, dict), "self-imitation expects Dict observations"
        actions = buf.actions.reshape(buf.buffer_size, self.n_envs).astype(np.int64)
        for t in range(buf.buffer_size):
            for e in range(self.n_envs):
                ep = self._open[e]
                if buf.episode_starts[t, e] and ep["rewards"]:
                    self._close(e)
                    ep = self._open[e]
                ep["obs"].append(
                    {k: v[t, e].copy() for k, v in obs.items()}
                )  # the buffer is reused
                ep["actions"].append(actions[t, e])
                ep["rewards"].append(buf.rewards[t, e])

    def _close(self, e: int) -> None:
        ep = self._open[e]
        obs = {k: np.stack([o[k] for o in ep["obs"]]) for k in ep["obs"][0]}
        self._replay.add_episode(obs, np.array(ep["actions"]), np.array(ep["rewards"]))
        self._open[e] = self._new_episode()

    def train(self) -> None:
        self._harvest()
        super().train()
        if self.sil_coef <= 0 or self._replay.size < self.batch_size:
            self.logger.record("sil/replay_transitions", self._replay.size)
            return
        self.policy.set_training_mode(True)
        positive, losses = [], []
        for _ in range(self.sil_batches):
            obs_np, act_np, ret_np = self._replay.sample(self.batch_size, self._sil_rng)
            obs = {k: torch.as_tensor(v, device=self.device) for k, v in obs_np.items()}
            actions = torch.as_tensor(act_np, device=self.device)
            returns = torch.as_tensor(ret_np, device=self.device)
            values, log_prob, _ = self.policy.evaluate_actions(obs, actions)
            adv = (returns - values.flatten()).clamp(min=0.0)
            weight = adv.detach() / adv.detach()[adv > 0].mean().clamp(min=1e-8)
            loss = self.sil_coef * (
                -(log_prob * weight).mean() + self.sil_value_coef * 0.5 * (adv**2).mean()
            )
            self.policy.optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            self.sil_steps += 1
            positive.append(float((adv > 0).float().mean()))
            losses.append(float(loss.item()))
        self.logger.record("sil/replay_transitions", self._replay.size)
        self.logger.record("sil/replay_episodes", self._replay.episodes)
        self.logger.record("sil/positive_advantage", float(np.mean(positive)))
        self.logger.record("sil/loss", float(np.mean(losses)))


def sil_kwargs(ppo: PPOConfig) -> dict[str, Any]:
    """:class:`SelfImitationPPO`'s arguments from the config (empty when it is off)."""
    if ppo.self_imitation <= 0:
        return {}
    return {
        "sil_coef": ppo.self_imitation,
        "sil_batches": ppo.sil_batches,
        "sil_value_coef": ppo.sil_value_coef,
        "sil_capacity": ppo.sil_capacity,
        "sil_min_return": ppo.sil_min_return,
    }


def ppo_class(ppo: PPOConfig) -> type[PPO]:
    """The PPO class a config trains and resumes with: self-imitation when it is on."""
    return SelfImitationPPO if ppo.self_imitation > 0 else PPO

"""Evaluation: success rate per intent and domain, over several env seeds (Sec. 4.2).

For each seed (:meth:`EvalConfig.env_seed`), one env per intent runs with that goal intent
fixed until it has completed ``episodes_per_intent`` episodes (:func:`evaluate_per_intent`);
an episode succeeds if ``info["is_success"]`` holds at its last step. The policy acts
deterministically by default. A rate without episodes is ``None`` (JSON ``null``), never NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from rich.progress import Progress
from stable_baselines3.common.vec_env import VecEnv

from difvar.config import EvalConfig, RLConfig
from difvar.representation import RewardModel
from difvar.rl.reward import IntrinsicRewardVecEnv, run_reward_env
from difvar.rl.vec import goal_vec_env, run_env_kwargs

Act = Callable[[dict[str, np.ndarray]], np.ndarray]
Scores = Callable[[dict[str, np.ndarray]], np.ndarray]
"""Policy observations -> action scores ``(n_envs, n_actions)`` whose argmax is the greedy action
(e.g. :func:`ppo_logits`)."""


def ppo_logits(model: Any, obs: dict[str, np.ndarray]) -> np.ndarray:
    """An SB3 PPO model's action logits ``(n, n_actions)`` float32 for a batch of observations;
    their argmax is ``model.predict(obs, deterministic=True)``."""
    tensor, _ = model.policy.obs_to_tensor(obs)
    return model.policy.get_distribution(tensor).distribution.logits.cpu().numpy()


class FailedActionMask:
    """Which actions each env's robot has just tried without effect, since its world last
    changed (``info["action_effect"]`` = -1): greedy decoding never repeats them from the same
    state, so a policy whose best action does nothing takes its next best instead of repeating
    it to the end of the episode. A reset, or an action with an effect, clears an env's mask; a
    mask that would leave no action clears too. The world's ``stay`` action, which never has an
    effect and is chosen for that (holding a grasp pose, keeping a task done), is never
    masked."""

    def __init__(self, n_envs: int, n_actions: int, stay: int | None = None) -> None:
        self.blocked = np.zeros((n_envs, n_actions), bool)
        self.stay = stay

    def choose(self, scores: np.ndarray) -> np.ndarray:
        """The best unmasked action per env ``(n,)`` int64 from scores ``(n, n_actions)``."""
        masked = np.where(self.blocked, -np.inf, np.asarray(scores, dtype=np.float64))
        return masked.argmax(axis=1).astype(np.int64)

    def update(self, actions: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        """After a step: mask an action that did nothing, clear after an effect or a reset."""
        for i, info in enumerate(infos):
            if dones[i] or info.get("action_effect", 0.0) != -1.0:
                self.blocked[i] = False
                continue
            if self.stay is not None and int(actions[i]) == self.stay:
                continue
            self.blocked[i, int(actions[i])] = True
            if self.blocked[i].all():
                self.blocked[i] = False


def run_episodes(
    venv: VecEnv,
    act: Act,
    episodes_per_env: int,
    scores: Scores | None = None,
) -> list[list[bool]]:
    """Step ``venv`` with ``act`` until every env has finished ``episodes_per_env`` episodes;
    with ``scores``, act greedily on them through a :class:`FailedActionMask` instead.

    Returns per env the success flags of its first ``episodes_per_env`` episodes.
    """
    obs = venv.reset()
    results: list[list[bool]] = [[] for _ in range(venv.num_envs)]
    mask = None
    if scores is not None:
        stay = venv.get_attr("stay_action", [0])[0]
        mask = FailedActionMask(venv.num_envs, int(venv.action_space.n), stay)
    while min(len(r) for r in results) < episodes_per_env:
        actions = act(obs) if mask is None else mask.choose(scores(obs))
        obs, _, dones, infos = venv.step(actions)
        if mask is not None:
            mask.update(actions, dones, infos)
        for i in np.flatnonzero(dones):
            if len(results[i]) < episodes_per_env:
                results[i].append(bool(infos[i].get("is_success", False)))
    return results


def evaluate_per_intent(
    cfg: EvalConfig,
    make_venv: Callable[[int], VecEnv],
    act: Act,
    *,
    progress: bool = True,
    what: str = "evaluating",
    scores: Scores | None = None,
) -> dict[str, list[bool]]:
    """Success flags per intent name over ``cfg.seeds`` env seeds.

    Args:
        make_venv: env seed -> a VecEnv of one env per intent (env i has goal intent i) in the
            policy's observation space; closed here.
        act: policy observations -> actions, without gradients.
        scores: policy observations -> action scores, for ``cfg.mask_failed_actions``; a
            method without them cannot be evaluated so (ValueError).
    """
    if cfg.mask_failed_actions and scores is None:
        raise ValueError(f"{what}: this method has no action scores to mask failed actions with")
    per_intent: dict[str, list[bool]] = {}
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(what, total=cfg.seeds)
        for s in range(cfg.seeds):
            venv = make_venv(cfg.env_seed(s))
            names = list(venv.get_attr("intent_names", [0])[0])
            with torch.inference_mode():
                res = run_episodes(
                    venv, act, cfg.episodes_per_intent, scores if cfg.mask_failed_actions else None
                )
            venv.close()
            for i, flags in enumerate(res):
                per_intent.setdefault(names[i], []).extend(flags)
            bar.advance(task)
    return per_intent


def intrinsic_eval_env(
    rl: RLConfig,
    rep: RewardModel,
    n_intents: int,
    cfg: EvalConfig,
    seed: int,
    device: str,
    overrides: dict[str, Any] | None = None,
) -> IntrinsicRewardVecEnv:
    """One env per intent in ``cfg.domain`` with ``cfg.voices``, seeded ``seed``, with the
    run's intrinsic reward: what Dif-VAR's policies (and VAR's) see at test time.

    ``overrides``: further env kwargs, e.g. ``goal_sounds`` (one person's recordings as the
    goal commands)."""
    venv = goal_vec_env(
        rl.env,
        list(range(n_intents)),
        seed,
        run_env_kwargs(rl, cfg.domain, {"voices": cfg.voices, **(overrides or {})}),
    )
    return run_reward_env(venv, rep, rl, device)


def summarize(
    per_intent: dict[str, list[bool]],
    cfg: EvalConfig,
    env: str,
    method: str,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The eval JSON: overall and per-intent success, episode counts, domain, env, method."""
    flat = [s for v in per_intent.values() for s in v]
    return {
        "success_rate": float(np.mean(flat)) if flat else None,
        "per_intent": {k: float(np.mean(v)) if v else None for k, v in per_intent.items()},
        "episodes": len(flat),
        "episodes_per_intent": cfg.episodes_per_intent,
        "seeds": cfg.seeds,
        "domain": cfg.domain,
        "voices": cfg.voices,
        "env": env,
        "method": method,
        "deterministic": cfg.deterministic,
        "mask_failed_actions": cfg.mask_failed_actions,
        **(extra or {}),
    }

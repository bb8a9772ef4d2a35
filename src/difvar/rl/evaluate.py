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

from difvar.config import REVISIT_TOLERANCE, EvalConfig, RLConfig
from difvar.representation import RewardModel
from difvar.rl.policy import IMAGE_FEATURES_KEY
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
        return greedy_choice(scores, self.blocked)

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


#: observation entries that are the camera's view: the image, or Dif-VAR's features h^I of it,
#: and v^I. Not M_t, whose sensors may be noisy (Home's occupancy grid) and whose pose the
#: camera shows, nor the goal or the policy's memory of its actions.
VIEW_KEYS = frozenset({"image", IMAGE_FEATURES_KEY, "v_image"})


def view_parts(obs: dict[str, np.ndarray]) -> list[np.ndarray]:
    """The camera's view in a (policy) observation: its :data:`VIEW_KEYS` entries as ``(n, k)``
    float64 per env, in key order."""
    keys = sorted(k for k in obs if k in VIEW_KEYS)
    if not keys:
        raise ValueError(f"an observation without a view ({sorted(obs)}): nothing to remember")
    return [np.asarray(obs[k], np.float64).reshape(len(obs[k]), -1) for k in keys]


class TriedActionMask:
    """Greedy decoding with a memory of the episode: from a view it has already acted from, the
    robot takes the best action it has not taken from that view yet.

    A greedy policy without memory acts the same whenever it sees the same thing, so once a
    sequence of actions brings it back to a view it has seen, it repeats the sequence to the end
    of the episode (a loop that :class:`FailedActionMask` breaks only when it has length one).
    Here each env remembers the camera's views of its episode with the actions taken from each.
    A view is one seen before when every entry of :func:`view_parts` (the image or its features
    h^I, and v^I) is within ``tolerance`` of the remembered one's, as relative L2 distance; the
    actions tried from it are masked. The world's ``stay`` action is never masked; a view from
    which every other action was tried forgets them (the greedy action again); a reset forgets
    the episode.
    """

    def __init__(
        self,
        n_envs: int,
        n_actions: int,
        stay: int | None = None,
        tolerance: float = REVISIT_TOLERANCE,
    ) -> None:
        self.n_actions = n_actions
        self.tolerance = tolerance
        self.maskable = np.ones(n_actions, bool)
        if stay is not None:
            self.maskable[stay] = False
        # per env: each view part's remembered rows (m, k) with their norms (m,), and per
        # remembered view the actions tried from it
        self._parts: list[list[np.ndarray]] = [[] for _ in range(n_envs)]
        self._norms: list[list[np.ndarray]] = [[] for _ in range(n_envs)]
        self.tried: list[list[np.ndarray]] = [[] for _ in range(n_envs)]
        self._current: list[int] = [-1] * n_envs  # this step's view, an index into tried

    def blocked(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Which actions ``(n, n_actions)`` bool each env has tried from its current view; a
        view not seen before joins the memory."""
        parts = view_parts(obs)
        out = np.zeros((len(self.tried), self.n_actions), bool)
        for i in range(len(self.tried)):
            view = [p[i] for p in parts]
            seen = self._match(i, view)
            if seen < 0:
                self._remember(i, view)
                seen = len(self.tried[i]) - 1
            self._current[i] = seen
            tried = self.tried[i][seen]
            tried &= self.maskable
            if tried[self.maskable].all():
                tried[:] = False
            out[i] = tried
        return out

    def _remember(self, i: int, view: list[np.ndarray]) -> None:
        """Add ``view`` to env ``i``'s memory, with nothing tried from it yet."""
        norms = [np.linalg.norm(x) for x in view]
        if not self.tried[i]:
            self._parts[i] = [x[None] for x in view]
            self._norms[i] = [np.array([n]) for n in norms]
        else:
            self._parts[i] = [np.vstack([p, x]) for p, x in zip(self._parts[i], view, strict=True)]
            self._norms[i] = [np.r_[m, n] for m, n in zip(self._norms[i], norms, strict=True)]
        self.tried[i].append(np.zeros(self.n_actions, bool))

    def _match(self, i: int, view: list[np.ndarray]) -> int:
        """The index of env ``i``'s remembered view closest to ``view`` among those within
        tolerance in every part, or -1."""
        if not self.tried[i]:
            return -1
        close = np.ones(len(self.tried[i]), bool)
        dist = np.zeros(len(self.tried[i]))
        for seen, norms, x in zip(self._parts[i], self._norms[i], view, strict=True):
            d = np.linalg.norm(seen - x, axis=1)
            scale = np.maximum(norms, 1e-12)
            close &= d <= self.tolerance * scale
            dist += d / scale
        hits = np.flatnonzero(close)
        return int(hits[np.argmin(dist[hits])]) if len(hits) else -1

    def update(self, actions: np.ndarray, dones: np.ndarray) -> None:
        """After a step: each action joins its view's tried set; a reset forgets the episode."""
        for i, a in enumerate(np.asarray(actions).reshape(-1)):
            if dones[i]:
                self._parts[i], self._norms[i], self.tried[i] = [], [], []
            elif self._current[i] >= 0:
                self.tried[i][self._current[i]][int(a)] = True
            self._current[i] = -1


def greedy_choice(scores: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """The best action per env ``(n,)`` int64 outside ``blocked`` ``(n, n_actions)`` bool;
    an env whose every action is blocked takes its best one."""
    blocked = blocked & ~blocked.all(axis=1, keepdims=True)
    masked = np.where(blocked, -np.inf, np.asarray(scores, dtype=np.float64))
    return masked.argmax(axis=1).astype(np.int64)


def run_episodes(
    venv: VecEnv,
    act: Act,
    episodes_per_env: int,
    scores: Scores | None = None,
    *,
    mask_failed: bool = True,
    mask_tried: bool = False,
    tolerance: float = REVISIT_TOLERANCE,
) -> list[list[bool]]:
    """Step ``venv`` with ``act`` until every env has finished ``episodes_per_env`` episodes;
    with ``scores``, act greedily on them instead, through a :class:`FailedActionMask`
    (``mask_failed``) and a :class:`TriedActionMask` (``mask_tried``, views within
    ``tolerance``), the actions either blocks masked.

    Returns per env the success flags of its first ``episodes_per_env`` episodes.
    """
    obs = venv.reset()
    results: list[list[bool]] = [[] for _ in range(venv.num_envs)]
    n, n_actions = venv.num_envs, int(venv.action_space.n) if scores is not None else 0
    stay = venv.get_attr("stay_action", [0])[0] if scores is not None else None
    failed = FailedActionMask(n, n_actions, stay) if scores is not None and mask_failed else None
    tried = (
        TriedActionMask(n, n_actions, stay, tolerance)
        if scores is not None and mask_tried
        else None
    )
    while min(len(r) for r in results) < episodes_per_env:
        if scores is None:
            actions = act(obs)
        else:
            blocked = np.zeros((n, n_actions), bool)
            if failed is not None:
                blocked |= failed.blocked
            if tried is not None:
                blocked |= tried.blocked(obs)
            actions = greedy_choice(scores(obs), blocked)
        obs, _, dones, infos = venv.step(actions)
        if failed is not None:
            failed.update(actions, dones, infos)
        if tried is not None:
            tried.update(actions, dones)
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
        scores: policy observations -> action scores, for ``cfg.mask_failed_actions`` and
            ``cfg.mask_tried_actions``; a method without them cannot be evaluated so
            (ValueError).
    """
    masked = cfg.mask_failed_actions or cfg.mask_tried_actions
    if masked and scores is None:
        raise ValueError(f"{what}: this method has no action scores to mask actions with")
    per_intent: dict[str, list[bool]] = {}
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(what, total=cfg.seeds)
        for s in range(cfg.seeds):
            venv = make_venv(cfg.env_seed(s))
            names = list(venv.get_attr("intent_names", [0])[0])
            with torch.inference_mode():
                res = run_episodes(
                    venv,
                    act,
                    cfg.episodes_per_intent,
                    scores if masked else None,
                    mask_failed=cfg.mask_failed_actions,
                    mask_tried=cfg.mask_tried_actions,
                    tolerance=cfg.revisit_tolerance,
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
        "mask_tried_actions": cfg.mask_tried_actions,
        **({"revisit_tolerance": cfg.revisit_tolerance} if cfg.mask_tried_actions else {}),
        **(extra or {}),
    }

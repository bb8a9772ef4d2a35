"""The intrinsic-reward VecEnv wrapper (Sec. 3.2): one batched Dif-VAR pass for all envs.

Per step it computes v^I_t for every env's image and v^S_t for every current sound, in one
forward pass each, and the reward of the run's kind (:data:`difvar.config.REWARD_KINDS`):

* ``"i"``  (Eq. 4): r = v^I_t . v^S_g
* ``"ic"`` (Eq. 5): r = v^I_t . v^S_g + v^S_t . v^S_g
* ``"i+"`` / ``"ic+"``: the same with every cosine term rectified, max(0, .). A trained
  Dif-VAR puts different intents at negative cosines (SupCon drives them towards a simplex,
  cos -1/(M-1)), so under Eq. 4/5 a *wrong* task object costs reward while empty views pay 0.
  Early in training, before the policy can tell the objects apart, "approach any object"
  then has negative value and PPO learns to avoid all of them. Rectifying makes wrong objects
  as neutral as empty views and keeps the right one's reward unchanged (docs/design.md,
  "Reward geometry").

The goal embedding v^S_g is computed once per episode (at reset) and cached. The simulator's
reward is discarded (kept in ``info["task_reward"]`` for logging only).

On the step where an episode ends, the VecEnv has already reset that env, so ``obs`` holds the
next episode's first image and goal. The reward of that final step is computed from the
episode's own final image (``info["terminal_observation"]``) and its own goal (the cached
v^S_g from before the reset) — the authors' code mixed in the next episode's by mistake.
``terminal_observation`` is rewritten in the policy's observation space, so PPO bootstraps
truncated episodes from the right state.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from difvar.audio.features import clip_key, is_silence
from difvar.config import REWARD_KINDS, ImageFeatures, RepTrainConfig, RewardKind, RLConfig
from difvar.representation import RewardModel
from difvar.representation.generalisation import ProxyConfig
from difvar.representation.sound_views import augment_mfcc
from difvar.rl.policy import uses_image_features, uses_raw_image
from difvar.rl.vec import rewrite_terminal_observations

POLICY_KEYS = ("image", "robot")
PAST_ACTIONS_KEY = "past_actions"  # the policy's last k actions, one-hot (action_memory = k)
SOUND_CACHE_SIZE = 50_000  # cached sound embeddings (32 floats each)


class IntrinsicRewardVecEnv(VecEnvWrapper):
    """Adds ``v_image`` (v^I_t) and ``v_goal`` (v^S_g) to observations; reward from the model.

    With ``image_features=True`` the policy's observation carries h^I_t (``h_image``, the
    frozen Dif-VAR image encoder's output from the same forward pass that gives v^I_t) instead
    of the raw image: ``{h_image, robot, v_image, v_goal}``, for the ``features`` policy.
    With ``history = k > 1`` (features only) ``h_image`` and ``v_image`` hold the episode's
    last k views, newest first, ``(k * hidden,)`` and ``(k * d,)``, zeros before its first
    view (:class:`ViewHistory`); the reward is always the current view's. With ``actions =
    k > 0`` the observation also holds ``past_actions`` ``(k * A,)``: the episode's last k
    actions one-hot, newest first, zeros before its first step (:class:`ActionHistory`).

    Args:
        venv: a VecEnv of :class:`difvar.envs.CommandEnv` (Dict observations with ``image``,
            ``robot``, ``goal_sound``; infos with ``current_sound``).
        model: the frozen representation.
        reward: ``"i"`` (Eq. 4), ``"ic"`` (Eq. 5), or their rectified forms ``"i+"``, ``"ic+"``.
        device: torch device for the forward passes.
        image_features: replace ``image`` by ``h_image`` in the policy's observation.
        features: what ``h_image`` holds of the image encoder: ``"hidden"`` (h^I) or
            ``"map"`` (its last convolution map; ``PPOConfig.image_features``).
        history: views in ``h_image`` and ``v_image`` (``PPOConfig.frame_stack``).
        keep_image: with ``image_features``, keep the raw ``image`` beside ``h_image`` (the
            ``features-keypoints`` policy, which reads both).
        actions: past actions in ``past_actions`` (``PPOConfig.action_memory``; 0 = none).
        goal_augment: share of episodes whose ``v_goal`` the policy gets from a random
            augmented view of the goal clip (:func:`difvar.representation.sound_views.
            augment_mfcc`, the view of Dif-VAR's ``sound_augment``; ``RLConfig.goal_augment``,
            training only); the reward keeps the clip's own v^S_g. Needs a Dif-VAR model.
        seed: seed of those draws and views.
    """

    def __init__(
        self,
        venv: VecEnv,
        model: RewardModel,
        reward: RewardKind = "ic",
        device: str = "cpu",
        image_features: bool = False,
        features: ImageFeatures = "hidden",
        history: int = 1,
        keep_image: bool = False,
        actions: int = 0,
        goal_augment: float = 0.0,
        seed: int = 0,
    ) -> None:
        if not 0.0 <= goal_augment <= 1.0:
            raise ValueError(f"goal_augment is a share of episodes, in [0, 1], got {goal_augment}")
        if goal_augment > 0 and not hasattr(model, "f_sound"):
            raise ValueError(
                f"goal_augment needs Dif-VAR's sound encoder statistics; {type(model).__name__} "
                "has none"
            )
        if features != "hidden" and not image_features:
            raise ValueError(
                f"features={features!r} chooses what h_image holds; it needs image_features=True "
                "(the 'features' policy extractor)"
            )
        if keep_image and not image_features:
            raise ValueError(
                "keep_image keeps the raw image beside h_image; it needs image_features"
            )
        if history > 1 and not image_features:
            raise ValueError(
                f"a history of {history} views needs the 'features' policy extractor (it "
                "stacks Dif-VAR's image features, not raw images)"
            )
        if reward not in REWARD_KINDS:
            raise ValueError(
                f"reward must be one of {tuple(REWARD_KINDS)} ('i' = Eq. 4, 'ic' = Eq. 5, "
                f"'+' = rectified), got {reward!r}"
            )
        space = venv.observation_space
        if not isinstance(space, gym.spaces.Dict) or not {"image", "robot", "goal_sound"} <= set(
            space.spaces
        ):
            raise ValueError(
                "IntrinsicRewardVecEnv needs Dict observations with image, robot and goal_sound"
            )
        d = int(model.embed_dim)
        if image_features and not hasattr(model, "embed_images_with_features"):
            raise ValueError(
                f"{type(model).__name__} gives no image features; use an image policy extractor"
            )
        self.image_features = image_features
        self.features: ImageFeatures = features
        hidden = (
            int(model.image_features_dim(features))  # type: ignore[attr-defined]
            if image_features
            else 0
        )
        first = (
            {"h_image": gym.spaces.Box(0.0, np.inf, (history * hidden,), np.float32)}
            if image_features
            else {"image": space["image"]}
        )
        self.keep_image = keep_image
        if keep_image:
            first["image"] = space["image"]
        if actions and not isinstance(venv.action_space, gym.spaces.Discrete):
            raise ValueError(f"a memory of {actions} actions needs a discrete action space")
        n_actions = int(venv.action_space.n) if actions else 0  # type: ignore[attr-defined]
        memory = (
            {PAST_ACTIONS_KEY: gym.spaces.Box(0.0, 1.0, (actions * n_actions,), np.float32)}
            if actions
            else {}
        )
        obs_space = gym.spaces.Dict(
            {
                **first,
                "robot": space["robot"],
                "v_image": gym.spaces.Box(-1.0, 1.0, (history * d,), np.float32),
                "v_goal": gym.spaces.Box(-1.0, 1.0, (d,), np.float32),
                **memory,
            }
        )
        super().__init__(venv, observation_space=obs_space)
        self.model = model
        self.reward_kind = reward
        self._current_sound = REWARD_KINDS[reward].current_sound
        self._rectify = REWARD_KINDS[reward].rectified
        self.device = device
        self._goal_v = np.zeros((self.num_envs, d), np.float32)  # the reward's v^S_g
        self._goal_obs = np.zeros((self.num_envs, d), np.float32)  # the policy's v^S_g
        self.goal_augment = float(goal_augment)
        self._gen = torch.Generator().manual_seed(seed)
        if goal_augment > 0:  # the view of Dif-VAR's sound_augment, in its MFCC statistics
            f_sound = model.f_sound  # type: ignore[attr-defined]
            train = RepTrainConfig()
            self._goal_view = ProxyConfig(
                vtlp=train.sound_vtlp, band_limit_p=train.sound_band_limit_p
            )
            self._mfcc_stats = (f_sound.mfcc_mean.detach().cpu(), f_sound.mfcc_std.detach().cpu())
        self._sound_shape = space["goal_sound"].shape
        self._sound_cache: dict[bytes, np.ndarray] = {}
        self._views = ViewHistory(self.num_envs, history, hidden, d)
        self._actions = ActionHistory(self.num_envs, actions, n_actions)

    # ------------------------------------------------------------------ model calls
    def _embed_images(self, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(K, 3, n, n)`` uint8 -> (v^I ``(K, d)``, h^I ``(K, hidden)``; ``(K, 0)`` when the
        policy reads the raw image)."""
        x = torch.as_tensor(images, device=self.device)
        with torch.inference_mode():
            if self.image_features:
                h, v = self.model.embed_images_with_features(  # type: ignore[attr-defined]
                    x, self.features
                )
                return v.cpu().numpy(), h.cpu().numpy()
            return self.model.embed_images(x).cpu().numpy(), np.zeros((len(x), 0), np.float32)

    def _embed_sounds(self, sounds: np.ndarray) -> np.ndarray:
        """v^S for ``(K, l, m)`` MFCC; silence maps to 0 without a forward pass.

        Envs draw their sounds from a finite bank, so embeddings are cached by the MFCC's bytes
        (bounded cache); only unseen clips go through the network, in one batch.
        """
        out = np.zeros((len(sounds), self._goal_v.shape[1]), np.float32)
        todo, keys = [], []
        silent = is_silence(sounds)
        for i, s in enumerate(sounds):
            if silent[i]:
                continue
            key = clip_key(s)
            hit = self._sound_cache.get(key)
            if hit is None:
                todo.append(i)
                keys.append(key)
            else:
                out[i] = hit
        if todo:
            with torch.inference_mode():
                v = (
                    self.model.embed_sounds(torch.as_tensor(sounds[todo], device=self.device))
                    .cpu()
                    .numpy()
                )
            out[todo] = v
            if len(self._sound_cache) + len(todo) > SOUND_CACHE_SIZE:
                self._sound_cache.clear()
            self._sound_cache.update(zip(keys, v, strict=False))
        return out

    def _goals_heard(self, sounds: np.ndarray, v_clean: np.ndarray) -> np.ndarray:
        """The policy's v^S_g ``(K, d)`` for new goals' MFCC ``(K, l, m)``: ``v_clean``, with a
        ``goal_augment`` share of them embedded from a random augmented view instead."""
        out = v_clean.copy()
        if self.goal_augment <= 0 or not len(sounds):
            return out
        pick = (torch.rand(len(sounds), generator=self._gen) < self.goal_augment).numpy()
        pick &= ~is_silence(sounds)
        if not pick.any():
            return out
        mean, std = self._mfcc_stats
        x = augment_mfcc(
            torch.as_tensor(sounds[pick]).float(), mean, std, self._gen, self._goal_view
        )
        with torch.inference_mode():
            out[pick] = self.model.embed_sounds(x.to(self.device)).cpu().numpy()
        return out

    def _term(self, cos: np.ndarray) -> np.ndarray:
        """One cosine term of the reward, rectified for the ``+`` variants."""
        return np.maximum(cos, 0.0) if self._rectify else cos

    def _policy_obs(
        self,
        image: np.ndarray,
        h_image: np.ndarray,
        robot: np.ndarray,
        v_image: np.ndarray,
        v_goal: np.ndarray,
        past_actions: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """The policy's observation: raw image or its features h^I, then M, v^I, v^S_g
        (``h_image`` and ``v_image``: the view history's, flattened; one view when k = 1)
        and, with an action memory (k > 0), the past actions."""
        first = {"h_image": h_image} if self.image_features else {"image": image}
        if self.keep_image:
            first["image"] = image
        memory = {PAST_ACTIONS_KEY: past_actions} if self._actions.k else {}
        return {**first, "robot": robot, "v_image": v_image, "v_goal": v_goal.copy(), **memory}

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> dict[str, np.ndarray]:  # type: ignore[override]
        obs = self.venv.reset()
        assert isinstance(obs, dict)
        self._goal_v = self._embed_sounds(obs["goal_sound"])
        self._goal_obs = self._goals_heard(obs["goal_sound"], self._goal_v)
        v_image, h_image = self._embed_images(obs["image"])
        self._views.clear(np.arange(self.num_envs))
        h_image, v_image = self._views.push(h_image, v_image)
        self._actions.clear(np.arange(self.num_envs))
        return self._policy_obs(
            obs["image"], h_image, obs["robot"], v_image, self._goal_obs, self._actions.one_hot()
        )

    def step_async(self, actions: np.ndarray) -> None:
        self._actions.push(np.asarray(actions).reshape(self.num_envs))
        self.venv.step_async(actions)

    def step_wait(
        self,
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict[str, Any]]]:  # type: ignore[override]
        obs, task_reward, dones, infos = self.venv.step_wait()
        assert isinstance(obs, dict)
        done_idx = np.flatnonzero(dones)
        # Images and current sounds of the step just taken (the final ones for ended episodes).
        step_images = obs["image"].copy()
        for i in done_idx:
            step_images[i] = infos[i]["terminal_observation"]["image"]
        images = np.concatenate([step_images, obs["image"][done_idx]])
        v_images, h_images = self._embed_images(images)
        v_step, v_new = v_images[: self.num_envs], v_images[self.num_envs :]
        sounds = [obs["goal_sound"][done_idx]]
        if self._current_sound:
            sounds.insert(0, np.stack([info["current_sound"] for info in infos]))
        v_sounds = self._embed_sounds(np.concatenate(sounds))
        reward = self._term(np.sum(v_step * self._goal_v, axis=1))
        if self._current_sound:
            reward = reward + self._term(np.sum(v_sounds[: self.num_envs] * self._goal_v, axis=1))
            v_goal_new = v_sounds[self.num_envs :]
        else:
            v_goal_new = v_sounds
        # the policy's view of the step: the episode's last k views, the current one first
        h_obs, v_obs = self._views.push(h_images[: self.num_envs], v_step)
        acts = self._actions.one_hot()  # the step's action included
        rewrite_terminal_observations(
            infos,
            done_idx,
            lambda i, term: self._policy_obs(
                term["image"],
                h_obs[i].copy(),
                term["robot"],
                v_obs[i].copy(),
                self._goal_obs[i],
                acts[i].copy(),
            ),
        )
        if len(done_idx):  # the new episodes' first views (they remember nothing) and goals
            self._views.clear(done_idx)
            self._actions.clear(done_idx)
            acts[done_idx] = 0.0  # they have taken no action yet
            h_new, v_first = self._views.push(h_images[self.num_envs :], v_new, only=done_idx)
            h_obs[done_idx], v_obs[done_idx] = h_new, v_first
            self._goal_v[done_idx] = v_goal_new
            self._goal_obs[done_idx] = self._goals_heard(obs["goal_sound"][done_idx], v_goal_new)
        for i, info in enumerate(infos):
            info["task_reward"] = float(task_reward[i])
            info["intrinsic_reward"] = float(reward[i])
        policy_obs = self._policy_obs(
            obs["image"], h_obs, obs["robot"], v_obs, self._goal_obs, acts
        )
        return policy_obs, reward.astype(np.float32), dones, infos


def run_reward_env(
    venv: VecEnv, model: RewardModel, rl: RLConfig, device: str = "cpu", training: bool = False
) -> IntrinsicRewardVecEnv:
    """``venv`` wrapped as run ``rl`` trains and tests its policy: the run's reward kind, h^I
    for a ``features`` policy, the views it remembers (``rl.ppo.frame_stack``) and its past
    actions (``rl.ppo.action_memory``); with ``training``, its commands heard augmented
    (``rl.goal_augment``)."""
    return IntrinsicRewardVecEnv(
        venv,
        model,
        rl.reward,
        device,
        image_features=uses_image_features(rl.ppo.extractor),
        features=rl.ppo.image_features,
        history=rl.ppo.frame_stack,
        keep_image=uses_image_features(rl.ppo.extractor) and uses_raw_image(rl.ppo.extractor),
        actions=rl.ppo.action_memory,
        goal_augment=rl.goal_augment if training else 0.0,
        seed=rl.seed,
    )


class ViewHistory:
    """The last ``k`` views of each of ``n`` episodes as Dif-VAR features, newest first.

    Holds h^I ``(n, k, hidden)`` and v^I ``(n, k, d)`` float32, zeros where an episode has
    had fewer than k views. :meth:`push` adds a view and returns the flattened histories
    ``(n, k * hidden)`` and ``(n, k * d)``: the ``features`` policy's ``h_image`` and
    ``v_image`` with ``PPOConfig.frame_stack = k``. The serving robot keeps one per goal.
    """

    def __init__(self, n: int, k: int, hidden: int, d: int) -> None:
        self.k = k
        self.h = np.zeros((n, k, hidden), np.float32)
        self.v = np.zeros((n, k, d), np.float32)

    def clear(self, idx: np.ndarray) -> None:
        """Forget the views of episodes ``idx`` (a new episode starts there)."""
        self.h[idx] = 0.0
        self.v[idx] = 0.0

    def push(
        self, h: np.ndarray, v: np.ndarray, only: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Add the newest view ``h (m, hidden)``, ``v (m, d)`` of every episode (or of the
        episodes ``only``, m of them) and return those episodes' flattened histories."""
        idx = np.arange(len(self.h)) if only is None else np.asarray(only)
        self.h[idx] = np.concatenate([h[:, None], self.h[idx, :-1]], axis=1)
        self.v[idx] = np.concatenate([v[:, None], self.v[idx, :-1]], axis=1)
        return self.h[idx].reshape(len(idx), -1).copy(), self.v[idx].reshape(len(idx), -1).copy()


class ActionHistory:
    """The last ``k`` actions of each of ``n`` episodes, newest first, for a policy with a
    memory of actions (``PPOConfig.action_memory = k``).

    Holds action ids ``(n, k)`` int64, -1 where an episode has taken fewer than k actions.
    :meth:`one_hot` gives the policy's ``past_actions`` ``(n, k * n_actions)`` float32 (a row
    of zeros for each missing action; ``(n, 0)`` for k = 0, a policy without the memory). The
    serving robot keeps one per goal.
    """

    def __init__(self, n: int, k: int, n_actions: int) -> None:
        self.k = k
        self.n_actions = n_actions
        self.ids = np.full((n, k), -1, np.int64)

    def clear(self, idx: np.ndarray) -> None:
        """Forget the actions of episodes ``idx`` (a new episode starts there)."""
        self.ids[idx] = -1

    def push(self, actions: np.ndarray) -> None:
        """Add every episode's newest action, ``(n,)`` ints in ``[0, n_actions)`` (nothing is
        kept when k = 0)."""
        if self.k:
            self.ids = np.concatenate(
                [np.asarray(actions, np.int64)[:, None], self.ids[:, :-1]], axis=1
            )

    def one_hot(self) -> np.ndarray:
        """``(n, k * n_actions)`` float32: each remembered action one-hot, newest first."""
        n, k = self.ids.shape
        out = np.zeros((n, k, self.n_actions), np.float32)
        rows, slots = np.nonzero(self.ids >= 0)
        out[rows, slots, self.ids[rows, slots]] = 1.0
        return out.reshape(n, k * self.n_actions)

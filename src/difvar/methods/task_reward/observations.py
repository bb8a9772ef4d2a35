"""What the task-reward baselines' policies observe, and the labels their auxiliary losses use.

:class:`TaskObsVecEnv` turns a VecEnv of :class:`difvar.envs.CommandEnv` into the policy's
observations (``image``, ``robot`` and ``goal_sound`` or ``goal_intent``) and adds the supervision of the
auxiliary losses as two extra keys, ``label_view`` (intent of the current view, ``M`` = empty)
and ``label_goal`` (intent of the goal command); ``-1`` = unknown (not trained on). They ride in
the observation so SB3's rollout buffer stores them with the step they belong to; the policy's
features never read them (the policy cannot see its labels), and at test time they are all
``-1``. :class:`ClipIntents` is how an intent is known from a goal's MFCC: the simulator's goal
bank (Oracle, the labels) or ANR's transcribed and classified clips.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from difvar.audio.features import clip_key
from difvar.rl.vec import rewrite_terminal_observations

LABEL_PREFIX = "label_"
UNKNOWN = -1

IntentFn = Callable[[np.ndarray], np.ndarray]


class ClipIntents:
    """Goal MFCC -> intent id, for the clips of a finite bank (looked up by :func:`clip_key`).

    Args:
        features: ``(N, l, m)`` MFCC of the clips; intents: ``(N,)`` the intent id of each (the
            truth of the env's goal bank, or what ASR + NLU made of the clip).
        missing: the error message for an MFCC that is not one of the clips.
    """

    def __init__(
        self,
        features: np.ndarray,
        intents: np.ndarray,
        missing: str = "goal MFCC not in the env's goal bank: the labeler must be built from "
        "the same sound set, domain and goal_sounds as the env",
    ) -> None:
        self._table = {clip_key(f): int(y) for f, y in zip(features, intents, strict=True)}
        self._missing = missing

    def __call__(self, sounds: np.ndarray) -> np.ndarray:
        """``(K, l, m)`` MFCC -> ``(K,)`` intent ids; ``KeyError`` for an unknown clip."""
        out = np.empty(len(sounds), np.int64)
        for i, s in enumerate(sounds):
            y = self._table.get(clip_key(s))
            if y is None:
                raise KeyError(self._missing)
            out[i] = y
        return out


class TaskObsVecEnv(VecEnvWrapper):
    """Policy observations for task-reward baselines; the env's reward is kept as it is.

    Args:
        venv: VecEnv of CommandEnvs (``image``, ``robot``, ``goal_sound``; infos with
            ``view_intent``).
        n_intents: M.
        goal_labeler: goal MFCC -> true intent (for ``label_goal``).
        sound: include the goal MFCC as ``goal_sound`` (E2E).
        intent_fn: goal MFCC ``(K, l, m)`` -> intent ids ``(K,)`` shown to the policy as a
            one-hot ``goal_intent`` (Oracle: the truth, ANR: ASR + NLU); ``None``: no such key.
        with_labels: fill ``label_*`` (training); ``False``: all ``-1`` (testing).

    The label of the first observation of an auto-reset episode is unknown (-1): a VecEnv
    does not return reset infos from ``step``, and nothing is guessed.
    """

    def __init__(
        self,
        venv: VecEnv,
        n_intents: int,
        goal_labeler: ClipIntents,
        *,
        sound: bool = False,
        intent_fn: IntentFn | None = None,
        with_labels: bool = True,
    ) -> None:
        space = venv.observation_space
        if not isinstance(space, gym.spaces.Dict) or not {"image", "robot", "goal_sound"} <= set(
            space.spaces
        ):
            raise ValueError(
                "TaskObsVecEnv needs Dict observations with image, robot and goal_sound"
            )
        m = int(n_intents)
        spaces: dict[str, gym.spaces.Space] = {"image": space["image"], "robot": space["robot"]}
        if sound:
            spaces["goal_sound"] = space["goal_sound"]
        if intent_fn is not None:
            spaces["goal_intent"] = gym.spaces.Box(0.0, 1.0, (m,), np.float32)
        spaces[LABEL_PREFIX + "view"] = gym.spaces.Box(UNKNOWN, m, (1,), np.float32)
        spaces[LABEL_PREFIX + "goal"] = gym.spaces.Box(UNKNOWN, m, (1,), np.float32)
        super().__init__(venv, observation_space=gym.spaces.Dict(spaces))
        self.n_intents = m
        self.goal_labeler = goal_labeler
        self.sound = sound
        self.intent_fn = intent_fn
        self.with_labels = with_labels
        n = self.num_envs
        self._intent = np.zeros((n, m), np.float32)
        self._goal = np.full(n, UNKNOWN, np.int64)

    def _episode_start(self, idx: np.ndarray, sounds: np.ndarray) -> None:
        """Cache the goal label and the intent shown to the policy for new episodes."""
        if not len(idx):
            return
        if self.with_labels:
            self._goal[idx] = self.goal_labeler(sounds)
        if self.intent_fn is not None:
            ids = np.asarray(self.intent_fn(sounds), np.int64)
            self._intent[idx] = np.eye(self.n_intents, dtype=np.float32)[ids]

    def _obs(
        self,
        image: np.ndarray,
        robot: np.ndarray,
        sound: np.ndarray,
        view: np.ndarray,
        goal: np.ndarray,
        intent: np.ndarray,
    ) -> dict[str, np.ndarray]:
        out = {"image": image, "robot": robot}
        if self.sound:
            out["goal_sound"] = sound
        if self.intent_fn is not None:
            out["goal_intent"] = intent.copy()
        known = self.with_labels
        out[LABEL_PREFIX + "view"] = (view if known else np.full_like(view, UNKNOWN)).astype(
            np.float32
        )[:, None]
        out[LABEL_PREFIX + "goal"] = (goal if known else np.full_like(goal, UNKNOWN)).astype(
            np.float32
        )[:, None]
        return out

    def reset(self) -> dict[str, np.ndarray]:  # type: ignore[override]
        obs = self.venv.reset()
        assert isinstance(obs, dict)
        infos = getattr(self.venv, "reset_infos", None) or [{} for _ in range(self.num_envs)]
        view = np.array([int(i.get("view_intent", UNKNOWN)) for i in infos], np.int64)
        self._episode_start(np.arange(self.num_envs), obs["goal_sound"])
        return self._obs(
            obs["image"], obs["robot"], obs["goal_sound"], view, self._goal, self._intent
        )

    def step_wait(
        self,
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict[str, Any]]]:  # type: ignore[override]
        obs, reward, dones, infos = self.venv.step_wait()
        assert isinstance(obs, dict)
        view = np.array([int(info["view_intent"]) for info in infos], np.int64)
        done_idx = np.flatnonzero(dones)

        def final(i: int, term: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
            one = self._obs(
                term["image"][None],
                term["robot"][None],
                term["goal_sound"][None],
                view[i : i + 1],
                self._goal[i : i + 1],
                self._intent[i : i + 1],
            )
            return {k: v[0] for k, v in one.items()}

        rewrite_terminal_observations(infos, done_idx, final)
        view[done_idx] = UNKNOWN
        self._episode_start(done_idx, obs["goal_sound"][done_idx])
        policy_obs = self._obs(
            obs["image"], obs["robot"], obs["goal_sound"], view, self._goal, self._intent
        )
        return policy_obs, reward, dones, infos

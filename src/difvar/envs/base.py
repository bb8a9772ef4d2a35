"""Shared machinery of the command-following worlds: goal sounds, sound triggers, camera.

Every env follows one convention (Gymnasium 1.x):

* observation ``Dict``: ``image`` ``(3, H, W)`` uint8 (camera), ``robot`` ``(k,)`` float32
  (robot state M_t), ``goal_sound`` ``(l, m)`` float32 (the goal command's MFCC S_g, fixed per
  episode);
* ``info``: ``view_intent`` (intent id of the current view, ``M`` = empty), ``goal`` (the goal
  intent id), ``current_sound`` (the current sound S_t, zeros when none), ``is_success`` (bool),
  ``t`` (steps taken); ``reset(options={"goal": i})`` fixes the episode's goal intent;
* the env's reward is the hand-tuned task reward (used only by the E2E and Oracle baselines);
  Dif-VAR replaces it with its intrinsic reward and never reads it.
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from difvar.audio.bank import SoundBank
from difvar.audio.corpora import corpus_dir
from difvar.audio.words import check_word_lm
from difvar.envs.bullet import DirectClient, p

DOMAINS = ("original", "unseen")
VOICES = ("train", "unseen")


def default_voices(domain: str) -> str:
    """The voices a domain uses unless told otherwise: training speakers in the original place,
    unseen speakers in the unseen one (the paper's Table 3 setting)."""
    return "train" if domain == "original" else "unseen"


MFCC_BOUND = 1e4  # |MFCC| of audio in [-1, 1] stays far below this


@functools.lru_cache(maxsize=16)
def _cached_bank(
    root: str, split: str, intents: tuple[str, ...] | None, word_bins: int, word_lm: str
) -> SoundBank:
    names = list(intents) if intents else None
    return SoundBank(root, split, names, word_bins=word_bins, word_lm=word_lm)


def load_bank(
    sounds: str,
    domain: str,
    sounds_dir: str | Path | None = None,
    intents: list[str] | None = None,
    voices: str | None = None,
    word_bins: int = 0,
    word_lm: str = "general",
) -> SoundBank:
    """The goal/trigger sounds: the ``voices`` split (``train`` or ``unseen`` speakers).

    ``voices=None`` takes the domain's own (:func:`default_voices`); ``word_bins`` > 0 adds the
    hybrid front end's word columns, heard with language model ``word_lm``
    (:class:`SoundBank`). Banks are cached per process (env
    workers share one copy per corpus and split).
    """
    if domain not in DOMAINS:
        raise ValueError(f"domain must be one of {DOMAINS}, got {domain!r}")
    check_word_lm(word_lm)
    voices = voices or default_voices(domain)
    if voices not in VOICES:
        raise ValueError(f"voices must be one of {VOICES}, got {voices!r}")
    root = Path(sounds_dir) if sounds_dir is not None else corpus_dir(sounds)
    if not (root / "manifest.csv").is_file():
        raise FileNotFoundError(
            f"{root}: sound set {sounds!r} not built; run `difvar sounds build {sounds}`"
        )
    return _cached_bank(
        str(root.resolve()), voices, tuple(intents) if intents else None, int(word_bins), word_lm
    )


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: position, target, up vector, vertical field of view (deg)."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 50.0
    near: float = 0.05
    far: float = 5.0

    def matrices(self, width: int, height: int) -> tuple[list[float], list[float]]:
        view = p.computeViewMatrix(self.eye, self.target, self.up)
        proj = p.computeProjectionMatrixFOV(self.fov, width / height, self.near, self.far)
        return list(view), list(proj)

    def band(self, views: int) -> Camera:
        """The same camera with its vertical field narrowed so that a strip ``views`` times as
        wide as it is high shows the middle band of this camera's square view (the same
        horizontal field): one of ``views`` views stacked in one image."""
        half = math.atan(math.tan(math.radians(self.fov) / 2) / views)
        return dataclasses.replace(self, fov=math.degrees(2 * half))

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates ``(n, 2)`` (u right, v down) of world points ``(n, 3)``."""
        view, proj = self.matrices(width, height)
        v = np.asarray(view, dtype=np.float64).reshape(4, 4).T
        pr = np.asarray(proj, dtype=np.float64).reshape(4, 4).T
        hom = np.c_[points, np.ones(len(points))] @ (pr @ v).T
        ndc = hom[:, :3] / hom[:, 3:4]
        u = (ndc[:, 0] + 1) / 2 * width
        vv = (1 - ndc[:, 1]) / 2 * height
        return np.c_[u, vv]


def strip_heights(size: int, views: int) -> list[int]:
    """Rows of a ``size`` x ``size`` image given to each of ``views`` camera views stacked top
    to bottom (the first takes what does not divide evenly); one view fills the image."""
    if not 1 <= views <= size:
        raise ValueError(f"an image of {size} rows holds 1 to {size} views, not {views}")
    heights = [size // views] * views
    heights[0] += size - sum(heights)
    return heights


class CommandEnv(gym.Env[dict[str, np.ndarray], Any], abc.ABC):
    """Base class: a PyBullet scene, a goal sound per episode, a sound for the current view.

    Subclasses define :attr:`intent_names`, ``_build_scene``, ``_reset_scene``, ``_apply_action``,
    ``_view_intent``, ``_robot_state``, ``effect_state``, ``_task_reward`` and ``_is_success``.

    Args:
        sounds: corpus name (``difvar sounds build NAME``) whose intents map onto the env's.
        domain: the place: ``original`` (the training visuals) or ``unseen`` (the new place).
        voices: who speaks the goal commands and current sounds: ``train`` or ``unseen``
            speakers; ``None`` = the domain's own (:func:`default_voices`). Table 1 evaluates
            ``domain="original", voices="unseen"``; Table 3 ``domain="unseen"``.
        image_size: camera resolution ``H = W`` in pixels.
        episode_length: steps per episode ``T`` (truncation).
        goal_intent: fix the goal intent of every episode (evaluation per intent); ``None`` = random.
        sounds_dir: corpus folder, if not the default ``data/sounds/<sounds>``.
        sound_intents: corpus intent names in env intent order (default: corpus order).
        word_bins: the hybrid sound front end: every sound (goal, current) carries the ASR's
            word vector of this many bins after its MFCC (:mod:`difvar.audio.words`); it needs
            a Dif-VAR trained on such sounds. 0 = MFCC only (the paper).
        word_lm: the recogniser's language model for those words (``general``, or
            ``commands``: the sound set's training texts; :mod:`difvar.audio.asr`).
        goal_sounds: ``(mfcc (K, l, m), intent ids (K,))`` to draw goal commands from instead of
            the corpus (Alg. 1: RL fine-tuning with the user's own recordings). Current sounds
            S_t still come from the corpus.
        action_feedback: ``robot`` (M_t) ends with one more value, whether the last action did
            anything (:attr:`last_action_effect`: +1 it changed the world, -1 it changed nothing,
            e.g. a move into a wall or closing closed fingers; 0 at an episode's start), as
            iTHOR's ``lastActionSuccess`` or a robot's own encoders report it. Without it, a
            greedy policy whose action has no effect sees the same state again and repeats the
            action to the end of the episode (docs/worlds.md). Every step's
            ``info["action_effect"]`` reports :attr:`last_action_effect` with or without this
            option (what the robot knows of its own action; evaluation's failed-action mask
            reads it).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    intent_names: tuple[str, ...] = ()
    robot_dim: int = 2
    #: the action that means "do nothing" (its effect is always none), if the world has one
    stay_action: int | None = None

    def __init__(
        self,
        sounds: str = "wordset",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 30,
        goal_intent: int | None = None,
        sounds_dir: str | Path | None = None,
        sound_intents: list[str] | None = None,
        render_mode: str | None = "rgb_array",
        render_size: int = 256,
        goal_sounds: tuple[np.ndarray, np.ndarray] | None = None,
        voices: str | None = None,
        word_bins: int = 0,
        word_lm: str = "general",
        action_feedback: bool = False,
    ) -> None:
        super().__init__()
        self.action_feedback = bool(action_feedback)
        self.last_action_effect = 0.0
        if self.action_feedback:
            self.robot_dim = self.robot_dim + 1
        if domain not in DOMAINS:
            raise ValueError(f"domain must be one of {DOMAINS}, got {domain!r}")
        self.domain = domain
        self.voices = voices or default_voices(domain)
        self.image_size = int(image_size)
        self.episode_length = int(episode_length)
        self.render_mode = render_mode
        self.render_size = render_size
        self.bank = load_bank(
            sounds, domain, sounds_dir, sound_intents, self.voices, word_bins, word_lm
        )
        self.sounds = sounds
        if self.bank.n_intents < self.n_intents:
            raise ValueError(
                f"sound set {sounds!r} has {self.bank.n_intents} intents "
                f"({self.bank.intents}); {type(self).__name__} needs {self.n_intents}"
            )
        if goal_intent is not None and not 0 <= goal_intent < self.n_intents:
            raise ValueError(f"goal_intent must be in [0, {self.n_intents}), got {goal_intent}")
        self.goal_intent = goal_intent
        self.goal_weights: np.ndarray | None = None
        self.goal_bank = (
            self.bank
            if goal_sounds is None
            else SoundBank.from_arrays(
                goal_sounds[0], goal_sounds[1], self.bank.intents[: self.n_intents]
            )
        )
        n_frames, n_mfcc = self.bank.shape
        self.observation_space = gym.spaces.Dict(
            {
                "image": gym.spaces.Box(0, 255, (3, self.image_size, self.image_size), np.uint8),
                "robot": gym.spaces.Box(-1.0, 1.0, (self.robot_dim,), np.float32),
                "goal_sound": gym.spaces.Box(
                    -MFCC_BOUND, MFCC_BOUND, (n_frames, n_mfcc), np.float32
                ),
            }
        )
        self._silence = self.bank.silence()
        self.client = DirectClient()
        self._build_scene()
        self._t = 0
        self._goal = 0
        self._goal_sound = self._silence

    # ----------------------------------------------------------------- properties
    @property
    def n_intents(self) -> int:
        """M, the number of (non-empty) intents; intent id ``M`` is the empty intent."""
        return len(self.intent_names)

    @property
    def empty_intent(self) -> int:
        """The intent id of a view that shows no intent (``M``)."""
        return self.n_intents

    @property
    def goal(self) -> int:
        """The episode's goal intent id (drawn or given at reset)."""
        return self._goal

    @property
    def goal_sound(self) -> np.ndarray:
        """The episode's goal command S_g: MFCC ``(l, m)`` float32 (a copy)."""
        return self._goal_sound.copy()

    @property
    def view_camera(self) -> Camera:
        """The camera of the current view (a moving agent or domain randomisation changes it)."""
        return self._current_camera()

    @property
    def view_cameras(self) -> list[Camera]:
        """The cameras whose views make the image, top to bottom (one unless a world's option
        stacks several, :func:`strip_heights`)."""
        return self._view_cameras()

    def view_intent(self) -> int:
        """The intent the current view shows (:attr:`empty_intent` when none); it decides the
        current sound S_t."""
        return self._view_intent()

    # ----------------------------------------------------------------- subclass API
    camera: Camera

    @abc.abstractmethod
    def _build_scene(self) -> None:
        """Subclass hook."""

    @abc.abstractmethod
    def _reset_scene(self, rng: np.random.Generator) -> None:
        """Subclass hook."""

    @abc.abstractmethod
    def _apply_action(self, action: Any) -> None:
        """Subclass hook."""

    @abc.abstractmethod
    def _view_intent(self) -> int:
        """Subclass hook."""

    @abc.abstractmethod
    def _robot_state(self) -> np.ndarray:
        """Subclass hook."""

    @abc.abstractmethod
    def _task_reward(self) -> float:
        """Subclass hook."""

    @abc.abstractmethod
    def _is_success(self) -> bool:
        """Subclass hook."""

    def robot_state(self) -> np.ndarray:
        """M_t, ``(robot_dim,)`` float32 in [-1, 1]: the env's robot state, then (with
        ``action_feedback``) :attr:`last_action_effect`."""
        state = self._robot_state()
        if self.action_feedback:
            state = np.r_[state, self.last_action_effect]
        return state.astype(np.float32)

    @abc.abstractmethod
    def effect_state(self) -> np.ndarray:
        """What an action can change, as numbers: an action whose snapshot before and after
        are equal did nothing (:attr:`last_action_effect`). Subclass hook."""

    def _current_camera(self) -> Camera:
        """The camera of the current episode (domain randomisation may change it)."""
        return self.camera

    def set_goal_weights(self, weights: Any | None) -> None:
        """Draw the goal intent of later episodes with these probabilities (``(n_intents,)``,
        non-negative, normalised here); ``None`` = uniform, the default. A fixed
        ``goal_intent`` or ``reset(options={"goal": i})`` still wins. Training only
        (:class:`difvar.rl.goals.GoalSampling`); evaluation draws goals uniformly or per intent."""
        if weights is None:
            self.goal_weights = None
            return
        w = np.asarray(weights, dtype=np.float64)
        if (
            w.shape != (self.n_intents,)
            or (w < 0).any()
            or not np.isfinite(w).all()
            or w.sum() <= 0
        ):
            raise ValueError(
                f"goal weights must be {self.n_intents} non-negative numbers, not all 0; got {weights}"
            )
        self.goal_weights = w / w.sum()

    # ----------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        goal = options.get("goal", self.goal_intent)
        if goal is None:
            goal = (
                self.np_random.integers(self.n_intents)
                if self.goal_weights is None
                else self.np_random.choice(self.n_intents, p=self.goal_weights)
            )
        self._goal = int(goal)
        self._goal_sound = self.goal_bank.sample(self._goal, self.np_random)
        self._t = 0
        self._reset_scene(self.np_random)
        self.last_action_effect = 0.0
        return self._observe()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        before = self.effect_state()
        self._apply_action(action)
        self.last_action_effect = -1.0 if np.array_equal(before, self.effect_state()) else 1.0
        self._t += 1
        obs, info = self._observe()
        truncated = self._t >= self.episode_length
        return obs, float(self._task_reward()), False, truncated, info

    def exploration_step(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Move to an exploration state for pair collection (default: one random action)."""
        self._apply_action(self.action_space.sample())
        return self._observe()

    def _observe(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        intent = self._view_intent()
        sound = (
            self._silence
            if intent == self.empty_intent
            else self.bank.sample(intent, self.np_random)
        )
        sound = sound.copy()
        obs = {
            "image": self.camera_image(),
            "robot": self.robot_state(),
            "goal_sound": self._goal_sound.copy(),
        }
        info = {
            "view_intent": intent,
            "goal": self._goal,
            "current_sound": sound,
            "is_success": bool(self._is_success()),
            "t": self._t,
            "action_effect": self.last_action_effect,
        }
        return obs, info

    # ----------------------------------------------------------------- rendering
    def camera_image(self, size: int | None = None) -> np.ndarray:
        """The robot's camera view, ``(3, size, size)`` uint8 (TinyRenderer, no shadows)."""
        return self._render_view(size or self.image_size, bodies=False)[0]

    def camera_image_and_bodies(self, size: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The camera view (as :meth:`camera_image`) and, from the same render, the PyBullet
        body id seen at each pixel, ``(size, size)`` int32 (-1 where no body is)."""
        img, seg = self._render_view(size or self.image_size, bodies=True)
        assert seg is not None
        return img, seg

    def _view_cameras(self) -> list[Camera]:
        """The cameras whose views make the image, top to bottom (:func:`strip_heights`): the
        episode's one camera unless a world shows several (subclass hook)."""
        return [self._current_camera()]

    def _render_view(self, size: int, bodies: bool) -> tuple[np.ndarray, np.ndarray | None]:
        cameras = self._view_cameras()
        imgs, ids = [], []
        for camera, height in zip(cameras, strip_heights(size, len(cameras)), strict=True):
            view, proj = camera.matrices(size, height)
            _, _, rgba, _, seg = self.client.getCameraImage(
                size,
                height,
                view,
                proj,
                shadow=0,
                renderer=p.ER_TINY_RENDERER,
                flags=0 if bodies else p.ER_NO_SEGMENTATION_MASK,
            )
            imgs.append(np.asarray(rgba, dtype=np.uint8).reshape(height, size, 4)[:, :, :3])
            if bodies:
                ids.append(np.asarray(seg, dtype=np.int32).reshape(height, size))
        img = np.concatenate(imgs, 0)
        return np.ascontiguousarray(img.transpose(2, 0, 1)), np.concatenate(ids) if bodies else None

    def render(self) -> np.ndarray:
        """A larger camera frame for videos, ``(H, W, 3)`` uint8."""
        return self.camera_image(self.render_size).transpose(1, 2, 0)

    def close(self) -> None:
        if getattr(self, "client", None) is not None:
            with contextlib.suppress(p.error):
                self.client.disconnect()
            self.client = None  # type: ignore[assignment]


def quat_down(yaw: float = 0.0) -> tuple[float, float, float, float]:
    """Quaternion of a tool pointing straight down, rotated by ``yaw`` about z."""
    return tuple(p.getQuaternionFromEuler([0.0, math.pi, yaw]))  # type: ignore[return-value]


IK_TOLERANCE = 0.002  # m: inverse kinematics is re-solved until the tool point is this close
IK_MAX_PASSES = 4  # ... or this many times


def solve_ik(
    client: DirectClient,
    robot: int,
    tip_link: int,
    arm_joints: list[int],
    goal: list[float],
    orientation: tuple[float, float, float, float],
) -> None:
    """Set a kinematic arm's joints so that link ``tip_link`` reaches ``goal`` (world, m) with
    ``orientation`` (quaternion): each pass solves from the last solution, until the link is
    within :data:`IK_TOLERANCE` (at most :data:`IK_MAX_PASSES` passes)."""
    for _ in range(IK_MAX_PASSES):
        q = client.calculateInverseKinematics(
            robot, tip_link, goal, orientation, maxNumIterations=50, residualThreshold=1e-5
        )
        for j in arm_joints:
            client.resetJointState(robot, j, q[j])
        pos = client.getLinkState(robot, tip_link, computeForwardKinematics=True)[4]
        if math.dist(pos, goal) < IK_TOLERANCE:
            break

"""The robot behind the server: a run's Dif-VAR and policy, simulated worlds, Try episodes.

* :class:`Robot` loads a run folder (``rep.pt`` + ``policy.zip``) and answers the robot API:
  ``goal`` (a recording's MFCC -> v^S_g and the nearest intent) and ``act`` (one camera image
  and the robot state -> the policy's action, v^I . v^S_g, and whether the view reads empty).
  A robot that reports what its last action did (``effect``) gets greedy decoding that does not
  repeat an action that did nothing (:class:`~difvar.rl.evaluate.FailedActionMask`, as
  ``difvar evaluate --mask-failed-actions``), and feeds a policy trained with
  ``action_feedback`` the M_t it was trained on.
  Image encoder and policy run as one traced TorchScript module (:class:`ActNet`; no SB3
  ``predict`` bookkeeping), one torch thread.
* :class:`World` is one simulated scene of the run's env that a page drives with buttons; the
  env's privileged ``oracle_action`` is never used.
* :func:`try_episode` runs one episode with a spoken goal and yields frames as they come.
"""

from __future__ import annotations

import io
import sys
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from difvar.audio.words import run_hearing_lm
from difvar.config import REVISIT_TOLERANCE, ImageFeatures, RLConfig
from difvar.envs import CommandEnv, env_class, make_env
from difvar.rl.evaluate import FailedActionMask, TriedActionMask, greedy_choice
from difvar.rl.policy import IMAGE_FEATURES_KEY
from difvar.rl.reward import PAST_ACTIONS_KEY, ActionHistory, ViewHistory

ROW_ACTION_NAMES = (
    "stay",
    "nearer",
    "farther",
    "up the row",
    "down the row",
)  # in the camera image


def action_names(env: str) -> list[str]:
    """Button labels of a registered env's discrete actions."""
    cls = env_class(env)
    names = getattr(sys.modules[cls.__module__], "ACTION_NAMES", None)
    if names is None and env == "row":
        names = ROW_ACTION_NAMES
    return list(names) if names is not None else []


def png_bytes(image: np.ndarray) -> bytes:
    """PNG of an ``(3, H, W)`` or ``(H, W, 3)`` uint8 image."""
    from PIL import Image

    hwc = image.transpose(1, 2, 0) if image.shape[0] == 3 else image
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(hwc)).save(buf, format="PNG")
    return buf.getvalue()


class ActNet(nn.Module):
    """One step of a Dif-VAR (F) run as a single module: image -> v^I -> policy logits.

    ``forward(image (B, 3, n, n) uint8, robot (B, k) float32, v_goal (B, d) float32,
    past_h (B, (f - 1) * hidden), past_v (B, (f - 1) * d), past_actions (B, a * A))`` returns
    ``(logits (B, A) float32, v^I . v^S_g (B,) float32, non-empty (B,) float32, the image
    features (B, hidden): h^I or the convolution map (``PPOConfig.image_features``),
    v^I (B, d))``. Their argmax is the mode that SB3's deterministic ``predict`` takes.
    ``past_h`` and ``past_v`` are the episode's earlier views for a policy that remembers f
    views (``PPOConfig.frame_stack``; width 0 when f = 1), newest first; ``past_actions`` its
    last a actions one-hot (``PPOConfig.action_memory``; width 0 when a = 0).
    """

    def __init__(
        self, rep: nn.Module, policy: nn.Module, features: ImageFeatures = "hidden"
    ) -> None:
        super().__init__()
        self.rep = rep
        self.policy = policy
        self.features: ImageFeatures = features  # what h_image holds (PPOConfig.image_features)
        # the 'features' policy reads h^I from the same forward pass instead of the image
        self.image_features = IMAGE_FEATURES_KEY in policy.observation_space.spaces
        self.reads_image = "image" in policy.observation_space.spaces  # features-keypoints too
        self.action_memory = PAST_ACTIONS_KEY in policy.observation_space.spaces

    def forward(
        self,
        image: torch.Tensor,
        robot: torch.Tensor,
        goal: torch.Tensor,
        past_h: torch.Tensor,
        past_v: torch.Tensor,
        past_actions: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        h, z, e = self.rep.encode_image(image, self.features)
        nonempty = (e >= 0.0).float().unsqueeze(1)  # sigmoid(b^I) >= 0.5 (Eq. 3)
        v_image = z * nonempty
        first = {IMAGE_FEATURES_KEY: torch.cat([h, past_h], dim=1)} if self.image_features else {}
        if self.reads_image:
            first["image"] = image
        views = torch.cat([v_image, past_v], dim=1)
        obs = {**first, "robot": robot, "v_image": views, "v_goal": goal}
        if self.action_memory:
            obs[PAST_ACTIONS_KEY] = past_actions
        feats = self.policy.extract_features(obs, self.policy.pi_features_extractor)
        logits = self.policy.action_net(self.policy.mlp_extractor.forward_actor(feats))
        return logits, (v_image * goal).sum(1), nonempty[:, 0], h, v_image


@dataclass
class EpisodeMemory:
    """What a policy remembers of its episode so far: its last views
    (``PPOConfig.frame_stack``; the current one only when 1) and actions
    (``PPOConfig.action_memory``; none when 0), the action it answered last, and the actions
    the robot reported did nothing since its world last changed (``failed``), and the views it
    acted from with the actions it answered from each (``tried``)."""

    views: ViewHistory
    actions: ActionHistory
    failed: FailedActionMask
    tried: TriedActionMask
    last_action: int | None = None


@dataclass(frozen=True)
class Action:
    """What ``act`` answers: the action id, v^I . v^S_g (cosine) and whether the view is empty."""

    action: int
    similarity: float
    empty: bool


class Robot:
    """A trained run, ready to act.

    Args:
        run_dir: a run folder of a Dif-VAR method (``rep.pt``, ``policy.zip``, ``config.yaml``).
        mask_failed_actions: when the robot reports that its last action did nothing, answer
            the best action not tried without effect since its world last changed (*stay* is
            never masked); ``False``: plain greedy whatever the robot reports; ``None``: mask
            unless the policy :attr:`reads_effect` (it learnt what to do after a failed action;
            masking took Home's ``home-fsc-aug-fb-long`` from 77.2 to 69.6 %).
        mask_tried_actions: from a view the episode has already acted from (its features h^I
            and v^I within ``revisit_tolerance``), answer the best action not yet answered
            from it (:class:`~difvar.rl.evaluate.TriedActionMask`; *stay* is never masked);
            needs the episode's memory.
    """

    def __init__(
        self,
        run_dir: Path,
        mask_failed_actions: bool | None = None,
        mask_tried_actions: bool = False,
        revisit_tolerance: float = REVISIT_TOLERANCE,
    ) -> None:
        from stable_baselines3 import PPO

        from difvar.methods.base import run_config
        from difvar.representation import load_representation
        from difvar.rl.train import POLICY_FILE, REP_FILE

        self.run_dir = Path(run_dir)
        self.cfg: RLConfig = run_config(self.run_dir)
        self.rep = load_representation(self.run_dir / REP_FILE, "cpu").eval()
        self.ppo = PPO.load(self.run_dir / POLICY_FILE, device="cpu")
        self.policy = self.ppo.policy.eval()
        cls = env_class(self.cfg.env)
        self.intent_names = list(cls.intent_names)
        self.robot_dim = int(cls.robot_dim)  # what the robot sends as its state M_t
        # a policy trained with action_feedback reads one more value: the last action's effect
        self.reads_effect = bool(self.cfg.env_kwargs.get("action_feedback", False))
        self.stay = cls.stay_action
        self.mask_failed_actions = (
            not self.reads_effect if mask_failed_actions is None else bool(mask_failed_actions)
        )
        self.mask_tried_actions = bool(mask_tried_actions)
        self.revisit_tolerance = float(revisit_tolerance)
        self.image_size = int(self.cfg.image_size)
        self.lock = threading.Lock()  # torch modules are shared by the server's threads
        self.frames = int(self.cfg.ppo.frame_stack)  # views the policy remembers
        self.past_actions = int(self.cfg.ppo.action_memory)  # actions the policy remembers
        self.word_bins = self.cfg.word_bins  # a hybrid sound front end hears words too
        self.hearing_lm = run_hearing_lm(self.cfg.sounds, self.word_bins, self.cfg.word_lm)
        self.n_actions = int(self.ppo.action_space.n)  # type: ignore[attr-defined]
        self.features = self.cfg.ppo.image_features  # what the features policy reads of f^I
        self.net = self._compile(ActNet(self.rep, self.policy, self.features).eval())

    @property
    def remembers(self) -> bool:
        """Whether the policy remembers earlier views or actions of its episode."""
        return self.frames > 1 or self.past_actions > 0

    def new_memory(self) -> EpisodeMemory:
        """An empty memory of one episode for :meth:`act`."""
        hidden = int(self.rep.image_features_dim(self.features))
        d = int(self.rep.embed_dim)
        return EpisodeMemory(
            ViewHistory(1, self.frames, hidden, d),
            ActionHistory(1, self.past_actions, self.n_actions),
            FailedActionMask(1, self.n_actions, self.stay),
            TriedActionMask(1, self.n_actions, self.stay, self.revisit_tolerance),
        )

    def _compile(self, net: ActNet) -> nn.Module:
        """TorchScript (traced, frozen) when the policy traces: ~40 % less CPU per step."""
        past = self.frames - 1
        example = (
            torch.zeros(1, 3, self.image_size, self.image_size, dtype=torch.uint8),
            torch.zeros(1, self.robot_dim + int(self.reads_effect)),
            torch.zeros(1, int(self.rep.embed_dim)),
            torch.zeros(
                1,
                past * int(self.rep.image_features_dim(self.features)) if net.image_features else 0,
            ),
            torch.zeros(1, past * int(self.rep.embed_dim)),
            torch.zeros(1, self.past_actions * self.n_actions),
        )
        try:
            with torch.inference_mode(), warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # jit: still in torch 2.x
                return torch.jit.freeze(torch.jit.trace(net, example, check_trace=False))
        except Exception:  # a policy TorchScript cannot trace still acts, eagerly
            return net

    def goal(self, mfcc: np.ndarray) -> tuple[np.ndarray, int, float]:
        """v^S_g of a command and the intent it is closest to.

        Args:
            mfcc: ``(l, m)`` float32 MFCC of the recording.

        Returns:
            ``(v (d,) float32, intent id (-1 for silence), cosine to that intent's centroid)``.
        """
        with self.lock, torch.inference_mode():
            v = self.rep.embed_sounds(torch.as_tensor(mfcc[None], dtype=torch.float32))
            intent = int(self.rep.classify(v)[0])
            c = torch.nn.functional.normalize(self.rep.centroids, dim=1)
            cos = float((v @ c.T)[0, intent]) if intent >= 0 else 0.0
        return v[0].numpy().copy(), intent, cos

    def act(
        self,
        image: np.ndarray,
        robot: np.ndarray,
        v_goal: np.ndarray,
        memory: EpisodeMemory | None = None,
        effect: float | None = None,
    ) -> Action:
        """The policy's deterministic action for one view.

        Args:
            image: ``(3, n, n)`` uint8, ``n`` = the run's image size.
            robot: ``(k,)`` float32 robot state M_t in [-1, 1], ``k`` = :attr:`robot_dim`
                (without the effect, which ``effect`` carries).
            v_goal: ``(d,)`` float32 goal embedding from :meth:`goal`.
            memory: the episode's earlier views and actions (from :meth:`new_memory`), which
                this view and its action join; required when the policy :attr:`remembers`
                or :attr:`reads_effect`, and for the failed- and tried-action masks.
            effect: what the episode's previous action did, as the robot saw it: +1 it changed
                the world, -1 it changed nothing (``info["action_effect"]`` of the worlds);
                ``None`` or 0 on an episode's first view. Required after the first view when
                the policy :attr:`reads_effect`.

        Raises:
            ValueError: a memory or an effect the policy needs is missing, or ``effect`` is
                not -1, 0 or +1 (0 only before the episode's first action).
        """
        if memory is None:
            if self.remembers or self.reads_effect or self.mask_tried_actions:
                raise ValueError(
                    f"this run's policy remembers {self.frames} views and {self.past_actions} "
                    "actions: pass the episode's memory"
                    if self.remembers
                    else "this run's policy reads its last action's effect: pass the episode's "
                    "memory"
                    if self.reads_effect
                    else "the tried-action mask remembers the episode's views: pass the "
                    "episode's memory"
                )
            memory = self.new_memory()
        first = memory.last_action is None
        if effect is not None and effect not in ((0.0, -1.0, 1.0) if first else (-1.0, 1.0)):
            raise ValueError(
                "effect must be +1 (the last action changed something) or -1 (it changed "
                "nothing)"
                + (", or 0 before the episode's first action" if first else "")
                + f", not {effect}"
            )
        if self.reads_effect:
            if effect is None and not first:
                raise ValueError(
                    "this run's policy reads whether its last action changed anything "
                    "(trained with action_feedback): report it as effect, +1 or -1"
                )
            robot = np.r_[np.asarray(robot, np.float32), 0.0 if effect is None else effect]
        if effect is not None and not first and self.mask_failed_actions:
            done = np.zeros(1, bool)
            memory.failed.update(np.array([memory.last_action]), done, [{"action_effect": effect}])
        with self.lock, torch.inference_mode():
            img = torch.from_numpy(np.ascontiguousarray(image))[None]
            m = torch.from_numpy(np.asarray(robot, np.float32))[None]
            g = torch.from_numpy(np.asarray(v_goal, np.float32))[None]
            views = memory.views  # its k - 1 earlier views; this one joins them below
            past_h = torch.from_numpy(views.h[:, :-1].reshape(1, -1))
            past_v = torch.from_numpy(views.v[:, :-1].reshape(1, -1))
            past_a = torch.from_numpy(memory.actions.one_hot())
            logits, s, ne, h, v = self.net(img, m, g, past_h, past_v, past_a)
            blocked = memory.failed.blocked.copy()
            if self.mask_tried_actions:
                view = {IMAGE_FEATURES_KEY: h.numpy(), "v_image": v.numpy()}
                blocked |= memory.tried.blocked(view)
            action = int(greedy_choice(logits.numpy(), blocked)[0])  # argmax when none masked
            if self.mask_tried_actions:
                memory.tried.update(np.array([action]), np.zeros(1, bool))
            sim, nonempty = float(s[0]), bool(ne[0] > 0)
            views.push(h.numpy(), v.numpy())
            memory.actions.push(np.array([action]))
            memory.last_action = action
        return Action(action, sim, not nonempty)


class World:
    """One simulated scene of a run's env, driven from a page (not thread-safe: use ``lock``)."""

    def __init__(self, cfg: RLConfig, domain: str, seed: int) -> None:
        self.env: CommandEnv = make_env(
            cfg.env,
            sounds=cfg.sounds,
            domain=domain,
            image_size=cfg.image_size,
            **cfg.env_kwargs,
        )
        self.domain = domain
        self.lock = threading.Lock()
        self.obs, self.info = self.env.reset(seed=seed)

    def reset(self, seed: int | None = None) -> None:
        self.obs, self.info = self.env.reset(seed=seed)

    def step(self, action: int) -> None:
        if not 0 <= action < int(self.env.action_space.n):  # type: ignore[attr-defined]
            raise ValueError(f"action must be in [0, {self.env.action_space.n})")  # type: ignore[attr-defined]
        self.obs, _, _, _, self.info = self.env.step(action)

    def view(self) -> np.ndarray:
        """The robot's camera image, ``(3, n, n)`` uint8."""
        return self.obs["image"]

    def display(self, size: int) -> np.ndarray:
        """A larger frame of the same camera for people, ``(3, size, size)`` uint8."""
        return self.env.camera_image(size)

    def close(self) -> None:
        self.env.close()


def try_episode(
    robot: Robot,
    v_goal: np.ndarray,
    domain: str,
    seed: int,
    display_size: int,
    wanted: int | None = None,
    steps: int | None = None,
) -> Iterator[dict[str, Any]]:
    """Run one episode towards a spoken goal; yields one dict per frame, then the result.

    Frames: ``{"t", "png" (bytes of a display_size frame), "action", "similarity", "empty"}``.
    The last item is ``{"done": True, "ended_at": intent name or "nothing", "success"}``;
    ``success`` is whether the view at the end is of ``wanted`` (the intent the person says
    they asked for; ``None`` when they did not say, then the simulator only tells where the
    robot stopped).
    """
    world = World(robot.cfg, domain, seed)
    memory = robot.new_memory()
    try:
        if wanted is not None:
            world.obs, world.info = world.env.reset(seed=seed, options={"goal": wanted})
        horizon = steps or world.env.episode_length
        yield {"t": 0, "png": png_bytes(world.display(display_size)), "action": None}
        for t in range(1, horizon + 1):
            # the world's M_t ends with the effect when it is made with action_feedback; the
            # robot appends the effect itself, as for a real robot
            state = world.obs["robot"][: robot.robot_dim]
            effect = float(world.info.get("action_effect", 0.0))
            a = robot.act(world.obs["image"], state, v_goal, memory, effect)
            world.step(a.action)
            yield {
                "t": t,
                "png": png_bytes(world.display(display_size)),
                "action": a.action,
                "similarity": a.similarity,
                "empty": a.empty,
            }
        at = int(world.info["view_intent"])
        names = robot.intent_names
        yield {
            "done": True,
            "ended_at": names[at] if 0 <= at < len(names) else "nothing",
            "success": (at == wanted) if wanted is not None else None,
            "wanted": names[wanted] if wanted is not None else None,
        }
    finally:
        world.close()

"""The Desk env: a Franka Panda at a desk, :class:`DeskEnv` (see :mod:`difvar.envs.desk`).

The env owns the PyBullet scene (the desk URDF, the pill case, the kinematic low-poly Panda)
and a :class:`~difvar.envs.desk.mechanics.DeskMechanics` with the logical state: an action
changes the mechanics, then :meth:`DeskEnv._sync` draws it (the arm by IK, joint positions, the
pill case's pose, the bulb's and the LED's colours). Resets draw the start state; pair
collection (:meth:`DeskEnv.exploration_step`) teleports to states whose views cover the intents.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np

from difvar.envs.assets import PANDA_REST_POSE, lowpoly_panda_urdf
from difvar.envs.base import Camera, CommandEnv, quat_down, solve_ik
from difvar.envs.desk import solver
from difvar.envs.desk.labels import points_in_view, probe_points
from difvar.envs.desk.layout import (
    ACT_CLOSE,
    ACT_OPEN,
    ACT_STAY,
    BULB,
    BULB_OFF_RGBA,
    BULB_ON_RGBA,
    CLOCK,
    DOOR,
    DRAWER,
    EXPLORE_NEAR_CABINET,
    EXPLORE_TRIES,
    GRIPPER,
    INTENT_LIGHT_OFF,
    INTENT_LIGHT_ON,
    INTENT_MUTE,
    INTENT_PICK,
    LAYOUTS,
    LED_MUTED_RGBA,
    LED_RINGING_RGBA,
    MOVES,
    N_ACTIONS,
    NARROW_CASE_WIDTH,
    NEAR_CABINET_LO,
    START_NEAR_STEPS,
    START_NEAR_TASK,
    START_ON_PATH,
    START_PATH_REMAINING,
    WS_HI,
    WS_LO,
)
from difvar.envs.desk.mechanics import DeskMechanics
from difvar.envs.desk.scene import desk_urdf, pill_case_urdf

CURRICULUM_START = "curriculum"  # start_kind: the training curriculum, j in [1, reach]
FRONTIER_START = "frontier"  # ... its frontier band, j in [low, reach]
DESK_CAMERA = Camera(eye=(0.25, -1.30, 0.95), target=(0.50, 0.02, -0.05), fov=35.0, far=4.0)
# With ``back_view``: the world's camera in the image's top half (aimed a little higher, with the
# same horizontal field: a strip twice as wide as it is high), and a camera at the back wall,
# facing the robot, in the bottom half; a move along y is across its image (docs/desk-camera.md).
DESK_SIDE_STRIP = Camera(eye=(0.25, -1.30, 0.95), target=(0.52, 0.02, 0.06), fov=24.0, far=4.0)
DESK_BACK_STRIP = Camera(eye=(0.87, 0.0, 1.05), target=(0.45, 0.0, -0.02), fov=34.0, far=4.0)


def act_on(m: DeskMechanics, action: int, step: float) -> None:
    """Apply one of the 9 actions to the mechanics (moves of ``step`` m)."""
    if action == ACT_OPEN:
        m.open_fingers()
    elif action == ACT_CLOSE:
        m.close_fingers()
    elif action != ACT_STAY:
        m.move(MOVES[action] * step)


class DeskEnv(CommandEnv):
    """The Desk task. See :mod:`difvar.envs.desk`; extra args beyond :class:`CommandEnv`:

    Args:
        action_step: fingertip displacement per move action (m).
        camera: override the static camera (with ``back_view``: the top half's).
        back_view: a second static camera, at the back wall facing the robot: the image shows
            the side camera's view in its top half and the back camera's in its bottom half
            (``DESK_SIDE_STRIP``, ``DESK_BACK_STRIP``), so that the offset along the desk, which
            the side camera sees in depth, is across the back one's image. A departure from the
            paper's one camera; off by default.
        start_near_task: probability that an episode starts near a task object (any of them,
            drawn at random; see ``START_NEAR_TASK``), else anywhere over the desk. Training and
            evaluation use the same distribution.
        start_on_path: probability that an episode starts part of the way along the scripted
            solver's path for a task drawn independently of the goal (a reverse curriculum over
            start states, fixed: training and evaluation share it): from the usual start, the
            solver works on that task until it is ``start_path_remaining`` or fewer steps from
            done (never done). The light task is the one that toggles the
            bulb's current state. Checked before ``start_near_task``.
        start_path_remaining: how far short of done a start along the path may be, in solver
            steps (the ``j`` of :meth:`walk_solver_path`, uniform in ``[1, min(n, this)]``, ``n``
            the path's length); the episode length = anywhere along the path.
        guarded_down: "down" lowers the fingers until they touch what is below them (a
            guarded move, as an arm controller's move-until-contact), instead of one
            ``action_step``; the other moves are unchanged.
        aligned_start: the fingertip starts on the lattice of its moves that passes through
            the pill case (its offset from the case's centre a whole number of ``action_step``
            on x and y, :meth:`DeskMechanics.on_case_lattice`), as Row-real's objects stand on
            its lattice: the grasp point is then one of the views the moves reach, and the
            approach needs the case's place to within half a move, not to the grasp's 2.25 cm
            margin. Every start kind (free, near a task, along a path, the curriculum) draws
            its point as before and is then moved onto the lattice; a case in the drawer lies a
            whole number of moves off the drawer's knob along y (the fingers centre on the
            knob when they grasp it). Off by default.
        narrow_case: the pill case is narrower along the fingers' closing axis
            (``NARROW_CASE_WIDTH``: 1.5 cm in the original place, 1.8 cm in the unseen one,
            for 3.5 and 4 cm), so the grasp's margin along y, the axis the world's camera sees
            in depth (a move is under a pixel), is more than one move, as along x: with
            ``aligned_start`` the fingers close on it from any of the nine lattice points
            within one move of its centre, not only the three on its centre line. The camera,
            which looks along y, sees the case's 7 cm side as before. Off by default.

    With ``action_feedback`` (:class:`CommandEnv`) a move against the workspace's bounds or a
    surface, opening open fingers, closing closed ones and "stay" did nothing.

    Attributes ``start_kind`` (``"free"``, ``"near"``, ``"path"``, ``CURRICULUM_START`` or
    ``FRONTIER_START``) and ``start_task`` (the task the start was drawn for, or None) record
    the episode's start, for diagnostics and the training curriculum only (the policy never
    sees them; every step's info carries ``start_kind``).

    Training only, :meth:`set_start_curriculum` (:class:`difvar.rl.curriculum.StartCurriculum`)
    adds an adaptive reverse curriculum: a share of episodes starts along the solver's path of
    the *goal's own* task, at most a per-goal reach short of done. Evaluation envs never get it.
    """

    intent_names = (
        "activate light bulb",
        "deactivate light bulb",
        "mute alarm clock",
        "pick up pill case",
    )
    robot_dim = 4
    stay_action = 0

    def __init__(
        self,
        sounds: str = "mix-desk",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 100,
        action_step: float = 0.03,
        camera: Camera | None = None,
        start_near_task: float = START_NEAR_TASK,
        start_on_path: float = START_ON_PATH,
        start_path_remaining: int = START_PATH_REMAINING,
        guarded_down: bool = False,
        aligned_start: bool = False,
        back_view: bool = False,
        narrow_case: bool = False,
        **kwargs: Any,
    ) -> None:
        if start_path_remaining < 1:
            raise ValueError(f"start_path_remaining must be >= 1, got {start_path_remaining}")
        self.start_path_remaining = int(start_path_remaining)
        self.start_kind: str = "free"
        self.start_task: int | None = None
        for name, p_ in (("start_near_task", start_near_task), ("start_on_path", start_on_path)):
            if not 0.0 <= p_ <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {p_}")
        self.start_near_task = float(start_near_task)
        self.start_on_path = float(start_on_path)
        self.curriculum_share = 0.0
        self.curriculum_reaches: list[int] = []
        self.curriculum_frontier = 0.0
        self.curriculum_lows: list[int] = []
        if domain not in LAYOUTS:
            raise ValueError(f"domain must be one of {tuple(LAYOUTS)}, got {domain!r}")
        self.layout = LAYOUTS[domain]
        self.narrow_case = bool(narrow_case)
        if self.narrow_case:
            sx, _, sz = self.layout.case_size
            case_size = (sx, NARROW_CASE_WIDTH[domain], sz)
            self.layout = dataclasses.replace(self.layout, case_size=case_size)
        self.action_step = float(action_step)
        self.aligned_start = bool(aligned_start)
        self.back_view = bool(back_view)
        self.camera = camera or (DESK_SIDE_STRIP if self.back_view else DESK_CAMERA)
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self.mechanics = DeskMechanics(self.layout, guarded_down=bool(guarded_down))
        super().__init__(sounds, domain, image_size, episode_length, **kwargs)

    # ----------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        c = self.client
        self.desk = c.loadURDF(str(desk_urdf(self.layout)), useFixedBase=True)
        joints = {
            c.getJointInfo(self.desk, j)[1].decode(): j for j in range(c.getNumJoints(self.desk))
        }
        self._slider_joints = {name: joints[f"{name}_joint"] for name in self.mechanics.sliders}
        self._button_joint = joints["button_joint"]
        self._bulb_link = joints["bulb_joint"]
        self._led_link = joints["led_joint"]
        self._bulb_points = probe_points(c, self.desk, self._bulb_link, (0.6 * BULB.radius,))
        self._led_points = probe_points(
            c, self.desk, self._led_link, (0.35 * CLOCK.led_size[1], 0.3 * CLOCK.led_size[2])
        )
        self.case = c.loadURDF(str(pill_case_urdf(self.layout)), useFixedBase=False)
        self.robot = c.loadURDF(lowpoly_panda_urdf(), useFixedBase=True)
        names = {
            c.getJointInfo(self.robot, j)[12].decode(): j for j in range(c.getNumJoints(self.robot))
        }
        self._tip_link = names["panda_grasptarget"]
        self._finger_joints = [names["panda_leftfinger"], names["panda_rightfinger"]]
        self._arm_joints = list(range(7))
        for j, q in zip(self._arm_joints, PANDA_REST_POSE, strict=True):
            c.resetJointState(self.robot, j, q)
        self._down = quat_down(0.0)
        self._bulb_shown: bool | None = None
        self._ik_goal: np.ndarray | None = None
        self._led_shown: bool | None = None

    def _view_cameras(self) -> list[Camera]:
        return [self.camera, DESK_BACK_STRIP] if self.back_view else [self.camera]

    def _in_view(self, points: np.ndarray) -> bool:
        """Whether one of the image's cameras sees at least half of ``points`` ``(K, 3)``."""
        return any(
            points_in_view(
                self.client, np.asarray(c.eye, np.float64), points, (self.robot, self.case)
            )
            for c in self._view_cameras()
        )

    def bulb_in_view(self) -> bool:
        """Whether a camera sees the light bulb (not hidden by the arm or the pill case)."""
        return self._in_view(self._bulb_points)

    def led_in_view(self) -> bool:
        """Whether a camera sees the alarm clock's LED."""
        return self._in_view(self._led_points)

    # ----------------------------------------------------------------- state
    @property
    def bulb_on(self) -> bool:
        """Whether the light bulb is lit (the switch handle is past the middle of its rail)."""
        return self.mechanics.bulb_on

    @property
    def muted(self) -> bool:
        """Whether the alarm clock has been muted (its LED is red)."""
        return self.mechanics.muted

    def tip_position(self) -> np.ndarray:
        """Commanded fingertip point ``(3,)`` m (the arm follows it by IK)."""
        return self.mechanics.tip.copy()

    def case_lifted(self) -> bool:
        """CALVIN's "lifted": held by the gripper, more than 5 cm above where it rested."""
        return self.mechanics.case_lifted()

    def teleport(
        self, tip: np.ndarray, opening: float | None = None, muted: bool | None = None
    ) -> None:
        """Put the fingertip at ``tip`` ``(3,)`` m (no contact check), optionally set the finger
        opening (m) and the alarm's state, and draw the scene (the arm solved from rest)."""
        m = self.mechanics
        m.tip = np.asarray(tip, dtype=np.float64).copy()
        if opening is not None:
            m.opening = float(opening)
        if muted is not None:
            m.muted = bool(muted)
        self._sync(full=True)

    # ----------------------------------------------------------------- reset
    def _reset_scene(self, rng: np.random.Generator) -> None:
        goal, m = self._goal, self.mechanics
        m.held = None
        m.opening = GRIPPER.max_opening
        m.muted = False
        m.button_q = 0.0
        m.sliders["door"].q = float(rng.uniform(0, DOOR.travel))
        if goal == INTENT_LIGHT_ON:
            on = False
        elif goal == INTENT_LIGHT_OFF:
            on = True
        else:
            on = bool(rng.random() < 0.5)
        m.set_switch(on, rng)
        in_drawer = bool(rng.random() < 0.5)
        m.sliders["drawer"].q = (
            0.0 if in_drawer or rng.random() < 0.5 else float(rng.uniform(0, DRAWER.max_open))
        )
        m.place_case(in_drawer, rng, self.action_step if self.aligned_start else None)
        m.tip = self._start_point(m.free_start(rng))
        self.start_kind, self.start_task = "free", None
        if self.curriculum_share > 0 and rng.random() < self.curriculum_share:
            frontier = self.curriculum_frontier > 0 and rng.random() < self.curriculum_frontier
            self.start_kind = FRONTIER_START if frontier else CURRICULUM_START
            self.start_task = goal
            low = self.curriculum_lows[goal] if frontier else 1
            self.walk_solver_path(goal, rng, self.curriculum_reaches[goal], nearest=low)
        elif self.start_on_path > 0 and rng.random() < self.start_on_path:
            self.start_kind, self.start_task = "path", int(rng.integers(self.n_intents))
            self.walk_solver_path(self.start_task, rng)
        elif rng.random() < self.start_near_task:
            self.start_kind, self.start_task = "near", int(rng.integers(self.n_intents))
            m.tip = self.start_near(self.start_task, rng)
        self._sync(full=True)

    def walk_solver_path(
        self,
        task: int,
        rng: np.random.Generator,
        remaining: int | None = None,
        nearest: int = 1,
    ) -> int:
        """Move the mechanics ``k`` solver steps towards ``task`` (drawn independently of the
        goal, except in the training curriculum): ``k = n - j``, ``n`` the steps the solver
        needs from here (at most the episode length), ``j`` uniform in
        ``[min(n, nearest), min(n, r)]`` (``k >= 0``), ``r`` = ``remaining`` or
        ``start_path_remaining``, so the start is ``j`` steps short of the task done (with
        ``r >= n`` anywhere along the path, from the free start on; with ``nearest >= n``
        the free start itself). The light task becomes the one that toggles the bulb.
        Returns ``k``."""
        reach = self.start_path_remaining if remaining is None else int(remaining)
        m = self.mechanics
        if task in (INTENT_LIGHT_ON, INTENT_LIGHT_OFF):
            task = INTENT_LIGHT_OFF if m.bulb_on else INTENT_LIGHT_ON
        trial = copy.deepcopy(m)
        n = 0
        while n < self.episode_length and not trial.goal_done(task):
            act_on(trial, solver.oracle_action(trial, task, self.action_step), self.action_step)
            n += 1
        hi = max(1, min(n, reach))
        k = max(0, n - int(rng.integers(min(hi, max(1, nearest)), hi + 1)))
        for _ in range(k):
            act_on(m, solver.oracle_action(m, task, self.action_step), self.action_step)
        return k

    def start_near(self, task: int, rng: np.random.Generator) -> np.ndarray:
        """A fingertip start ``(3,)`` m within ``START_NEAR_STEPS`` steps of where the solver
        would first approach ``task``'s object (drawn independently of the episode's goal),
        never below that point, lifted above anything under the fingers. Closes the fingers
        half of the time."""
        m = self.mechanics
        opening, m.opening = m.opening, 0.0  # the approach point, not "close the fingers"
        try:
            _, target = solver.plan(m, task, self.action_step)
        finally:
            m.opening = opening
        offset = rng.integers(-START_NEAR_STEPS, START_NEAR_STEPS + 1, size=3).astype(float)
        offset[2] = abs(offset[2])
        if rng.random() < 0.5:
            m.opening = 0.0
        tip = np.clip(target + offset * self.action_step, WS_LO, WS_HI)
        return self._start_point(m.free_start(rng, tip, tip))  # the same draws as before

    def _start_point(self, tip: np.ndarray) -> np.ndarray:
        """A drawn start point ``(3,)`` m, moved onto the case's lattice with ``aligned_start``."""
        return self.mechanics.on_case_lattice(tip, self.action_step) if self.aligned_start else tip

    def set_start_curriculum(
        self, share: float, reaches: Any, frontier: float = 0.0, lows: Any = None
    ) -> None:
        """Training only: later episodes start, with probability ``share``, ``j`` solver steps
        short of the goal's own task done, ``j`` uniform in ``[1, reaches[goal]]``
        (``start_kind`` "curriculum"), or, for a ``frontier`` share of them, in
        ``[lows[goal], reaches[goal]]`` ("frontier"): ``reaches`` and ``lows`` are
        ``(n_intents,)`` ints >= 1 (solver steps; ``lows`` default 1). ``share`` 0 turns the
        curriculum off. The other episodes draw the start as evaluation does."""
        r = [int(x) for x in np.asarray(reaches).reshape(-1)]
        lo = [1] * len(r) if lows is None else [int(x) for x in np.asarray(lows).reshape(-1)]
        for name, p_ in (("share", share), ("frontier", frontier)):
            if not 0.0 <= p_ <= 1.0:
                raise ValueError(f"curriculum {name} must be in [0, 1], got {p_}")
        if len(r) != self.n_intents or min(r) < 1:
            raise ValueError(
                f"curriculum reaches must be {self.n_intents} ints >= 1, got {reaches}"
            )
        if len(lo) != len(r) or any(not 1 <= a <= b for a, b in zip(lo, r, strict=True)):
            raise ValueError(f"curriculum lows must be {len(r)} ints in [1, reach], got {lows}")
        self.curriculum_share, self.curriculum_reaches = float(share), r
        self.curriculum_frontier, self.curriculum_lows = float(frontier), lo

    def _observe(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = super()._observe()
        info["start_kind"] = self.start_kind
        return obs, info

    # ----------------------------------------------------------------- dynamics
    def _apply_action(self, action: Any) -> None:
        a = int(np.asarray(action).item())
        if not 0 <= a < N_ACTIONS:
            raise ValueError(f"DeskEnv action must be in [0, {N_ACTIONS}), got {action!r}")
        act_on(self.mechanics, a, self.action_step)
        self._sync()

    def effect_state(self) -> np.ndarray:
        """The mechanics' state (``action_feedback``): fingertip, opening, what is held, the
        sliders, the button, the alarm and the pill case."""
        m = self.mechanics
        held = -1.0 if m.held is None else float(sorted([*m.sliders, "case"]).index(m.held))
        sliders = [m.sliders[k].q for k in sorted(m.sliders)]
        return np.r_[m.tip, m.opening, held, sliders, m.button_q, m.muted, m.case_xyz]

    def _sync(self, full: bool = False) -> None:
        """Push the logical state into PyBullet (arm by IK, joints, case pose, colours)."""
        c, m = self.client, self.mechanics
        goal = m.tip + np.array([0.0, 0.0, GRIPPER.fingertip_below_target])
        if full:  # a teleport: solve from the rest pose, not from a far-away configuration
            for j, q in zip(self._arm_joints, PANDA_REST_POSE, strict=True):
                c.resetJointState(self.robot, j, q)
            self._ik_goal = None
        if self._ik_goal is None or not np.array_equal(goal, self._ik_goal):
            solve_ik(c, self.robot, self._tip_link, self._arm_joints, goal.tolist(), self._down)
            self._ik_goal = goal
        for j in self._finger_joints:
            c.resetJointState(self.robot, j, m.opening / 2)
        for name, s in m.sliders.items():
            c.resetJointState(self.desk, self._slider_joints[name], s.q)
        c.resetJointState(self.desk, self._button_joint, m.button_q)
        m.carry_case()  # after a teleport; a move already carried it
        c.resetBasePositionAndOrientation(self.case, m.case_xyz.tolist(), [0, 0, 0, 1])
        if full or self._bulb_shown != m.bulb_on:
            self._bulb_shown = m.bulb_on
            rgba = BULB_ON_RGBA if m.bulb_on else BULB_OFF_RGBA
            c.changeVisualShape(self.desk, self._bulb_link, rgbaColor=list(rgba))
        if full or self._led_shown != m.muted:
            self._led_shown = m.muted
            rgba = LED_MUTED_RGBA if m.muted else LED_RINGING_RGBA
            c.changeVisualShape(self.desk, self._led_link, rgbaColor=list(rgba))

    # ----------------------------------------------------------------- task
    def _view_intent(self) -> int:
        if self.case_lifted():
            return INTENT_PICK
        if self.muted and self.led_in_view():
            return INTENT_MUTE
        if self.bulb_in_view():
            return INTENT_LIGHT_ON if self.bulb_on else INTENT_LIGHT_OFF
        return self.empty_intent

    def _robot_state(self) -> np.ndarray:
        m = self.mechanics
        xyz = 2 * (m.tip - WS_LO) / (WS_HI - WS_LO) - 1
        return np.r_[np.clip(xyz, -1, 1), 2 * m.opening / GRIPPER.max_opening - 1]

    def _is_success(self) -> bool:
        return self.mechanics.goal_done(self._goal)

    def _task_reward(self) -> float:
        """Hand-tuned reward (E2E / Oracle only): 1 on success, else minus the distance (m) from
        the fingertip to where the scripted solver is heading next."""
        if self._is_success():
            return 1.0
        target = solver.plan(self.mechanics, self._goal, self.action_step)[1]
        return -float(np.linalg.norm(target - self.mechanics.tip))

    def oracle_action(self) -> int:
        """The scripted solver's action (privileged state: part poses, joint positions)."""
        return solver.oracle_action(self.mechanics, self._goal, self.action_step)

    # ----------------------------------------------------------------- pair collection
    def exploration_step(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Teleport to a random state whose view intent is near-uniform over the 4 intents + empty.

        The drawer, door, switch and pill case are re-placed. The arm goes anywhere in its
        workspace, or, with probability ``EXPLORE_NEAR_CABINET``, near the cabinet, where it can
        hide the bulb or the alarm clock: those views must be in the data, or the encoder reads
        a hidden clock as anything (PPO found that). For a light intent or "mute" the arm is
        re-drawn (up to ``EXPLORE_TRIES`` times) until the bulb (the LED) is in view; for the
        empty view, until the bulb is hidden, else (the arm seldom can) until the clock is
        hidden, a view of a light intent. The label is what the final view shows
        (:meth:`_view_intent`).
        """
        m = self.mechanics
        label = int(rng.integers(self.n_intents + 1))
        m.held = None
        m.opening = GRIPPER.max_opening if rng.random() < 0.5 else 0.0
        m.button_q = 0.0
        m.sliders["door"].q = float(rng.uniform(0, DOOR.travel))
        in_drawer = bool(rng.random() < 0.5)
        m.sliders["drawer"].q = (
            float(rng.uniform(0, DRAWER.max_open))
            if rng.random() < 0.6
            else (0.0 if in_drawer else DRAWER.max_open)
        )
        m.place_case(in_drawer, rng)
        lit = {INTENT_LIGHT_ON: True, INTENT_LIGHT_OFF: False}.get(label, bool(rng.random() < 0.5))
        m.set_switch(lit, rng)
        m.muted = label == INTENT_MUTE or (label == INTENT_PICK and bool(rng.random() < 0.5))
        if label == INTENT_PICK or rng.random() < 0.1:
            m.hold_case_at(rng, lifted=label == INTENT_PICK)
            self._sync(full=True)
            return self._observe()
        wishes: dict[int, tuple[Any, ...]] = {
            INTENT_LIGHT_ON: (self.bulb_in_view,),
            INTENT_LIGHT_OFF: (self.bulb_in_view,),
            INTENT_MUTE: (self.led_in_view,),
            # Empty: the bulb hidden; where the arm cannot hide it, the clock hidden instead.
            self.empty_intent: (
                lambda: not self.bulb_in_view(),
                lambda: not self.led_in_view(),
            ),
        }
        for wish in wishes[label]:
            for _ in range(EXPLORE_TRIES):
                near = rng.random() < EXPLORE_NEAR_CABINET
                m.tip = m.free_start(rng, NEAR_CABINET_LO if near else WS_LO, WS_HI)
                self._sync(full=True)
                if wish():
                    return self._observe()
        return self._observe()

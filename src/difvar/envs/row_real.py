"""Row-real (paper App. B.2; a real Kinova arm in the paper): the Row task with a mug, a soup
can, a pudding box and an orange, a two-finger gripper, and a grasp at the end of the episode.

Built on :class:`~difvar.envs.row.RowEnv` (same camera conventions, ordinal targets, kinematic
arm), with these changes:

* four different objects (primitives with collision shapes) in a row along y, in a random
  order; the target is the n-th object from the left *in the camera image*;
* the gripper has two prismatic box fingers (opening up to 12 cm) and a yaw of 0 deg (fingers
  close along x) or 90 deg (along y). Each object needs its own pre-grasp pose: the mug's handle
  points towards the robot, so the fingers must close across it (yaw 90 deg); the pudding box
  (13 x 4.5 cm) fits between the fingers only across its short side (yaw 0 deg); the soup can
  and the orange fit either way;
* actions (Discrete 6): stay, +x, -x, +y, -y (``action_step`` = 3 cm), rotate the gripper (yaw
  0 <-> 90 deg); episode length 40;
* at the end of the episode the gripper lowers, closes and lifts: a kinematic grasp that is
  honest about contact: the arm descends by inverse kinematics and stops if a finger touches
  anything (PyBullet contact query on the finger and object collision shapes; a finger resting
  on an object cannot reach around it, so the grasp fails), the fingers close until each
  touches something, and the object is lifted only if both fingers touch it (and only it).
  Success = the target object is lifted;
* current sound S_t: the n-th object's sound when the gripper is in a pre-grasp pose of it (the
  grasp from here would lift it; predicted with the same finger boxes as collision probes, no
  arm motion) or when it is lifted; otherwise none;
* domain randomization in training (``original``): table colour, camera position, target and
  field of view, spacing and offsets among the objects, small object rotations. The ``unseen``
  domain is one fixed "real-like" shift outside all of those ranges: a camera pose and field of
  view never seen in training, a new table colour, wider and staggered object spacing, and the
  sound set's unseen speakers;
* ``aligned_start`` (off by default, the world as before): the objects stand on the lattice of
  the moves (gaps of 5 or 6 moves along the row, no offset across it; the unseen place: 7 moves
  and a stagger of one), the gripper starts on that lattice and a move that would leave the
  workspace does nothing, as in Row. Every object's centre is then a cell the gripper reaches,
  and the cells next to it lie a whole move away, the same for every scene; from a random start
  the cell nearest a centre is up to half a move off it, so whether one move short still grasps
  changes from scene to scene (docs/row-real.md).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from difvar.envs.assets import (
    KUKA_FINGER_MAX_OPENING,
    KUKA_FINGER_SIZE,
    lowpoly_kuka_gripper_urdf,
)
from difvar.envs.assets import KUKA_REST_POSE as REST_POSE
from difvar.envs.base import IK_MAX_PASSES, IK_TOLERANCE, Camera, quat_down
from difvar.envs.row import RowEnv
from difvar.envs.row_real_cameras import DEFAULT_CAMERA_VIEW, named_view
from difvar.envs.row_real_objects import OBJECTS, YAWS, object_urdf

# Geometry (metres, robot base at the origin, table top at z = 0).
TIP_HEIGHT = 0.15  # travel height of the tool tip (above the tallest object)
TALLEST_OBJECT = 0.10  # m: the soup can; a travel height must clear it
GRASP_HEIGHT = 0.01  # the tool tip (finger tips) stops this far above the table
LIFT_HEIGHT = 0.20  # tool tip height after lifting
LIFTED_MIN = 0.05  # an object counts as lifted when its bottom is this far above the table
DESCENT_STEP = 0.01
CLOSE_STEP = 0.002
WORKSPACE_LO = np.array([0.40, -0.36])
WORKSPACE_HI = np.array([0.72, 0.36])
ROW_CENTER_LO = np.array([0.50, -0.05])
ROW_CENTER_HI = np.array([0.62, 0.05])
NEAR_RADIUS = 0.06  # only objects this close (horizontally) are checked for a pre-grasp pose
PREGRASP_JITTER = 0.02  # m: pair views of an object draw the tip this far around its centre
NEAR_MISS_MOVES = 2  # a near-miss pair view is at most this many moves from a pre-grasp pose
NEAR_MISS_TURN = 0.2  # ... or, this share of them, the pre-grasp position at the other yaw

# Domain randomization ranges (original domain) and the unseen domain's fixed values; the
# camera's are the camera view's (row_real_cameras).
SPACING_RANGE = (0.155, 0.175)
OFFSET_JITTER = 0.015  # perpendicular (x) offset of each object
ROT_JITTER = math.radians(8.0)
TABLE_HUES = ((0.55, 0.42, 0.30), (0.85, 0.74, 0.58))  # wood-like range (dark, light RGB)
TABLE_TINT = 0.04  # per-channel jitter around the dark-light interpolation
UNSEEN_SPACING = 0.19
UNSEEN_STAGGER = 0.035  # alternate objects move +-x: a zig-zag row
UNSEEN_TABLE = (0.35, 0.42, 0.50, 1.0)  # blue-grey, outside the wood-like range
# aligned_start: the same ranges counted in moves (action_step); the offsets across the row
# (OFFSET_JITTER, under half a move) round to none.
ALIGNED_GAP_MOVES = (5, 6)  # 15 / 18 cm at 3 cm moves (SPACING_RANGE: 15.5-17.5 cm)
UNSEEN_ALIGNED_GAP_MOVES = 7  # 21 cm: wider than any gap in training
UNSEEN_ALIGNED_STAGGER_MOVES = 1  # alternate objects one move +-x: the zig-zag row
ALIGNED_ROW_MARGIN = 0.03  # m: the row's end objects stay this far inside the workspace

MOVES = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.float64)
ACT_ROTATE = 5
N_ACTIONS = 6


class RowRealEnv(RowEnv):
    """The Row-real task. See the module docstring; extra args beyond
    :class:`~difvar.envs.base.CommandEnv`:

    Args:
        action_step: gripper displacement per move action (m).
        camera: fix the camera (disables the camera randomization).
        camera_view: where the camera stands and how training varies it, a name of
            :data:`~difvar.envs.row_real_cameras.CAMERA_VIEWS` (``front``: the world as before;
            ``side``: across the row, opposite the robot; ``high``: steeper).
        second_view: a second camera, another name of ``CAMERA_VIEWS``, drawn from its own
            range every training episode (its unseen pose in the unseen place; ``camera`` fixes
            the first only): the image shows the middle band of the first
            camera's view in its top half and of the second's in its bottom half
            (:meth:`Camera.band`); the ordinal target stays the first camera's. A departure
            from the paper's one camera; ``None`` (the default) = one camera.
        near_miss: share of pair-collection views that are near misses (see
            :meth:`exploration_step`); 0 = the views as before.
        near_miss_turn: share of the near misses drawn as a pre-grasp position at the other
            yaw (kept only where that yaw cannot grasp: mostly the mug and the pudding box);
            the rest are moved 1 to ``NEAR_MISS_MOVES`` moves. Default ``NEAR_MISS_TURN``.
        aligned_start: objects on the action lattice and the gripper starting on it (see the
            module docstring); pair views are drawn on it too. ``False``: the world as before.
        travel_height: height (m) of the tool tip while it moves, above the tallest object
            (``TALLEST_OBJECT``) and below the lift; the grasp descends from there. Lower, the
            gripper over an object and one move beside it differ more in the image.
    """

    intent_names = ("first object", "second object", "third object", "fourth object")
    robot_dim = 3
    stay_action = 0
    workspace_lo = WORKSPACE_LO
    workspace_hi = WORKSPACE_HI

    def __init__(
        self,
        sounds: str = "synthetic",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 40,
        action_step: float = 0.03,
        camera: Camera | None = None,
        camera_view: str = DEFAULT_CAMERA_VIEW,
        second_view: str | None = None,
        near_miss: float = 0.0,
        near_miss_turn: float = NEAR_MISS_TURN,
        aligned_start: bool = False,
        travel_height: float = TIP_HEIGHT,
        **kwargs: Any,
    ) -> None:
        if not TALLEST_OBJECT < travel_height < LIFT_HEIGHT:
            raise ValueError(
                f"travel_height is the tool tip's height while it moves, in "
                f"({TALLEST_OBJECT}, {LIFT_HEIGHT}) m, got {travel_height}"
            )
        self.travel_height = float(travel_height)
        if not 0.0 <= near_miss <= 1.0:
            raise ValueError(f"near_miss is a share of the views, in [0, 1], got {near_miss}")
        if not 0.0 <= near_miss_turn <= 1.0:
            raise ValueError(
                f"near_miss_turn is a share of the near misses, in [0, 1], got {near_miss_turn}"
            )
        self.near_miss = near_miss
        self.near_miss_turn = near_miss_turn
        self._fixed_camera = camera
        self.camera_view = camera_view
        self._view = named_view(camera_view)
        if second_view == camera_view:
            raise ValueError(f"second_view must differ from camera_view ({camera_view!r})")
        self.second_view = second_view
        self._second = named_view(second_view) if second_view else None
        self._second_camera = self._second.centre() if self._second else None
        self._yaw_index = 0
        self._lifted: int | None = None  # object index (not ordinal) held up by the gripper
        self._obj_yaw = np.zeros(4)
        self._lifted_from = np.zeros(2)  # where the lifted object stood on the table
        self._episode_camera = camera or self._view.centre()
        super().__init__(
            sounds=sounds,
            domain=domain,
            image_size=image_size,
            episode_length=episode_length,
            action_step=action_step,
            aligned_start=aligned_start,
            camera=self._episode_camera,
            **kwargs,
        )
        self.action_space = gym.spaces.Discrete(N_ACTIONS)

    # ----------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        c = self.client
        table = c.createVisualShape(
            c.GEOM_BOX, halfExtents=[2.0, 2.0, 0.02], rgbaColor=[0.72, 0.62, 0.48, 1]
        )
        self._table = c.createMultiBody(
            baseMass=0, baseVisualShapeIndex=table, basePosition=[0.5, 0.0, -0.02]
        )
        self.robot = c.loadURDF(lowpoly_kuka_gripper_urdf(), useFixedBase=True)
        links = {
            c.getJointInfo(self.robot, j)[12].decode(): j for j in range(c.getNumJoints(self.robot))
        }
        self._tip_link = links["tool_tip"]
        self._finger_links = [links["finger_l"], links["finger_r"]]
        self._arm_joints = list(range(7))
        for j, q in zip(self._arm_joints, REST_POSE, strict=True):
            c.resetJointState(self.robot, j, q)
        self._obj_ids = [c.loadURDF(object_urdf(spec)) for spec in OBJECTS]
        self._blocks = np.zeros((4, 2))
        # Collision probes shaped like the open fingers (the pre-grasp predictor) and like the
        # region each finger sweeps while closing.
        t, w, h = KUKA_FINGER_SIZE
        reach = KUKA_FINGER_MAX_OPENING + t
        self._probe_finger = c.createMultiBody(
            0,
            c.createCollisionShape(c.GEOM_BOX, halfExtents=[t / 2, w / 2, h / 2]),
            -1,
            [0, 0, -5],
        )
        self._probe_sweep = c.createMultiBody(
            0,
            c.createCollisionShape(c.GEOM_BOX, halfExtents=[reach / 2, w / 2, h / 2]),
            -1,
            [0, 0, -5],
        )
        self._down = quat_down(YAWS[0])
        self._set_fingers(KUKA_FINGER_MAX_OPENING)

    def _current_camera(self) -> Camera:
        return self._episode_camera

    def _view_cameras(self) -> list[Camera]:
        if self._second_camera is None:
            return [self._episode_camera]
        return [self._episode_camera.band(2), self._second_camera.band(2)]

    def _set_fingers(self, q: float) -> None:
        for link in self._finger_links:
            self.client.resetJointState(self.robot, link, q)

    def _reset_scene(self, rng: np.random.Generator) -> None:
        c = self.client
        unseen = self.domain == "unseen"
        if self._fixed_camera is not None:
            self._episode_camera = self._fixed_camera
        elif unseen:
            self._episode_camera = self._view.unseen()
        else:
            self._episode_camera = self._view.sample(rng)
        if self._second is not None:
            self._second_camera = self._second.unseen() if unseen else self._second.sample(rng)
        self.camera = self._episode_camera
        lo, hi = np.asarray(TABLE_HUES[0]), np.asarray(TABLE_HUES[1])
        wood = lo + rng.random() * (hi - lo) + rng.uniform(-TABLE_TINT, TABLE_TINT, 3)
        table = UNSEEN_TABLE if unseen else (*np.clip(wood, 0, 1), 1.0)
        c.changeVisualShape(self._table, -1, rgbaColor=list(table))
        # Objects: a random order along y, spacing and offsets per domain.
        order = rng.permutation(4)
        center = rng.uniform(ROW_CENTER_LO, ROW_CENTER_HI)
        step = self.action_step
        if unseen and self.aligned_start:
            gaps = np.full(3, UNSEEN_ALIGNED_GAP_MOVES * step[1])
            dx = UNSEEN_ALIGNED_STAGGER_MOVES * step[0] * np.array([1, -1, 1, -1])
            self._obj_yaw = np.zeros(4)
        elif unseen:
            gaps = np.full(3, UNSEEN_SPACING)
            dx = UNSEEN_STAGGER * np.array([1, -1, 1, -1])
            self._obj_yaw = np.zeros(4)
        elif self.aligned_start:
            gaps = step[1] * rng.choice(ALIGNED_GAP_MOVES, 3)
            dx = np.zeros(4)
            self._obj_yaw = rng.uniform(-ROT_JITTER, ROT_JITTER, 4)
        else:
            gaps = rng.uniform(*SPACING_RANGE, 3)
            dx = rng.uniform(-OFFSET_JITTER, OFFSET_JITTER, 4)
            self._obj_yaw = rng.uniform(-ROT_JITTER, ROT_JITTER, 4)
        ys = np.r_[0.0, np.cumsum(gaps)]
        ys = ys - ys.mean() + center[1]
        if self.aligned_start:  # the unseen place's wide row is shifted back inside the workspace
            ys -= min(0.0, ys[0] - WORKSPACE_LO[1] - ALIGNED_ROW_MARGIN)
            ys -= max(0.0, ys[-1] - WORKSPACE_HI[1] + ALIGNED_ROW_MARGIN)
        self._blocks = np.zeros((4, 2))
        for slot, k in enumerate(order):
            self._blocks[k] = (center[0] + dx[slot], ys[slot])
        self._lifted = None
        self._lattice_origin = self._blocks[0].copy()
        for k in range(4):
            self._place_object(k)
        uv = self._episode_camera.project(
            np.c_[self._blocks, np.full(4, 0.05)], self.image_size, self.image_size
        )
        self._order = np.argsort(uv[:, 0])
        for j, q in zip(self._arm_joints, REST_POSE, strict=True):
            c.resetJointState(self.robot, j, q)
        self._yaw_index = int(rng.integers(len(YAWS)))
        self._set_fingers(KUKA_FINGER_MAX_OPENING)
        if self.aligned_start:
            cells = self.lattice_points()
            self._move_tip(cells[rng.integers(len(cells))])
        else:
            self._move_tip(rng.uniform(WORKSPACE_LO, WORKSPACE_HI))

    def _view_point(self, xy: np.ndarray) -> np.ndarray:
        """A pair view's tip position ``(2,)`` m: ``xy`` itself, or with ``aligned_start`` the
        lattice point nearest to it inside the workspace (the views the policy can reach)."""
        return self.nearest_lattice_point(xy) if self.aligned_start else xy

    def _place_object(self, k: int, z: float = 0.0) -> None:
        quat = self.client.getQuaternionFromEuler([0.0, 0.0, float(self._obj_yaw[k])])
        self.client.resetBasePositionAndOrientation(
            self._obj_ids[k], [float(self._blocks[k][0]), float(self._blocks[k][1]), z], quat
        )

    # ----------------------------------------------------------------- arm
    @property
    def yaw(self) -> float:
        """Gripper yaw (rad): 0 (fingers close along x) or pi/2 (along y)."""
        return YAWS[self._yaw_index]

    @property
    def lifted_object(self) -> int | None:
        """The object (index into :data:`OBJECTS`) the gripper holds up, or None."""
        return self._lifted

    def teleport(self, xy: np.ndarray, yaw: float | None = None) -> None:
        """Put the tool tip over ``xy`` ``(2,)`` m (clipped to the workspace) at the travel
        height, with gripper ``yaw`` (one of :data:`YAWS`; default: keep it)."""
        if yaw is not None:
            if yaw not in YAWS:
                raise ValueError(f"yaw must be one of {YAWS}, got {yaw}")
            self._yaw_index = YAWS.index(yaw)
        self._move_tip(np.asarray(xy, dtype=np.float64))

    def grasp(self) -> int | None:
        """Do the end-of-episode grasp now (lower, close, lift); returns the lifted object."""
        self._grasp()
        return self._lifted

    def _move_tip(self, xy: np.ndarray, height: float | None = None) -> None:
        """Put the tool tip at ``xy`` (clipped to the workspace) and ``height`` (m; default the
        travel height), by IK."""
        target = np.clip(xy, WORKSPACE_LO, WORKSPACE_HI)
        z = self.travel_height if height is None else height
        self._ik([float(target[0]), float(target[1]), z])
        self._tip = target

    def _ik(self, goal: list[float]) -> None:
        orn = quat_down(self.yaw)
        for _ in range(IK_MAX_PASSES):  # re-solve from the last solution until within tolerance
            q = self.client.calculateInverseKinematics(
                self.robot, self._tip_link, goal, orn, maxNumIterations=50, residualThreshold=1e-5
            )
            for j in self._arm_joints:
                self.client.resetJointState(self.robot, j, q[j])
            if np.linalg.norm(self.tip_position() - goal) < IK_TOLERANCE:
                break

    def _closing_axes(self, yaw: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) unit vectors of the closing axis (finger_l moves along +) and the finger
        width axis, for a gripper yaw."""
        a = self.yaw if yaw is None else yaw
        u = np.array([-math.cos(a), -math.sin(a)])  # gripper x axis, pointing down-rotated
        return u, np.array([-u[1], u[0]])

    # ----------------------------------------------------------------- dynamics
    def _apply_action(self, action: Any) -> None:
        a = int(np.asarray(action).item())
        if not 0 <= a < N_ACTIONS:
            raise ValueError(f"RowRealEnv action must be in [0, {N_ACTIONS}), got {action!r}")
        if self._lifted is None:
            if a == ACT_ROTATE:
                self._yaw_index = 1 - self._yaw_index
                self._move_tip(self._tip)
            elif a:
                target = self._tip + MOVES[a] * self.action_step
                # on the lattice, leaving the workspace does nothing; otherwise the tip is clipped
                if not self.aligned_start or self._inside_workspace(target):
                    self._move_tip(target)
        if self._t + 1 >= self.episode_length and self._lifted is None:
            self._grasp()

    def effect_state(self) -> np.ndarray:
        """The gripper (``action_feedback``): fingertip, yaw, and the object it lifted."""
        lifted = -1.0 if self._lifted is None else float(self._lifted)
        return np.r_[self._tip, self._yaw_index, lifted]

    def _finger_touches(self, link: int) -> set[int]:
        """Objects (indices) the finger link touches now (PyBullet closest points <= 0)."""
        out = set()
        for k, body in enumerate(self._obj_ids):
            if self.client.getClosestPoints(self.robot, body, 0.0, linkIndexA=link):
                out.add(k)
        return out

    def _grasp(self) -> None:
        """Lower, close, lift (the end-of-episode grasp). Sets ``_lifted`` when it holds."""
        self._set_fingers(KUKA_FINGER_MAX_OPENING)
        z, blocked = self.travel_height, False
        while z > GRASP_HEIGHT + 1e-9:
            z_next = max(z - DESCENT_STEP, GRASP_HEIGHT)
            self._ik([float(self._tip[0]), float(self._tip[1]), z_next])
            if any(self._finger_touches(link) for link in self._finger_links):
                self._ik([float(self._tip[0]), float(self._tip[1]), z])  # rest on top
                blocked = True
                break
            z = z_next
        touched: list[set[int]] = [set(), set()]
        q = [KUKA_FINGER_MAX_OPENING, KUKA_FINGER_MAX_OPENING]
        while any(not t and qi > 0 for t, qi in zip(touched, q, strict=True)):
            for i, link in enumerate(self._finger_links):
                if touched[i] or q[i] <= 0:
                    continue
                q[i] = max(q[i] - CLOSE_STEP, 0.0)
                self.client.resetJointState(self.robot, link, q[i])
                touched[i] = self._finger_touches(link)
        held = touched[0] & touched[1]
        # A finger that came down on an object rests on it: the fingers cannot enclose anything
        # to the depth of a secure grasp, whatever they touch while closing.
        secure = not blocked and len(held) == 1 and touched[0] == touched[1]
        self._lifted = next(iter(held)) if secure else None
        self._ik([float(self._tip[0]), float(self._tip[1]), LIFT_HEIGHT])
        if self._lifted is not None:
            k = self._lifted
            self._lifted_from = self._blocks[k].copy()
            self._blocks[k] = self.tip_position()[:2] + (self._blocks[k] - self._tip)
            self._place_object(k, z=LIFT_HEIGHT - z)

    # ----------------------------------------------------------------- pre-grasp prediction
    def _probe_contacts(self, probe: int, xy: np.ndarray, yaw: float) -> set[int]:
        c = self.client
        quat = c.getQuaternionFromEuler([0.0, 0.0, yaw])
        zc = GRASP_HEIGHT + KUKA_FINGER_SIZE[2] / 2
        c.resetBasePositionAndOrientation(probe, [float(xy[0]), float(xy[1]), zc], quat)
        out = {k for k, body in enumerate(self._obj_ids) if c.getClosestPoints(probe, body, 0.0)}
        c.resetBasePositionAndOrientation(probe, [0, 0, -5], [0, 0, 0, 1])
        return out

    def grasp_would_lift(
        self, xy: np.ndarray | None = None, yaw: float | None = None
    ) -> int | None:
        """The object (index) a grasp from the tip at ``xy`` with ``yaw`` would lift, or None.

        Same geometry as :meth:`_grasp`, without moving the arm: the open fingers must come down
        touching nothing, and the region each finger sweeps while closing must touch exactly one
        object, the same for both fingers.
        """
        xy = self._tip if xy is None else np.asarray(xy, dtype=np.float64)
        yaw = self.yaw if yaw is None else yaw
        near = np.linalg.norm(self._blocks - xy, axis=1) < NEAR_RADIUS + 0.1
        if not near.any():
            return None
        u, _ = self._closing_axes(yaw)
        t = KUKA_FINGER_SIZE[0]
        reach = KUKA_FINGER_MAX_OPENING + t
        sweeps = []
        for sign in (1.0, -1.0):
            finger = xy + sign * u * (KUKA_FINGER_MAX_OPENING + t / 2)
            if self._probe_contacts(self._probe_finger, finger, yaw):
                return None
            sweeps.append(self._probe_contacts(self._probe_sweep, xy + sign * u * reach / 2, yaw))
        if len(sweeps[0]) == 1 and sweeps[0] == sweeps[1]:
            return next(iter(sweeps[0]))
        return None

    # ----------------------------------------------------------------- task
    def object_names(self) -> list[str]:
        """Object names in ordinal (image left-to-right) order."""
        return [OBJECTS[k].name for k in self._order]

    def _ordinal(self, k: int) -> int:
        return int(np.flatnonzero(self._order == k)[0])

    def _view_intent(self) -> int:
        if self._lifted is not None:
            return self._ordinal(self._lifted)
        d = np.linalg.norm(self._blocks - self._tip, axis=1)
        k = int(np.argmin(d))
        if d[k] < NEAR_RADIUS and self.grasp_would_lift() == k:
            return self._ordinal(k)
        return self.empty_intent

    def _robot_state(self) -> np.ndarray:
        xy = 2 * (self._tip - WORKSPACE_LO) / (WORKSPACE_HI - WORKSPACE_LO) - 1
        return np.r_[xy, 1.0 if self._yaw_index else -1.0]

    def _target_index(self) -> int:
        return int(self._order[self._goal])

    def _is_success(self) -> bool:
        return self._lifted is not None and self._lifted == self._target_index()

    def _task_reward(self) -> float:
        """Hand-tuned reward (E2E / Oracle only): 1 in a pre-grasp pose of the target (or with
        it lifted), else minus the distance to it (m) and 0.1 for a yaw it cannot be grasped
        with."""
        if self._view_intent() == self._goal:
            return 1.0
        k = self._target_index()
        d = float(np.linalg.norm(self._blocks[k] - self._tip))
        return -d - (0.1 if self.yaw not in OBJECTS[k].pregrasp_yaws else 0.0)

    def oracle_action(self) -> int:
        """The scripted solver (privileged state): greedy to the target, then the right yaw."""
        k = self._target_index()
        delta = self._blocks[k] - self._tip
        cells = np.abs(delta) / self.action_step
        if np.max(cells) > 0.5:
            axis = int(np.argmax(cells))
            return (1 if delta[0] > 0 else 2) if axis == 0 else (3 if delta[1] > 0 else 4)
        if self.grasp_would_lift() == k:
            return 0
        other = YAWS[1 - self._yaw_index]
        return ACT_ROTATE if self.grasp_would_lift(yaw=other) == k else 0

    # ----------------------------------------------------------------- pair collection
    def exploration_step(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Teleport for pair collection, view intent uniform over the 4 objects + empty.

        An object's views: a pre-grasp pose of it (position and yaw from which the grasp lifts
        it) or, one time in four, the object lifted in the gripper. Empty views: anywhere, or
        near an object in a pose the grasp fails from. With ``near_miss`` > 0, that share of
        the views is drawn first as a *near miss*: a pre-grasp pose of a random object moved
        1 to ``NEAR_MISS_MOVES`` moves along one axis, or turned to the other yaw, where the
        grasp fails (empty) — the views a policy ends in one move short of its goal, which
        Dif-VAR must not pay for.
        """
        self._put_back()
        self._set_fingers(KUKA_FINGER_MAX_OPENING)
        if self.near_miss > 0 and rng.random() < self.near_miss:
            near = self._near_miss_view(rng)
            if near is not None:
                return near
        label = int(rng.integers(self.n_intents + 1))
        if label < self.n_intents:
            k = int(self._order[label])
            if rng.random() < 0.25:
                self._yaw_index = YAWS.index(OBJECTS[k].pregrasp_yaws[0])
                self._move_tip(self._blocks[k])
                self._grasp()
                if self._lifted == k:
                    return self._observe()
                self._release()
            for _ in range(20):
                xy = self._draw_grasp_pose(k, rng)
                if xy is not None:
                    self._move_tip(xy)
                    return self._observe()
        for _ in range(20):
            self._yaw_index = int(rng.integers(len(YAWS)))
            if rng.random() < 0.5:
                xy = rng.uniform(WORKSPACE_LO, WORKSPACE_HI)
            else:
                xy = self._blocks[int(rng.integers(4))] + rng.uniform(-0.04, 0.04, 2)
            self._move_tip(self._view_point(xy))
            if self._view_intent() == self.empty_intent:
                break
        return self._observe()

    def _draw_grasp_pose(self, k: int, rng: np.random.Generator) -> np.ndarray | None:
        """One draw of a pre-grasp pose of object ``k``: a random yaw (set) and a tip position
        ``(2,)`` m within ``PREGRASP_JITTER`` of its centre, or ``None`` if the grasp from
        there would not lift it."""
        self._yaw_index = int(rng.integers(len(YAWS)))
        xy = self._view_point(self._blocks[k] + rng.uniform(-PREGRASP_JITTER, PREGRASP_JITTER, 2))
        return xy if self.grasp_would_lift(xy) == k else None

    def _near_miss_view(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
        """An empty view one to ``NEAR_MISS_MOVES`` moves (or one turn) from a pre-grasp pose
        of a random object; ``None`` if 20 draws found none."""
        for _ in range(20):
            xy = self._draw_grasp_pose(int(rng.integers(4)), rng)
            if xy is None:
                continue
            if rng.random() < self.near_miss_turn:
                self._yaw_index = 1 - self._yaw_index
            else:
                moves = int(rng.integers(1, NEAR_MISS_MOVES + 1))
                xy = xy + MOVES[int(rng.integers(1, 5))] * self.action_step * moves
            self._move_tip(self._view_point(xy))
            if self._view_intent() == self.empty_intent:
                return self._observe()
        return None

    def _put_back(self) -> None:
        """A lifted object back on the table where it stood before the grasp."""
        if self._lifted is not None:
            k = self._lifted
            self._lifted = None
            self._blocks[k] = self._lifted_from
            self._place_object(k)

    def _release(self) -> None:
        """Put a held object back where it was and raise the open gripper to travel height."""
        self._put_back()
        self._set_fingers(KUKA_FINGER_MAX_OPENING)
        self._move_tip(self._tip)


__all__ = ["OBJECTS", "RowRealEnv"]

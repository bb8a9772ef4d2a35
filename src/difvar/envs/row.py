"""Row (paper App. B.1): a Kuka iiwa moves its gripper above the n-th of four blocks in a row.

Studied from the authors' environment, rebuilt for speed:

* four identical blocks lie in a line at a random place on the table; the target is the n-th
  block from the left *in the camera image* (ordinal, so the robot must reason spatially);
* a fixed camera at the side sees gripper and blocks from a distorted angle;
* the gripper moves in the horizontal plane at a fixed height; joints are set by inverse
  kinematics (the arm is kinematic: nothing in Row needs contact dynamics);
* when the gripper is above a block the env emits that block's sound S_t, otherwise none (the
  empty intent); success = the gripper is above the target block at the end of the episode.

Action and horizon (our choice, see docs/design.md): 5 discrete actions (stay, +x, -x, +y, -y); a
move is ``action_step`` = (5.5 cm, 11 cm): half the block spacing across the row, the block
spacing along it. ``episode_length`` = 20 steps. The gripper starts on the lattice of those steps
that passes through the block centres (``aligned_start``), and a move that would leave the
workspace is a no-op, so every reachable cell is either exactly above a block or clearly not: 5.5
cm off the row, or beyond its ends. Two earlier designs failed on this point: 5 cm steps from a
random start put the cell above a block up to 3.5 cm off-centre and its empty neighbour 4-5 cm
away (one pixel at 64 px), and 5.5 cm steps along the row put cells midway between two blocks,
which Dif-VAR sees as "above a block" (image reward ~0.5), so the greedy policy parked there. Any
start is at most 10 moves from any block (8 measured over 100 resets), so 20 steps leave room to
arrive and stay. The authors' 2 cm x 100 steps needs ~3M steps of PPO.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from difvar.envs.assets import KUKA_REST_POSE, lowpoly_kuka_urdf
from difvar.envs.base import Camera, CommandEnv, quat_down, solve_ik

# Geometry (metres, robot base at the origin, table top at z = 0).
BLOCK_SIZE = 0.05
BLOCK_SPACING = 0.11
TIP_HEIGHT = 0.13
WORKSPACE_LO = np.array([0.40, -0.30])
WORKSPACE_HI = np.array([0.72, 0.30])
ROW_CENTER_LO = np.array([0.47, -0.11])
ROW_CENTER_HI = np.array([0.64, 0.11])
ABOVE_RADIUS = 0.04
MOVES = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.float64)


class RowEnv(CommandEnv):
    """The Row task. See the module docstring; extra args beyond :class:`CommandEnv`:

    Args:
        action_step: gripper displacement per move action (m): one value for both axes, or
            ``(x, y)`` (default: half the block spacing across the row, the spacing along it).
        above_radius: horizontal distance (m) within which the gripper is "above" a block.
        aligned_start: start the gripper on the action lattice through the block centres
            (``False``: anywhere in the workspace, so block centres may fall between cells).
        camera: override the side camera.
    """

    intent_names = ("first block", "second block", "third block", "fourth block")
    robot_dim = 2
    stay_action = 0
    workspace_lo = WORKSPACE_LO  # m: the tip's reach (x, y); the lattice methods keep inside it
    workspace_hi = WORKSPACE_HI

    def __init__(
        self,
        sounds: str = "wordset",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 20,
        action_step: float | tuple[float, float] = (BLOCK_SPACING / 2, BLOCK_SPACING),
        above_radius: float = ABOVE_RADIUS,
        aligned_start: bool = True,
        camera: Camera | None = None,
        **kwargs: Any,
    ) -> None:
        step = np.broadcast_to(np.asarray(action_step, dtype=np.float64), (2,)).copy()
        if not np.all(step > 0):
            raise ValueError(f"RowEnv action_step must be > 0 m per axis, got {action_step}")
        self.action_step = step
        self.above_radius = float(above_radius)
        self.aligned_start = bool(aligned_start)
        self.camera = camera or Camera(eye=(0.95, -0.42, 0.78), target=(0.52, 0.0, 0.0), fov=50.0)
        self.action_space = gym.spaces.Discrete(len(MOVES))
        self._tip = np.zeros(2)
        self._blocks = np.zeros((4, 2))
        self._lattice_origin = np.zeros(2)  # a block centre as placed at reset
        self._order = np.arange(4)
        super().__init__(sounds, domain, image_size, episode_length, **kwargs)

    # ----------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        c = self.client
        # One large table top fills the view: each covered pixel costs TinyRenderer time, so
        # no floor is drawn behind it (a floor would double the fill cost).
        table = c.createVisualShape(
            c.GEOM_BOX, halfExtents=[2.0, 2.0, 0.02], rgbaColor=[0.72, 0.62, 0.48, 1]
        )
        c.createMultiBody(baseMass=0, baseVisualShapeIndex=table, basePosition=[0.5, 0.0, -0.02])
        self.robot = c.loadURDF(lowpoly_kuka_urdf(), useFixedBase=True)
        self._tip_link = c.getNumJoints(self.robot) - 1
        self._arm_joints = list(range(7))
        for j, q in zip(self._arm_joints, KUKA_REST_POSE, strict=False):
            c.resetJointState(self.robot, j, q)
        vis = c.createVisualShape(
            c.GEOM_BOX, halfExtents=[BLOCK_SIZE / 2] * 3, rgbaColor=[0.85, 0.15, 0.12, 1]
        )
        self._block_ids = [
            c.createMultiBody(
                baseMass=0, baseVisualShapeIndex=vis, basePosition=[0.5, 0, BLOCK_SIZE / 2]
            )
            for _ in range(4)
        ]
        self._down = quat_down(0.0)

    def _reset_scene(self, rng: np.random.Generator) -> None:
        center = rng.uniform(ROW_CENTER_LO, ROW_CENTER_HI)
        offsets = (np.arange(4) - 1.5) * BLOCK_SPACING
        self._blocks = np.c_[np.full(4, center[0]), center[1] + offsets]
        self._lattice_origin = self._blocks[0].copy()
        for bid, xy in zip(self._block_ids, self._blocks, strict=False):
            self.client.resetBasePositionAndOrientation(
                bid, [xy[0], xy[1], BLOCK_SIZE / 2], [0, 0, 0, 1]
            )
        # Ordinal order = left to right in the camera image.
        cam = self._current_camera()
        uv = cam.project(
            np.c_[self._blocks, np.full(4, BLOCK_SIZE / 2)], self.image_size, self.image_size
        )
        self._order = np.argsort(uv[:, 0])
        for j, q in zip(self._arm_joints, KUKA_REST_POSE, strict=False):
            self.client.resetJointState(self.robot, j, q)
        if self.aligned_start:
            cells = self.lattice_points()
            self._move_tip(cells[rng.integers(len(cells))])
        else:
            self._move_tip(rng.uniform(WORKSPACE_LO, WORKSPACE_HI))

    def _lattice_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """The first and last cell indices ``(2,)`` of the action lattice through
        ``_lattice_origin`` that lie inside the workspace, per axis."""
        step, origin = self.action_step, self._lattice_origin
        lo = np.ceil((self.workspace_lo - origin) / step - 1e-9)
        hi = np.floor((self.workspace_hi - origin) / step + 1e-9)
        return lo, hi

    def lattice_points(self) -> np.ndarray:
        """Workspace points on the action lattice through the block centres, ``(K, 2)`` m."""
        lo, hi = self._lattice_cells()
        ii, jj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        return self._lattice_origin + self.action_step * np.c_[ii.ravel(), jj.ravel()]

    def nearest_lattice_point(self, xy: np.ndarray) -> np.ndarray:
        """The lattice point inside the workspace nearest to ``xy`` ``(2,)`` m."""
        lo, hi = self._lattice_cells()
        cells = np.clip(np.round((xy - self._lattice_origin) / self.action_step), lo, hi)
        return self._lattice_origin + self.action_step * cells

    def _inside_workspace(self, xy: np.ndarray) -> bool:
        """Whether ``xy`` ``(2,)`` m lies in the workspace (a move there keeps the lattice)."""
        return bool(
            np.all(xy >= self.workspace_lo - 1e-9) and np.all(xy <= self.workspace_hi + 1e-9)
        )

    def _move_tip(self, xy: np.ndarray) -> None:
        """Put the gripper tip at ``xy`` (clipped to the workspace) at the fixed height, by IK."""
        target = np.clip(xy, WORKSPACE_LO, WORKSPACE_HI)
        goal = [float(target[0]), float(target[1]), TIP_HEIGHT]
        solve_ik(self.client, self.robot, self._tip_link, self._arm_joints, goal, self._down)
        self._tip = target

    # ----------------------------------------------------------------- dynamics
    def _apply_action(self, action: Any) -> None:
        a = int(np.asarray(action).item())
        if not 0 <= a < len(MOVES):
            raise ValueError(f"RowEnv action must be in [0, {len(MOVES)}), got {action!r}")
        if a:
            target = self._tip + MOVES[a] * self.action_step
            # Leaving the workspace is a no-op (clipping would move the gripper off the lattice).
            if self._inside_workspace(target):
                self._move_tip(target)

    def effect_state(self) -> np.ndarray:
        """The gripper's tip (``action_feedback``): a move out of the workspace did nothing."""
        return np.asarray(self._tip, dtype=np.float64).copy()

    def exploration_step(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Teleport the gripper: above a random block (60 %), else anywhere in the workspace."""
        if rng.random() < 0.6:
            k = int(rng.integers(4))
            r = self.above_radius * np.sqrt(rng.random()) * 0.95
            ang = rng.uniform(0, 2 * np.pi)
            self._move_tip(self._blocks[k] + r * np.array([np.cos(ang), np.sin(ang)]))
        else:
            self._move_tip(rng.uniform(WORKSPACE_LO, WORKSPACE_HI))
        return self._observe()

    # ----------------------------------------------------------------- task
    def tip_position(self) -> np.ndarray:
        """Actual tool-tip position (forward kinematics), ``(3,)`` metres."""
        return np.array(
            self.client.getLinkState(self.robot, self._tip_link, computeForwardKinematics=True)[4]
        )

    @property
    def gripper_xy(self) -> np.ndarray:
        """Commanded gripper point ``(2,)`` m (x, y at the travel height; the arm follows it by
        IK, see :meth:`tip_position`)."""
        return self._tip.copy()

    def object_positions(self) -> np.ndarray:
        """Block (object) centres in their own index order, not the ordinal one, ``(4, 2)`` m."""
        return self._blocks.copy()

    def block_positions(self) -> np.ndarray:
        """Block centres in ordinal (image left-to-right) order, ``(4, 2)`` metres."""
        return self._blocks[self._order]

    def _view_intent(self) -> int:
        d = np.linalg.norm(self.block_positions() - self._tip, axis=1)
        k = int(np.argmin(d))
        return k if d[k] < self.above_radius else self.empty_intent

    def _robot_state(self) -> np.ndarray:
        return 2 * (self._tip - WORKSPACE_LO) / (WORKSPACE_HI - WORKSPACE_LO) - 1

    def _task_reward(self) -> float:
        """Hand-tuned reward (E2E / Oracle only): 1 above the target, else minus the distance."""
        d = float(np.linalg.norm(self.block_positions()[self._goal] - self._tip))
        return 1.0 if d < self.above_radius else -d

    def _is_success(self) -> bool:
        return self._view_intent() == self._goal

    def oracle_action(self) -> int:
        """The scripted solver's move (privileged state): greedy towards the target block."""
        delta = self.block_positions()[self._goal] - self._tip
        if np.linalg.norm(delta) < self.above_radius * 0.6:
            return 0
        cells = np.abs(delta) / self.action_step
        axis = int(np.argmax(cells))
        if cells[axis] < 0.5:
            return 0
        return (1 if delta[0] > 0 else 2) if axis == 0 else (3 if delta[1] > 0 else 4)

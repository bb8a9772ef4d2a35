"""The Home world's constants and the pieces a living room is made of.

The floor plans and domains, the agent's conventions (iTHOR's: moves of 0.25 m, turns of 45 deg,
a 90 deg camera at 1.35 m pitched 10 deg down, 1.5 m visibility), the local occupancy grid of the
robot state, the actions, intents and task reward, and :class:`Part` (one coloured primitive of a
room, world frame, metres) with :class:`FloorPlan` (a generated room) and the helpers that build
and place parts from a piece's local frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

HOME_SEED = 20_230_000
ALL_PLANS = tuple(range(201, 231))
DOMAIN_PLANS: dict[str, tuple[int, ...]] = {
    "original": tuple(range(201, 221)),
    "unseen": tuple(range(226, 231)),
}
UNSEEN_PLANS = frozenset(DOMAIN_PLANS["unseen"])

# Agent (iTHOR conventions).
GRID = 0.25  # MoveAhead/Back/Left/Right step (m)
N_HEADINGS = 8  # RotateLeft/Right by 45 deg
AGENT_RADIUS = 0.2
CAMERA_HEIGHT = 1.35
CAMERA_PITCH = math.radians(10.0)
CAMERA_FOV = 90.0
CAMERA_NEAR = 0.05
VIEW_DISTANCE = 1.5  # iTHOR's visibility / interaction distance (m)
VIS_SHRINK = 0.7  # visibility points: part corners pulled towards the part centre

# Local occupancy grid (robot state).
LOCAL_GRID = 9
OCC_FLIP_P = 0.05
OCC_NOISE_STD = 0.1
OCC_RES = 0.05  # resolution of the floor occupancy maps (m)

WALL_HEIGHT = 2.6
WALL_T = 0.05
RUG_SIZE = (2.0, 1.4)
MIN_REACHABLE_CELLS = 20

MOVE_AHEAD, MOVE_BACK, MOVE_LEFT, MOVE_RIGHT, ROTATE_LEFT, ROTATE_RIGHT = range(6)
TOGGLE_ON, TOGGLE_OFF = 6, 7
ACTION_NAMES = (
    "MoveAhead",
    "MoveBack",
    "MoveLeft",
    "MoveRight",
    "RotateLeft",
    "RotateRight",
    "ToggleOn",
    "ToggleOff",
)
# Direction of each move action relative to the heading, in multiples of 45 deg.
MOVE_OFFSETS = {MOVE_AHEAD: 0, MOVE_BACK: 4, MOVE_LEFT: 2, MOVE_RIGHT: -2}

LAMP_ON, LAMP_OFF, TV_ON, TV_OFF, FIND_PILLOW = range(5)
TASK_OBJECTS = ("lamp", "tv", "pillow")
# The hand-tuned task reward (E2E / Oracle only): 1 on success, else these.
REWARD_TARGET_IN_VIEW = 0.1  # the target object is in view: toggle it now
REWARD_STEP = -0.01  # any other step

SHADE_ON_RGBA = (1.0, 0.95, 0.55, 1.0)
SCREEN_ON_RGBA = (0.35, 0.75, 1.0, 1.0)
SCREEN_OFF_RGBA = (0.04, 0.04, 0.05, 1.0)

RGBA = tuple[float, float, float, float]
Rect = tuple[float, float, float, float]


@dataclass(frozen=True)
class Part:
    """One primitive of a room (world frame, metres).

    Attributes:
        shape: ``box`` (``size`` = full extents), ``cylinder`` (``size`` = radius, height, -)
            or ``sphere`` (``size`` = radius, -, -); ``center`` is the primitive's centre.
        obj: task object it belongs to (``lamp``, ``tv``, ``pillow``) or ``""``.
        role: ``shade`` / ``screen`` (recoloured by the on/off state), ``pillow`` (visibility),
            or ``""``.
        solid: blocks the agent (rugs, paintings and wall decorations do not).
    """

    shape: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rgba: RGBA
    obj: str = ""
    role: str = ""
    solid: bool = True

    def footprint(self) -> Rect:
        x, y, _ = self.center
        if self.shape == "box":
            hx, hy = self.size[0] / 2, self.size[1] / 2
        else:
            hx = hy = self.size[0]
        return (x - hx, x + hx, y - hy, y + hy)

    def visibility_points(self) -> np.ndarray:
        """The centre and the 8 shrunk corners of the part's bounding box, ``(9, 3)``."""
        c = np.asarray(self.center)
        if self.shape == "box":
            half = np.asarray(self.size) / 2
        elif self.shape == "cylinder":
            half = np.array([self.size[0], self.size[0], self.size[1] / 2]) / math.sqrt(2)
        else:
            half = np.full(3, self.size[0] / math.sqrt(3))
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return np.vstack([c, c + VIS_SHRINK * signs * half])


@dataclass
class FloorPlan:
    """A generated living room: size, finishes, parts, and the agent's start region."""

    plan: int
    width: float  # x extent (m)
    depth: float  # y extent (m)
    floor_rgba: RGBA
    wall_rgba: RGBA
    ceiling_rgba: RGBA
    parts: list[Part] = field(default_factory=list)
    arrangement: str = ""
    styles: dict[str, str] = field(default_factory=dict)
    # Filled by the analysis (:func:`floor_plan`): reachable lattice points ``(n, 2)`` and, per
    # task object, which (point, heading) poses see it ``(n, N_HEADINGS)``.
    cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    visible: dict[str, np.ndarray] = field(default_factory=dict)

    def solid_rects(self) -> list[Rect]:
        return [p.footprint() for p in self.parts if p.solid]


def rotate_quarters(u: float, v: float, quarter: int) -> tuple[float, float]:
    for _ in range(quarter % 4):
        u, v = -v, u
    return u, v


def place_parts(parts: list[Part], origin: tuple[float, float], quarter: int) -> list[Part]:
    """Move parts from a piece's local frame (x across, y forward, z up) into the room."""
    out = []
    for p_ in parts:
        u, v = rotate_quarters(p_.center[0], p_.center[1], quarter)
        size = p_.size
        if p_.shape == "box" and quarter % 2:
            size = (size[1], size[0], size[2])
        out.append(
            Part(
                p_.shape,
                (origin[0] + u, origin[1] + v, p_.center[2]),
                size,
                p_.rgba,
                p_.obj,
                p_.role,
                p_.solid,
            )
        )
    return out


def box_part(
    x: float, y: float, z0: float, w: float, d: float, h: float, rgba: RGBA, **kw: Any
) -> Part:
    """A box from its footprint centre (x, y), bottom z0 and extents (local frame)."""
    return Part("box", (x, y, z0 + h / 2), (w, d, h), rgba, **kw)


def cyl_part(x: float, y: float, z0: float, r: float, h: float, rgba: RGBA, **kw: Any) -> Part:
    return Part("cylinder", (x, y, z0 + h / 2), (r, h, 0.0), rgba, **kw)


def sphere_part(x: float, y: float, z: float, r: float, rgba: RGBA, **kw: Any) -> Part:
    return Part("sphere", (x, y, z), (r, 0.0, 0.0), rgba, **kw)


def shaded(rgba: RGBA, k: float) -> RGBA:
    return (min(1.0, rgba[0] * k), min(1.0, rgba[1] * k), min(1.0, rgba[2] * k), 1.0)

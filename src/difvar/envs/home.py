"""Home (paper App. B.4; AI2-THOR's iTHOR living rooms in the paper): a mobile robot in
procedurally generated living rooms switches a floor lamp or a TV on or off, or finds a pillow.

AI2-THOR cannot run here (it downloads a Unity build and renders on a GPU), so difvar generates
its own living rooms from primitives, rendered by PyBullet's TinyRenderer:

* floor plans 201-230, each generated from a fixed seed (:func:`floor_plan`): a room of 4-5 m x
  3.5-4.5 m with a floor lamp, a TV on a TV unit, a sofa with pillows, a coffee table, side
  tables and decorations (plants, shelves, rugs, paintings, vases, ...). Plans 201-220 are the
  ``original`` domain (train and test, as in the paper); plans 226-230 are the ``unseen`` domain:
  they use furniture styles, decorations, wall and floor finishes and a room arrangement that no
  original plan uses (plans 221-225 are spare, available through ``floor_plans=``);
* the agent follows the authors' iTHOR env: discrete MoveAhead / MoveBack / MoveLeft / MoveRight
  (0.25 m), RotateLeft / RotateRight (45 deg), ToggleOn / ToggleOff acting on the task object in
  view; an RGB camera with a 90 deg field of view at 1.35 m, pitched 10 deg down; objects count as
  "in view" as iTHOR's "visible": some visibility point of the object inside the camera frustum,
  within 1.5 m (the interaction distance) and not occluded (ray test);
* robot state M_t: a 9 x 9 local occupancy grid (0.25 m cells, +1 occupied, -1 free), centred on
  the agent and rotated with its heading, with noise (cells flip with probability 0.05 and get
  Gaussian noise of std 0.1), flattened to 81 values in [-1, 1];
* intents: floor lamp on, floor lamp off, TV on, TV off, find pillow. The task object starts in
  the opposite state (for "find pillow": no pillow in view). Success when the target state is
  reached at any step (the episode terminates then); "find pillow": a pillow in view (close);
* current sound S_t, as in the authors' code: non-empty only when exactly one task object (type:
  the floor lamp, the TV, the pillows) is in view; it is the intent that object's state shows
  (lamp lit: "lamp on", lamp dark: "lamp off", likewise the TV; a pillow: "find pillow").

Episode length 50 (paper).
"""

from __future__ import annotations

import functools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np

from difvar.envs.base import Camera, CommandEnv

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

SHADE_ON_RGBA = (1.0, 0.95, 0.55, 1.0)
SCREEN_ON_RGBA = (0.35, 0.75, 1.0, 1.0)
SCREEN_OFF_RGBA = (0.04, 0.04, 0.05, 1.0)

RGBA = tuple[float, float, float, float]
Rect = tuple[float, float, float, float]
T = TypeVar("T")


# ============================================================================ floor plans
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


def _rot(u: float, v: float, quarter: int) -> tuple[float, float]:
    for _ in range(quarter % 4):
        u, v = -v, u
    return u, v


def _place(parts: list[Part], origin: tuple[float, float], quarter: int) -> list[Part]:
    """Move parts from a piece's local frame (x across, y forward, z up) into the room."""
    out = []
    for p_ in parts:
        u, v = _rot(p_.center[0], p_.center[1], quarter)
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


def _box(
    x: float, y: float, z0: float, w: float, d: float, h: float, rgba: RGBA, **kw: Any
) -> Part:
    """A box from its footprint centre (x, y), bottom z0 and extents (local frame)."""
    return Part("box", (x, y, z0 + h / 2), (w, d, h), rgba, **kw)


def _cyl(x: float, y: float, z0: float, r: float, h: float, rgba: RGBA, **kw: Any) -> Part:
    return Part("cylinder", (x, y, z0 + h / 2), (r, h, 0.0), rgba, **kw)


def _sphere(x: float, y: float, z: float, r: float, rgba: RGBA, **kw: Any) -> Part:
    return Part("sphere", (x, y, z), (r, 0.0, 0.0), rgba, **kw)


def _shade(rgba: RGBA, k: float) -> RGBA:
    return (min(1.0, rgba[0] * k), min(1.0, rgba[1] * k), min(1.0, rgba[2] * k), 1.0)


# ---------------------------------------------------------------- furniture (local frames)
# Each builder returns (parts, width, depth): the piece's back edge lies on y = 0, its front
# faces +y, it is centred on x = 0.
Piece = tuple[list[Part], float, float]

FABRICS_TRAIN: tuple[RGBA, ...] = (
    (0.45, 0.30, 0.25, 1),
    (0.35, 0.40, 0.50, 1),
    (0.55, 0.55, 0.52, 1),
    (0.30, 0.42, 0.35, 1),
    (0.60, 0.48, 0.35, 1),
)
FABRICS_UNSEEN: tuple[RGBA, ...] = ((0.62, 0.18, 0.22, 1), (0.85, 0.80, 0.62, 1))
WOODS_TRAIN: tuple[RGBA, ...] = (
    (0.55, 0.38, 0.22, 1),
    (0.70, 0.55, 0.38, 1),
    (0.30, 0.22, 0.15, 1),
)
WOODS_UNSEEN: tuple[RGBA, ...] = ((0.92, 0.92, 0.94, 1), (0.18, 0.18, 0.20, 1))
PILLOW_COLORS: tuple[RGBA, ...] = (
    (0.90, 0.75, 0.20, 1),
    (0.85, 0.35, 0.30, 1),
    (0.30, 0.60, 0.85, 1),
    (0.95, 0.95, 0.90, 1),
    (0.55, 0.80, 0.40, 1),
)
SHADES_OFF: tuple[RGBA, ...] = ((0.80, 0.76, 0.66, 1), (0.70, 0.70, 0.72, 1), (0.62, 0.55, 0.46, 1))


def sofa(style: str, fabric: RGBA, pillow_colors: list[RGBA], wood: RGBA) -> Piece:
    """A sofa (seat, back, arms by style) with 2-3 pillows leaning on the back."""
    w, d = (2.0, 0.9) if style != "loveseat" else (1.5, 0.85)
    seat_h = 0.42
    back_h, arm_h, arm_w = {
        "classic": (0.85, 0.62, 0.18),
        "modern": (0.72, 0.52, 0.12),
        "bench": (0.70, 0.0, 0.0),
        "chesterfield": (0.80, 0.80, 0.22),
        "loveseat": (0.82, 0.60, 0.16),
    }[style]
    parts = [
        _box(0, d / 2 + 0.05, 0.1, w - 2 * arm_w, d - 0.1, seat_h - 0.1, fabric),
        _box(0, 0.11, 0.1, w, 0.22, back_h - 0.1, _shade(fabric, 0.85)),
    ]
    legs = 0.1
    parts.append(_box(0, d / 2, 0.0, w - 0.1, d - 0.1, legs, wood))
    if arm_w:
        for sx in (-1, 1):
            parts.append(
                _box(
                    sx * (w / 2 - arm_w / 2), d / 2, 0.1, arm_w, d, arm_h - 0.1, _shade(fabric, 0.9)
                )
            )
    n = len(pillow_colors)
    inner = w - 2 * arm_w
    for k, col in enumerate(pillow_colors):
        x = (k - (n - 1) / 2) * inner / (n + 0.3)
        parts.append(_box(x, 0.30, seat_h, 0.40, 0.14, 0.38, col, obj="pillow", role="pillow"))
    return parts, w, d


def tv_unit(style: str, wood: RGBA) -> Piece:
    """A TV on a unit: a low cabinet, a stand with legs, or wall-mounted above a console."""
    w, d = 1.3, 0.42
    parts: list[Part] = []
    if style == "cabinet":
        parts.append(_box(0, d / 2, 0.0, w, d, 0.5, wood))
        screen_z0 = 0.55
        parts.append(_box(0, 0.2, 0.5, 0.3, 0.15, 0.05, (0.1, 0.1, 0.1, 1)))
    elif style == "legs":
        parts.append(_box(0, d / 2, 0.45, w, d, 0.06, wood))
        for sx in (-1, 1):
            for sy in (0.05, d - 0.05):
                parts.append(_box(sx * (w / 2 - 0.05), sy, 0.0, 0.05, 0.05, 0.45, wood))
        screen_z0 = 0.56
        parts.append(_box(0, 0.2, 0.51, 0.3, 0.15, 0.05, (0.1, 0.1, 0.1, 1)))
    else:  # "mounted": TV on the wall above a long low console
        parts.append(_box(0, d / 2, 0.0, w + 0.3, d, 0.35, wood))
        screen_z0 = 0.85
    tv_w, tv_h = 1.1, 0.64
    parts.append(_box(0, 0.18, screen_z0, tv_w, 0.06, tv_h, (0.08, 0.08, 0.09, 1), obj="tv"))
    parts.append(
        _box(
            0,
            0.215,
            screen_z0 + 0.04,
            tv_w - 0.08,
            0.012,
            tv_h - 0.08,
            SCREEN_OFF_RGBA,
            obj="tv",
            role="screen",
        )
    )
    return parts, w if style != "mounted" else w + 0.3, d


def floor_lamp(style: str, shade_off: RGBA, metal: RGBA) -> Piece:
    """A floor lamp: base, pole and a shade (drum, tall drum or globe by style)."""
    parts = [
        _cyl(0, 0.2, 0.0, 0.17, 0.04, metal),
        _cyl(0, 0.2, 0.04, 0.02, 1.32, metal),
    ]
    if style == "drum":
        parts.append(_cyl(0, 0.2, 1.30, 0.22, 0.30, shade_off, obj="lamp", role="shade"))
    elif style == "tall":
        parts.append(_cyl(0, 0.2, 1.25, 0.16, 0.42, shade_off, obj="lamp", role="shade"))
    else:  # "globe"
        parts.append(_sphere(0, 0.2, 1.50, 0.21, shade_off, obj="lamp", role="shade"))
    return parts, 0.4, 0.4


def coffee_table(style: str, wood: RGBA) -> Piece:
    if style == "round":
        return (
            [_cyl(0, 0.4, 0.0, 0.06, 0.38, wood), _cyl(0, 0.4, 0.38, 0.42, 0.04, wood)],
            0.84,
            0.8,
        )
    if style == "block":
        return [_box(0, 0.3, 0.0, 1.0, 0.6, 0.40, wood)], 1.0, 0.6
    parts = [_box(0, 0.3, 0.38, 1.1, 0.6, 0.05, wood)]
    for sx in (-1, 1):
        for sy in (0.06, 0.54):
            parts.append(_box(sx * 0.5, sy, 0.0, 0.05, 0.05, 0.38, _shade(wood, 0.8)))
    return parts, 1.1, 0.6


def side_table(wood: RGBA, top: list[Part]) -> Piece:
    return [_box(0, 0.23, 0.0, 0.46, 0.46, 0.55, wood), *top], 0.46, 0.46


def armchair(style: str, fabric: RGBA) -> Piece:
    w, d = 0.85, 0.85
    arm = 0.14 if style != "bench" else 0.0
    parts = [
        _box(0, d / 2 + 0.05, 0.0, w - 2 * arm, d - 0.1, 0.42, fabric),
        _box(0, 0.1, 0.0, w, 0.2, 0.85, _shade(fabric, 0.85)),
    ]
    if arm:
        for sx in (-1, 1):
            parts.append(_box(sx * (w / 2 - arm / 2), d / 2, 0.0, arm, d, 0.6, _shade(fabric, 0.9)))
    return parts, w, d


def decoration(kind: str, rng: np.random.Generator) -> Piece:
    """Floor-standing decorations (training kinds, then the unseen-only kinds)."""
    if kind == "plant":
        pot = (0.55, 0.30, 0.20, 1)
        leaf = (0.20, 0.50 + 0.2 * rng.random(), 0.20, 1)
        return [_cyl(0, 0.2, 0.0, 0.16, 0.32, pot), _sphere(0, 0.2, 0.62, 0.30, leaf)], 0.45, 0.45
    if kind == "bookshelf":
        wood = WOODS_TRAIN[int(rng.integers(len(WOODS_TRAIN)))]
        parts = [_box(0, 0.17, 0.0, 0.9, 0.34, 1.7, wood)]
        for k in range(3):
            col = (0.3 + 0.6 * rng.random(), 0.2 + 0.5 * rng.random(), 0.2 + 0.5 * rng.random(), 1)
            parts.append(_box(0, 0.345, 0.35 + 0.45 * k, 0.8, 0.01, 0.28, col, solid=False))
        return parts, 0.9, 0.36
    if kind == "tall_plant":
        return (
            [
                _cyl(0, 0.2, 0.0, 0.14, 0.4, (0.2, 0.2, 0.22, 1)),
                _cyl(0, 0.2, 0.4, 0.03, 0.7, (0.35, 0.25, 0.15, 1)),
                _sphere(0, 0.2, 1.25, 0.28, (0.15, 0.45, 0.18, 1)),
            ],
            0.4,
            0.4,
        )
    # Unseen-only kinds.
    if kind == "floor_clock":
        return (
            [
                _box(0, 0.15, 0.0, 0.45, 0.3, 1.9, (0.35, 0.20, 0.12, 1)),
                _cyl(0, 0.31, 1.45, 0.16, 0.02, (0.95, 0.92, 0.80, 1)),
            ],
            0.45,
            0.32,
        )
    if kind == "aquarium":
        return (
            [
                _box(0, 0.22, 0.0, 1.0, 0.44, 0.7, (0.15, 0.15, 0.15, 1)),
                _box(0, 0.22, 0.7, 0.96, 0.40, 0.5, (0.25, 0.55, 0.85, 1)),
            ],
            1.0,
            0.44,
        )
    if kind == "sculpture":
        return (
            [
                _box(0, 0.2, 0.0, 0.35, 0.35, 0.9, (0.9, 0.9, 0.9, 1)),
                _sphere(0, 0.2, 1.05, 0.15, (0.8, 0.5, 0.1, 1)),
                _sphere(0, 0.2, 1.28, 0.09, (0.2, 0.3, 0.8, 1)),
            ],
            0.4,
            0.4,
        )
    if kind == "cactus":
        col = (0.25, 0.55, 0.30, 1)
        return (
            [
                _cyl(0, 0.2, 0.0, 0.15, 0.25, (0.85, 0.45, 0.25, 1)),
                _cyl(0, 0.2, 0.25, 0.08, 1.1, col),
                _cyl(0.12, 0.2, 0.65, 0.04, 0.35, col),
            ],
            0.4,
            0.4,
        )
    raise ValueError(f"unknown decoration kind {kind!r}")


def table_top_decor(kind: str, z: float, rng: np.random.Generator) -> list[Part]:
    """Small things on a table top at height ``z`` (local frame, centred on the piece)."""
    if kind == "vase":
        return [_cyl(0.0, 0.23, z, 0.07, 0.28, (0.2 + 0.7 * rng.random(), 0.3, 0.6, 1))]
    if kind == "books":
        return [
            _box(0.0, 0.23, z, 0.25, 0.18, 0.08, (0.6, 0.15, 0.15, 1)),
            _box(0.0, 0.23, z + 0.08, 0.22, 0.16, 0.06, (0.15, 0.3, 0.6, 1)),
        ]
    if kind == "bowl":  # unseen-only
        return [_sphere(0.0, 0.23, z + 0.05, 0.11, (0.9, 0.6, 0.1, 1))]
    if kind == "candles":  # unseen-only
        return [
            _cyl(dx, 0.23, z, 0.025, 0.2 + 0.05 * k, (0.95, 0.95, 0.85, 1))
            for k, dx in enumerate((-0.08, 0.0, 0.08))
        ]
    raise ValueError(f"unknown table decoration {kind!r}")


@dataclass(frozen=True)
class StyleSet:
    """The furniture styles, decorations, finishes and arrangements a set of plans draws from."""

    sofas: tuple[str, ...]
    tvs: tuple[str, ...]
    lamps: tuple[str, ...]
    tables: tuple[str, ...]
    decorations: tuple[str, ...]
    table_decor: tuple[str, ...]
    fabrics: tuple[RGBA, ...]
    woods: tuple[RGBA, ...]
    floors: tuple[RGBA, ...]
    walls: tuple[RGBA, ...]
    arrangements: tuple[str, ...]


TRAIN_STYLES = StyleSet(
    sofas=("classic", "modern", "bench"),
    tvs=("cabinet", "legs"),
    lamps=("drum", "tall"),
    tables=("legs", "block"),
    decorations=("plant", "bookshelf", "tall_plant"),
    table_decor=("vase", "books"),
    fabrics=FABRICS_TRAIN,
    woods=WOODS_TRAIN,
    floors=(
        (0.62, 0.48, 0.34, 1),
        (0.50, 0.40, 0.30, 1),
        (0.70, 0.66, 0.60, 1),
        (0.45, 0.45, 0.47, 1),
    ),
    walls=(
        (0.90, 0.88, 0.82, 1),
        (0.80, 0.85, 0.88, 1),
        (0.88, 0.82, 0.75, 1),
        (0.82, 0.86, 0.78, 1),
    ),
    arrangements=("facing", "floating", "offset"),
)
UNSEEN_STYLES = StyleSet(
    sofas=("chesterfield", "loveseat"),
    tvs=("mounted",),
    lamps=("globe",),
    tables=("round",),
    decorations=("floor_clock", "aquarium", "sculpture", "cactus"),
    table_decor=("bowl", "candles"),
    fabrics=FABRICS_UNSEEN,
    woods=WOODS_UNSEEN,
    floors=((0.25, 0.22, 0.20, 1), (0.78, 0.74, 0.62, 1)),
    walls=((0.55, 0.65, 0.75, 1), (0.75, 0.60, 0.58, 1)),
    arrangements=("corner",),
)

FAILED_PLAN_TRIES = 50


class _Room:
    """Placement bookkeeping while a plan is generated."""

    def __init__(self, width: float, depth: float) -> None:
        self.width, self.depth = width, depth
        self.parts: list[Part] = []
        self.rects: list[Rect] = []

    def wall_frame(self, wall: int) -> tuple[tuple[float, float], int, float]:
        """(origin, quarter turns, wall length): world = origin + rot(quarter) @ (u, v)."""
        w, d = self.width, self.depth
        return [((0.0, 0.0), 0, w), ((w, 0.0), 1, d), ((w, d), 2, w), ((0.0, d), 3, d)][wall]

    def to_world(self, wall: int, u: float, v: float) -> tuple[float, float]:
        origin, quarter, _ = self.wall_frame(wall)
        du, dv = _rot(u, v, quarter)
        return origin[0] + du, origin[1] + dv

    def fits(self, rects: list[Rect], gap: float) -> bool:
        """Inside the room and at least ``gap`` away from every piece placed so far."""
        tol = 1e-9
        for r in rects:
            if r[0] < -tol or r[2] < -tol or r[1] > self.width + tol or r[3] > self.depth + tol:
                return False
            for o in self.rects:
                if (
                    r[0] < o[1] + gap
                    and o[0] < r[1] + gap
                    and r[2] < o[3] + gap
                    and o[2] < r[3] + gap
                ):
                    return False
        return True

    def add(
        self,
        piece: Piece,
        wall: int,
        u: float,
        v: float,
        gap: float = 0.05,
        facing: int | None = None,
        required: bool = True,
    ) -> list[Part]:
        """Put a piece with its back at distance ``v`` from ``wall``, centred at ``u`` along it.

        ``facing`` overrides the direction the front faces (a wall index whose inward normal it
        takes); by default it faces away from ``wall``. Returns the placed parts (none when an
        optional piece does not fit).
        """
        parts, _, _ = piece
        _, quarter, _ = self.wall_frame(wall if facing is None else facing)
        placed = _place(parts, self.to_world(wall, u, v), quarter)
        rects = [p.footprint() for p in placed if p.solid]
        if not self.fits(rects, gap):
            if required:
                raise _PlanRejected(f"cannot place a piece at wall {wall}, u={u:.2f}, v={v:.2f}")
            return []
        self.parts += placed
        self.rects += rects
        return placed

    def add_flat(self, parts: list[Part]) -> None:
        """Non-solid parts (rugs, paintings): no placement check."""
        self.parts += parts


class _PlanRejected(Exception):
    """A draw of a floor plan that does not fit; the generator draws again."""


def _pick(rng: np.random.Generator, seq: Sequence[T]) -> T:
    """One element of ``seq``, uniformly."""
    return seq[int(rng.integers(len(seq)))]


def _generate(plan: int, attempt: int) -> FloorPlan:
    rng = np.random.default_rng([HOME_SEED, plan, attempt])
    styles = UNSEEN_STYLES if plan in UNSEEN_PLANS else TRAIN_STYLES
    width = float(_pick(rng, (4.0, 4.5, 5.0)))
    depth = float(_pick(rng, (3.5, 4.0, 4.5)))
    room = _Room(width, depth)
    arrangement = _pick(rng, styles.arrangements)
    fabric = _pick(rng, styles.fabrics)
    wood = _pick(rng, styles.woods)
    sofa_style, tv_style = _pick(rng, styles.sofas), _pick(rng, styles.tvs)
    lamp_style, table_style = _pick(rng, styles.lamps), _pick(rng, styles.tables)
    n_pillows = int(rng.integers(2, 4))
    pillows = [PILLOW_COLORS[int(i)] for i in rng.choice(len(PILLOW_COLORS), n_pillows, False)]
    sofa_piece = sofa(sofa_style, fabric, pillows, _shade(wood, 0.7))
    lamp_piece = floor_lamp(lamp_style, _pick(rng, SHADES_OFF), (0.25, 0.25, 0.27, 1))
    # The TV goes on a long wall for "facing"/"floating", a short one for "offset"; any wall
    # for "corner".
    long_walls = (0, 2) if width >= depth else (1, 3)
    short_walls = (1, 3) if width >= depth else (0, 2)
    tv_wall = int(
        _pick(rng, {"offset": short_walls, "corner": (0, 1, 2, 3)}.get(arrangement, long_walls))
    )
    opposite = (tv_wall + 2) % 4
    _, _, tv_len = room.wall_frame(tv_wall)
    across = depth if tv_wall in (0, 2) else width  # distance from the TV wall to the opposite
    tv_piece = tv_unit(tv_style, wood)
    table_piece = coffee_table(table_style, _shade(wood, 1.1))
    if arrangement == "corner":
        # TV off-centre; the sofa along a side wall facing across the room (perpendicular to
        # the TV), the lamp in the corner beside the sofa, an armchair facing the TV.
        tv_u = tv_len * float(rng.uniform(0.35, 0.45))
        room.add(tv_piece, tv_wall, tv_u, 0.0)
        side = (tv_wall + 1) % 4 if rng.random() < 0.5 else (tv_wall + 3) % 4
        _, _, side_len = room.wall_frame(side)
        sofa_u = side_len * float(rng.uniform(0.45, 0.55))
        room.add(sofa_piece, side, sofa_u, 0.05)
        room.add(lamp_piece, side, sofa_u + sofa_piece[1] / 2 + 0.35, 0.05, gap=0.02)
        table = room.add(table_piece, side, sofa_u, 0.05 + sofa_piece[2] + 0.55)
        room.add(
            armchair("classic", _pick(rng, styles.fabrics)),
            opposite,
            float(rng.uniform(0.3, 0.7)) * room.wall_frame(opposite)[2],
            0.2,
            required=False,
        )
    else:
        tv_u = tv_len / 2 + float(rng.uniform(-0.4, 0.4))
        room.add(tv_piece, tv_wall, tv_u, 0.0)
        sofa_v = {"floating": min(2.3, across - sofa_piece[2] - 0.75)}.get(arrangement)
        if sofa_v is None or sofa_v < 1.9:
            sofa_v = across - sofa_piece[2] - 0.05
        # Sofa: faces the TV. Its u along the TV wall (offset arrangement: shifted aside).
        shift = (
            float(rng.uniform(-0.5, 0.5))
            if arrangement == "offset"
            else float(rng.uniform(-0.2, 0.2))
        )
        sofa_u = tv_u + shift
        # The sofa faces the TV: place it in the opposite wall's frame (u runs the other way).
        _, _, opp_len = room.wall_frame(opposite)
        ou = opp_len - sofa_u
        ov = across - (sofa_v + sofa_piece[2])
        room.add(sofa_piece, opposite, ou, ov)
        lamp_side = 1 if rng.random() < 0.5 else -1
        room.add(lamp_piece, opposite, ou + lamp_side * (sofa_piece[1] / 2 + 0.3), ov, gap=0.02)
        room.add(
            side_table(wood, table_top_decor(_pick(rng, styles.table_decor), 0.55, rng)),
            opposite,
            ou - lamp_side * (sofa_piece[1] / 2 + 0.33),
            ov,
            gap=0.02,
            required=False,
        )
        table_v = (tv_piece[2] + sofa_v) / 2 - table_piece[2] / 2
        table = room.add(table_piece, tv_wall, sofa_u, table_v)
        if rng.random() < 0.7:
            side = (tv_wall + 1) % 4 if rng.random() < 0.5 else (tv_wall + 3) % 4
            room.add(
                armchair(sofa_style, _pick(rng, styles.fabrics)),
                side,
                room.wall_frame(side)[2] / 2 + float(rng.uniform(-0.3, 0.3)),
                0.1,
                required=False,
            )
    # Decorations: corners and free walls, as many as fit.
    kinds = list(styles.decorations)
    for _ in range(int(rng.integers(3, 6))):
        kind = _pick(rng, kinds)
        piece = decoration(kind, rng)
        wall = int(rng.integers(4))
        length = room.wall_frame(wall)[2]
        u = float(
            rng.choice(
                [piece[1] / 2 + 0.05, length - piece[1] / 2 - 0.05, rng.uniform(0.5, length - 0.5)]
            )
        )
        room.add(piece, wall, u, 0.02, gap=0.05, required=False)
    # Rug under the coffee table, paintings on the walls (not solid).
    rects = np.array([p_.footprint() for p_ in table])
    x0, x1, y0, y1 = rects[:, 0].min(), rects[:, 1].max(), rects[:, 2].min(), rects[:, 3].max()
    rug = (RUG_SIZE[0], RUG_SIZE[1]) if x1 - x0 >= y1 - y0 else (RUG_SIZE[1], RUG_SIZE[0])
    rug_col = (0.3 + 0.5 * rng.random(), 0.3 + 0.4 * rng.random(), 0.3 + 0.4 * rng.random(), 1)
    room.add_flat(
        [Part("box", ((x0 + x1) / 2, (y0 + y1) / 2, 0.005), (*rug, 0.01), rug_col, solid=False)]
    )
    for _ in range(int(rng.integers(1, 4))):
        wall = int(rng.integers(4))
        length = room.wall_frame(wall)[2]
        u = float(rng.uniform(0.6, length - 0.6))
        col = (0.2 + 0.7 * rng.random(), 0.2 + 0.7 * rng.random(), 0.2 + 0.7 * rng.random(), 1)
        frame = [_box(0.0, 0.015, 1.35, 0.8, 0.03, 0.55, col, solid=False)]
        room.add_flat(_place(frame, room.to_world(wall, u, 0.0), room.wall_frame(wall)[1]))
    fp = FloorPlan(
        plan=plan,
        width=width,
        depth=depth,
        floor_rgba=_pick(rng, styles.floors),
        wall_rgba=_pick(rng, styles.walls),
        ceiling_rgba=(0.95, 0.95, 0.95, 1.0),
        parts=room.parts,
        arrangement=arrangement,
        styles={"sofa": sofa_style, "tv": tv_style, "lamp": lamp_style, "table": table_style},
    )
    return fp


@functools.lru_cache(maxsize=64)
def floor_plan(plan: int) -> FloorPlan:
    """The living room of floor plan ``plan`` (201-230), generated from its fixed seed.

    Draws are repeated (deterministically) until the furniture fits and every task object can be
    seen from a reachable pose.
    """
    if plan not in ALL_PLANS:
        raise ValueError(f"floor plan must be in {ALL_PLANS[0]}..{ALL_PLANS[-1]}, got {plan}")
    for attempt in range(FAILED_PLAN_TRIES):
        try:
            fp = _generate(plan, attempt)
        except _PlanRejected:
            continue
        if _analyse(fp):
            return fp
    raise RuntimeError(f"floor plan {plan}: no valid room in {FAILED_PLAN_TRIES} draws")


# ============================================================================ navigation
class OccupancyMap:
    """Floor occupancy of a plan at :data:`OCC_RES`: raw (furniture, walls) and inflated by the
    agent radius (where the agent's centre may be)."""

    def __init__(self, fp: FloorPlan) -> None:
        self.width, self.depth = fp.width, fp.depth
        nx, ny = int(round(fp.width / OCC_RES)), int(round(fp.depth / OCC_RES))
        xs = (np.arange(nx) + 0.5) * OCC_RES
        ys = (np.arange(ny) + 0.5) * OCC_RES
        self.raw = np.zeros((nx, ny), bool)
        self.free = np.ones((nx, ny), bool)
        self.free[xs < AGENT_RADIUS, :] = False
        self.free[xs > fp.width - AGENT_RADIUS, :] = False
        self.free[:, ys < AGENT_RADIUS] = False
        self.free[:, ys > fp.depth - AGENT_RADIUS] = False
        for x0, x1, y0, y1 in fp.solid_rects():
            self.raw[np.ix_((xs >= x0) & (xs <= x1), (ys >= y0) & (ys <= y1))] = True
            # Minkowski sum of the rectangle and the agent's disc.
            dx = np.maximum(np.maximum(x0 - xs, xs - x1), 0.0)[:, None]
            dy = np.maximum(np.maximum(y0 - ys, ys - y1), 0.0)[None, :]
            self.free &= dx**2 + dy**2 > AGENT_RADIUS**2

    def _index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.floor(xy[..., 0] / OCC_RES).astype(int)
        j = np.floor(xy[..., 1] / OCC_RES).astype(int)
        inside = (i >= 0) & (j >= 0) & (i < self.raw.shape[0]) & (j < self.raw.shape[1])
        return np.clip(i, 0, self.raw.shape[0] - 1), np.clip(j, 0, self.raw.shape[1] - 1), inside

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """Whether the agent's centre may stand at ``xy`` ``(..., 2)``."""
        i, j, inside = self._index(np.asarray(xy, dtype=np.float64))
        return self.free[i, j] & inside

    def occupied(self, xy: np.ndarray) -> np.ndarray:
        """Raw occupancy at ``xy`` ``(..., 2)`` (outside the room counts as occupied)."""
        i, j, inside = self._index(np.asarray(xy, dtype=np.float64))
        return self.raw[i, j] | ~inside


def heading_vector(h: int) -> np.ndarray:
    a = h * 2 * math.pi / N_HEADINGS
    return np.array([math.cos(a), math.sin(a)])


def move_target(pos: np.ndarray, h: int, action: int) -> np.ndarray:
    """Where a move action would take the agent (before the collision check)."""
    return pos + GRID * heading_vector((h + MOVE_OFFSETS[action]) % N_HEADINGS)


def can_move(occ: OccupancyMap, pos: np.ndarray, target: np.ndarray) -> bool:
    """A straight move is allowed when the end point and the points along it are free."""
    pts = pos + np.linspace(0.25, 1.0, 4)[:, None] * (target - pos)
    return bool(np.all(occ.is_free(pts)))


def camera_for(pos: np.ndarray, h: int) -> Camera:
    """The agent's camera at ``pos`` facing heading ``h`` (pitched down)."""
    fwd = heading_vector(h)
    eye = (float(pos[0]), float(pos[1]), CAMERA_HEIGHT)
    c, s = math.cos(CAMERA_PITCH), math.sin(CAMERA_PITCH)
    target = (eye[0] + fwd[0] * c, eye[1] + fwd[1] * c, CAMERA_HEIGHT - s)
    return Camera(eye=eye, target=target, fov=CAMERA_FOV, near=CAMERA_NEAR, far=12.0)


def in_frustum(eyes: np.ndarray, headings: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which points are in view and within :data:`VIEW_DISTANCE`, ignoring occlusion.

    Args:
        eyes: camera positions ``(n, 3)``; headings: ``(n,)`` ints; pts: ``(m, 3)``.

    Returns:
        ``(n, m)`` bool.
    """
    basis = _CAMERA_BASIS[np.asarray(headings) % N_HEADINGS]  # (n, 3 axes, 3)
    d = pts[None, :, :] - eyes[:, None, :]
    fru = np.einsum("nmk,nak->anm", d, basis)
    f, r, u = fru[0], fru[1], fru[2]
    t = math.tan(math.radians(CAMERA_FOV) / 2)
    dist2 = np.einsum("nmk,nmk->nm", d, d)
    return (
        (f > CAMERA_NEAR)
        & (np.abs(r) <= f * t)
        & (np.abs(u) <= f * t)
        & (dist2 <= VIEW_DISTANCE**2)
    )


def _camera_basis() -> np.ndarray:
    """Per heading, the camera's forward, right and up unit vectors, ``(N_HEADINGS, 3, 3)``."""
    a = np.arange(N_HEADINGS) * 2 * np.pi / N_HEADINGS
    c, s = math.cos(CAMERA_PITCH), math.sin(CAMERA_PITCH)
    fwd = np.stack([np.cos(a) * c, np.sin(a) * c, np.full_like(a, -s)], 1)
    right = np.stack([np.sin(a), -np.cos(a), np.zeros_like(a)], 1)
    up = np.cross(right, fwd)
    return np.stack([fwd, right, up], 1)


_CAMERA_BASIS = _camera_basis()


def build_bodies(
    client: Any, fp: FloorPlan, visuals: Any = None
) -> tuple[list[int], dict[str, set[int]]]:
    """Create one static body per part (collision shape, and a visual when ``visuals`` gives
    one: ``visuals(part) -> (visual id, collision id)``). Returns the bodies and, per task
    object, its body ids."""
    bodies: list[int] = []
    owners: dict[str, set[int]] = {o: set() for o in TASK_OBJECTS}
    for part in fp.parts:
        if visuals is not None:
            vis, col = visuals(part)
        else:
            vis, col = -1, _collision_shape(client, part)
        body = client.createMultiBody(0, col, vis, list(part.center))
        bodies.append(body)
        if part.obj:
            owners[part.obj].add(body)
    return bodies, owners


def _collision_shape(client: Any, part: Part) -> int:
    if part.shape == "box":
        return client.createCollisionShape(client.GEOM_BOX, halfExtents=[s / 2 for s in part.size])
    if part.shape == "cylinder":
        return client.createCollisionShape(
            client.GEOM_CYLINDER, radius=part.size[0], height=part.size[1]
        )
    return client.createCollisionShape(client.GEOM_SPHERE, radius=part.size[0])


def visibility_points(fp: FloorPlan) -> dict[str, np.ndarray]:
    """Per task object, the points that make it "in view": the lamp's shade, the TV's screen
    panel, the pillows (the parts that show the object's state), ``(k, 3)`` each."""
    return {
        o: np.vstack(
            [p_.visibility_points() for p_ in fp.parts if p_.obj == o and (p_.role or o == "tv")]
        )
        for o in TASK_OBJECTS
    }


def visible_batch(
    client: Any, eyes: np.ndarray, heads: np.ndarray, pts: np.ndarray, owners: np.ndarray
) -> np.ndarray:
    """iTHOR-style visibility from many camera poses, ``(n,)`` bool: some point of ``pts`` is
    in the frustum, within :data:`VIEW_DISTANCE`, and the ray from the camera reaches the
    object (first hit is one of ``owners``' bodies, or nothing) before anything else."""
    cand = in_frustum(eyes, heads, pts)
    out = np.zeros(len(eyes), bool)
    pose_idx, pt_idx = np.nonzero(cand)
    batch = 16_000  # below PyBullet's MAX_RAY_INTERSECTION_BATCH_SIZE
    for s in range(0, len(pose_idx), batch):
        pi, qi = pose_idx[s : s + batch], pt_idx[s : s + batch]
        hits = client.rayTestBatch(eyes[pi].tolist(), pts[qi].tolist())
        hit_ids = np.array([h[0] for h in hits])
        ok = np.isin(hit_ids, owners) | (hit_ids < 0)
        out[pi[ok]] = True
    return out


def _analyse(fp: FloorPlan) -> bool:
    """Fill ``fp.cells`` / ``fp.visible``; False when the plan is unusable: too little room,
    or some task object cannot be seen alone (and some pose sees none) from a reachable pose."""
    import pybullet as pb
    from pybullet_utils import bullet_client

    occ = OccupancyMap(fp)
    cells = lattice_cells(fp, occ)
    comp = largest_component(cells, occ)
    if len(comp) < MIN_REACHABLE_CELLS:
        return False
    cells = cells[comp]
    n = len(cells)
    eyes = np.repeat(np.c_[cells, np.full(n, CAMERA_HEIGHT)], N_HEADINGS, 0)
    heads = np.tile(np.arange(N_HEADINGS), n)
    client = bullet_client.BulletClient(connection_mode=pb.DIRECT)
    try:
        _, owners = build_bodies(client, fp)
        pts = visibility_points(fp)
        visible = {
            o: visible_batch(client, eyes, heads, pts[o], np.array(sorted(owners[o]))).reshape(
                n, N_HEADINGS
            )
            for o in TASK_OBJECTS
        }
    finally:
        client.disconnect()
    count = sum(v.astype(int) for v in visible.values())
    if not (count == 0).any() or not all((v & (count == 1)).any() for v in visible.values()):
        return False
    fp.cells, fp.visible = cells, visible
    return True


def lattice_cells(fp: FloorPlan, occ: OccupancyMap) -> np.ndarray:
    """Free lattice points (multiples of :data:`GRID`) of a plan, ``(n, 2)``."""
    xs = np.arange(GRID, fp.width - 1e-9, GRID)
    ys = np.arange(GRID, fp.depth - 1e-9, GRID)
    pts = np.array([(x, y) for x in xs for y in ys])
    return pts[occ.is_free(pts)]


def largest_component(cells: np.ndarray, occ: OccupancyMap) -> np.ndarray:
    """Indices of the lattice cells in the largest 4-connected region the agent can move in."""
    index = {(round(x / GRID), round(y / GRID)): k for k, (x, y) in enumerate(cells)}
    seen = np.full(len(cells), -1)
    best: list[int] = []
    for start in range(len(cells)):
        if seen[start] >= 0:
            continue
        comp, queue = [], deque([start])
        seen[start] = start
        while queue:
            k = queue.popleft()
            comp.append(k)
            i, j = round(cells[k][0] / GRID), round(cells[k][1] / GRID)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = index.get((i + di, j + dj))
                if n is not None and seen[n] < 0 and can_move(occ, cells[k], cells[n]):
                    seen[n] = start
                    queue.append(n)
        if len(comp) > len(best):
            best = comp
    return np.array(sorted(best), dtype=int)


# ============================================================================ the env
@dataclass
class _PlanCache:
    """Per-plan data: occupancy, lattice poses, what each pose sees, BFS distance fields."""

    occ: OccupancyMap
    cells: np.ndarray  # (n, 2) reachable lattice points
    index: dict[tuple[int, int], int]
    visible: dict[str, np.ndarray]  # obj -> (n, N_HEADINGS) bool
    fields: dict[str, np.ndarray] = field(default_factory=dict)  # obj -> (n, N_HEADINGS) int


class HomeEnv(CommandEnv):
    """The Home task. See the module docstring; extra args beyond :class:`CommandEnv`:

    Args:
        floor_plans: plans to draw from (default: the domain's, 201-220 or 226-230).
    """

    intent_names = ("floor lamp on", "floor lamp off", "TV on", "TV off", "find pillow")
    robot_dim = LOCAL_GRID * LOCAL_GRID

    def __init__(
        self,
        sounds: str = "fsc",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 50,
        floor_plans: tuple[int, ...] | list[int] | None = None,
        **kwargs: Any,
    ) -> None:
        if domain not in DOMAIN_PLANS:
            raise ValueError(f"domain must be one of {tuple(DOMAIN_PLANS)}, got {domain!r}")
        plans = tuple(floor_plans) if floor_plans is not None else DOMAIN_PLANS[domain]
        bad = [p_ for p_ in plans if p_ not in ALL_PLANS]
        if not plans or bad:
            raise ValueError(f"floor_plans must be non-empty, within 201..230; bad: {bad}")
        self.floor_plans = plans
        self.action_space = gym.spaces.Discrete(len(ACTION_NAMES))
        self.camera = camera_for(np.array([1.0, 1.0]), 0)
        self._plan_id: int | None = None
        self._bodies: list[int] = []
        self._cache: dict[int, _PlanCache] = {}
        self._shape_cache: dict[tuple, tuple[int, int]] = {}
        self._pos = np.zeros(2)
        self._heading = 0
        self._on = {"lamp": False, "tv": False}
        super().__init__(
            sounds=sounds,
            domain=domain,
            image_size=image_size,
            episode_length=episode_length,
            **kwargs,
        )

    # ----------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        self._load_plan(self.floor_plans[0])

    def _shape(self, part: Part, collide: bool) -> tuple[int, int]:
        """Cached (visual, collision) shape ids of a primitive."""
        key = (part.shape, part.size, part.rgba, collide)
        if key in self._shape_cache:
            return self._shape_cache[key]
        c = self.client
        if part.shape == "box":
            half = [s / 2 for s in part.size]
            vis = c.createVisualShape(c.GEOM_BOX, halfExtents=half, rgbaColor=list(part.rgba))
            col = c.createCollisionShape(c.GEOM_BOX, halfExtents=half) if collide else -1
        elif part.shape == "cylinder":
            r, h = part.size[0], part.size[1]
            vis = c.createVisualShape(
                c.GEOM_CYLINDER, radius=r, length=h, rgbaColor=list(part.rgba)
            )
            col = c.createCollisionShape(c.GEOM_CYLINDER, radius=r, height=h) if collide else -1
        else:
            r = part.size[0]
            vis = c.createVisualShape(c.GEOM_SPHERE, radius=r, rgbaColor=list(part.rgba))
            col = c.createCollisionShape(c.GEOM_SPHERE, radius=r) if collide else -1
        self._shape_cache[key] = (vis, col)
        return vis, col

    def _load_plan(self, plan: int) -> None:
        """Replace the room in the PyBullet world by floor plan ``plan``."""
        if plan == self._plan_id:
            return
        c = self.client
        for b in self._bodies:
            c.removeBody(b)
        self._bodies = []
        fp = floor_plan(plan)
        self.plan = fp
        w, d = fp.width, fp.depth
        shell = [
            Part("box", (w / 2, d / 2, -0.01), (w, d, 0.02), fp.floor_rgba),
            Part("box", (w / 2, d / 2, WALL_HEIGHT + 0.01), (w, d, 0.02), fp.ceiling_rgba),
            Part(
                "box", (w / 2, -WALL_T / 2, WALL_HEIGHT / 2), (w, WALL_T, WALL_HEIGHT), fp.wall_rgba
            ),
            Part(
                "box",
                (w / 2, d + WALL_T / 2, WALL_HEIGHT / 2),
                (w, WALL_T, WALL_HEIGHT),
                fp.wall_rgba,
            ),
            Part(
                "box",
                (-WALL_T / 2, d / 2, WALL_HEIGHT / 2),
                (WALL_T, d, WALL_HEIGHT),
                _shade(fp.wall_rgba, 0.93),
            ),
            Part(
                "box",
                (w + WALL_T / 2, d / 2, WALL_HEIGHT / 2),
                (WALL_T, d, WALL_HEIGHT),
                _shade(fp.wall_rgba, 0.93),
            ),
        ]
        for part in shell:
            vis, _ = self._shape(part, collide=False)
            self._bodies.append(c.createMultiBody(0, -1, vis, list(part.center)))
        bodies, owners = build_bodies(c, fp, visuals=lambda part: self._shape(part, True))
        self._bodies += bodies
        self._role_bodies: dict[str, list[int]] = {"shade": [], "screen": []}
        for part, body in zip(fp.parts, bodies, strict=True):
            if part.role in self._role_bodies:
                self._role_bodies[part.role].append(body)
        self._shade_off_rgba = next(p_.rgba for p_ in fp.parts if p_.role == "shade")
        self._vis_points = visibility_points(fp)
        self._vis_owner = {o: np.array(sorted(b)) for o, b in owners.items()}
        # The same, concatenated over the task objects (one ray batch per step); owner ids
        # padded with -2 (no body) to a rectangle.
        self._all_points = np.vstack([self._vis_points[o] for o in TASK_OBJECTS])
        self._all_obj = np.concatenate(
            [np.full(len(self._vis_points[o]), i) for i, o in enumerate(TASK_OBJECTS)]
        )
        width = max(len(v) for v in self._vis_owner.values())
        owner_rows = np.full((len(TASK_OBJECTS), width), -2)
        for i, o in enumerate(TASK_OBJECTS):
            owner_rows[i, : len(self._vis_owner[o])] = self._vis_owner[o]
        self._all_owner_ids = owner_rows[self._all_obj]
        self._plan_id = plan
        self._shown: dict[str, bool | None] = {"lamp": None, "tv": None}
        if plan not in self._cache:
            cells = fp.cells
            index = {(round(x / GRID), round(y / GRID)): k for k, (x, y) in enumerate(cells)}
            self._cache[plan] = _PlanCache(OccupancyMap(fp), cells, index, fp.visible)
        self.occ = self._cache[plan].occ
        self._visible_cache: set[str] | None = None

    # ----------------------------------------------------------------- visibility
    def visible_objects(
        self, pos: np.ndarray | None = None, heading: int | None = None
    ) -> set[str]:
        """Task objects in view from the agent's pose (or the given one)."""
        pos = self._pos if pos is None else pos
        heading = self._heading if heading is None else heading
        eye = np.array([[pos[0], pos[1], CAMERA_HEIGHT]])
        # One frustum test and one ray batch for all task objects.
        cand = in_frustum(eye, np.array([heading]), self._all_points)[0]
        if not cand.any():
            return set()
        idx = np.flatnonzero(cand)
        hits = self.client.rayTestBatch(
            [eye[0].tolist()] * len(idx), self._all_points[idx].tolist()
        )
        hit_ids = np.array([h[0] for h in hits])
        ok = (self._all_owner_ids[idx] == hit_ids[:, None]).any(1) | (hit_ids < 0)
        return {TASK_OBJECTS[i] for i in np.unique(self._all_obj[idx[ok]])}

    # ----------------------------------------------------------------- reset
    def _current_camera(self) -> Camera:
        return camera_for(self._pos, self._heading)

    def _reset_scene(self, rng: np.random.Generator) -> None:
        plan = int(self.floor_plans[int(rng.integers(len(self.floor_plans)))])
        self._load_plan(plan)
        goal = self._goal
        self._on = {"lamp": bool(rng.random() < 0.5), "tv": bool(rng.random() < 0.5)}
        if goal in (LAMP_ON, LAMP_OFF):
            self._on["lamp"] = goal == LAMP_OFF
        elif goal in (TV_ON, TV_OFF):
            self._on["tv"] = goal == TV_OFF
        cache = self._cache[plan]
        start_ok = np.ones((len(cache.cells), N_HEADINGS), bool)
        if goal == FIND_PILLOW:
            start_ok &= ~cache.visible["pillow"]
        k, h = self._draw_pose(rng, start_ok)
        self._pos = cache.cells[k].copy()
        self._heading = h
        self._visible_cache = None
        self._sync_colors()

    def _draw_pose(self, rng: np.random.Generator, ok: np.ndarray) -> tuple[int, int]:
        cand = np.argwhere(ok)
        if len(cand) == 0:
            raise RuntimeError(f"floor plan {self._plan_id}: no start pose with this condition")
        k, h = cand[int(rng.integers(len(cand)))]
        return int(k), int(h)

    def _sync_colors(self) -> None:
        c = self.client
        if self._shown["lamp"] != self._on["lamp"]:
            rgba = SHADE_ON_RGBA if self._on["lamp"] else self._shade_off_rgba
            for b in self._role_bodies["shade"]:
                c.changeVisualShape(b, -1, rgbaColor=list(rgba))
            self._shown["lamp"] = self._on["lamp"]
        if self._shown["tv"] != self._on["tv"]:
            rgba = SCREEN_ON_RGBA if self._on["tv"] else SCREEN_OFF_RGBA
            for b in self._role_bodies["screen"]:
                c.changeVisualShape(b, -1, rgbaColor=list(rgba))
            self._shown["tv"] = self._on["tv"]

    # ----------------------------------------------------------------- dynamics
    def _apply_action(self, action: Any) -> None:
        a = int(np.asarray(action).item())
        if not 0 <= a < len(ACTION_NAMES):
            raise ValueError(f"HomeEnv action must be in [0, {len(ACTION_NAMES)}), got {action!r}")
        self._pos, self._heading = self._next_pose(self._pos, self._heading, a)
        if a in (TOGGLE_ON, TOGGLE_OFF):
            self._toggle(a == TOGGLE_ON)
        self._visible_cache = None

    def _next_pose(self, pos: np.ndarray, h: int, a: int) -> tuple[np.ndarray, int]:
        if a in MOVE_OFFSETS:
            target = move_target(pos, h, a)
            if can_move(self.occ, pos, target):
                return target, h
            return pos, h
        if a == ROTATE_LEFT:
            return pos, (h + 1) % N_HEADINGS
        if a == ROTATE_RIGHT:
            return pos, (h - 1) % N_HEADINGS
        return pos, h

    def _toggle(self, on: bool) -> None:
        """Toggle the nearest task object in view that can be toggled and is not already so."""
        seen = [o for o in ("lamp", "tv") if o in self._visible() and self._on[o] != on]
        if not seen:
            return

        def dist(o: str) -> float:
            pts = self._vis_points[o]
            return float(np.min(np.linalg.norm(pts[:, :2] - self._pos, axis=1)))

        self._on[min(seen, key=dist)] = on
        self._sync_colors()

    def _visible(self) -> set[str]:
        """Task objects in view from the current pose (cached until the agent moves)."""
        if self._visible_cache is None:
            self._visible_cache = self.visible_objects()
        return self._visible_cache

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, _, truncated, info = super().step(action)
        return obs, reward, bool(info["is_success"]), truncated, info

    # ----------------------------------------------------------------- task
    def _view_intent(self) -> int:
        seen = self._visible()
        if len(seen) != 1:
            return self.empty_intent
        obj = next(iter(seen))
        if obj == "lamp":
            return LAMP_ON if self._on["lamp"] else LAMP_OFF
        if obj == "tv":
            return TV_ON if self._on["tv"] else TV_OFF
        return FIND_PILLOW

    def local_occupancy(
        self, pos: np.ndarray | None = None, heading: int | None = None
    ) -> np.ndarray:
        """The noise-free local occupancy grid ``(9, 9)``: +1 occupied, -1 free.

        Cell ``(r, c)`` lies ``(4 - r)`` cells ahead of the agent and ``(4 - c)`` cells to its
        left (row 0 = farthest ahead, column 0 = farthest left); cells are 0.25 m.
        """
        pos = self._pos if pos is None else np.asarray(pos, dtype=np.float64)
        heading = self._heading if heading is None else heading
        half = LOCAL_GRID // 2
        ahead = (half - np.arange(LOCAL_GRID)) * GRID
        fwd = heading_vector(heading)
        left = np.array([-fwd[1], fwd[0]])
        pts = pos + ahead[:, None, None] * fwd + ahead[None, :, None] * left
        return np.where(self.occ.occupied(pts), 1.0, -1.0)

    def _robot_state(self) -> np.ndarray:
        """The noisy local occupancy grid, flattened ``(81,)`` in [-1, 1]: each cell flips with
        probability 0.05 and gets Gaussian noise (std 0.1)."""
        grid = self.local_occupancy()
        rng = self.np_random
        flip = rng.random(grid.shape) < OCC_FLIP_P
        grid = np.where(flip, -grid, grid) + rng.normal(0.0, OCC_NOISE_STD, grid.shape)
        return np.clip(grid, -1.0, 1.0).reshape(-1)

    def _goal_done(self) -> bool:
        g = self._goal
        if g == LAMP_ON:
            return self._on["lamp"]
        if g == LAMP_OFF:
            return not self._on["lamp"]
        if g == TV_ON:
            return self._on["tv"]
        if g == TV_OFF:
            return not self._on["tv"]
        return "pillow" in self._visible()

    def _is_success(self) -> bool:
        return self._goal_done()

    def _target_object(self) -> str:
        return {LAMP_ON: "lamp", LAMP_OFF: "lamp", TV_ON: "tv", TV_OFF: "tv"}.get(
            self._goal, "pillow"
        )

    def _task_reward(self) -> float:
        """Hand-tuned reward (E2E / Oracle only): 1 on success, 0.1 while the target object is
        in view (toggle it now), else a step cost of -0.01."""
        if self._is_success():
            return 1.0
        return 0.1 if self._target_object() in self._visible() else -0.01

    # ----------------------------------------------------------------- scripted solver
    def _field(self, obj: str) -> np.ndarray:
        """BFS distance (actions) from every lattice pose to a pose that sees ``obj``."""
        cache = self._cache[self._plan_id]
        if obj in cache.fields:
            return cache.fields[obj]
        n = len(cache.cells)
        dist = np.full((n, N_HEADINGS), np.iinfo(np.int32).max, dtype=np.int64)
        queue: deque[tuple[int, int]] = deque()
        for k, h in np.argwhere(cache.visible[obj]):
            dist[k, h] = 0
            queue.append((int(k), int(h)))
        while queue:
            k, h = queue.popleft()
            for nk, nh in self._lattice_neighbours(cache, k, h):
                if dist[nk, nh] > dist[k, h] + 1:
                    dist[nk, nh] = dist[k, h] + 1
                    queue.append((nk, nh))
        cache.fields[obj] = dist
        return dist

    def _lattice_neighbours(self, cache: _PlanCache, k: int, h: int) -> list[tuple[int, int]]:
        out = [(k, (h + 1) % N_HEADINGS), (k, (h - 1) % N_HEADINGS)]
        if h % 2 == 0:  # moves stay on the lattice only along the axes
            for a in MOVE_OFFSETS:
                target = move_target(cache.cells[k], h, a)
                nk = cache.index.get((round(target[0] / GRID), round(target[1] / GRID)))
                if nk is not None and can_move(cache.occ, cache.cells[k], target):
                    out.append((nk, h))
        return out

    def _pose_distance(self, pos: np.ndarray, h: int, dist: np.ndarray, exact: bool) -> float:
        """BFS distance of a pose: its lattice node's (``exact``: inf when off the lattice)."""
        cache = self._cache[self._plan_id]
        k = cache.index.get((round(pos[0] / GRID), round(pos[1] / GRID)))
        if k is None:
            return math.inf
        off_lattice = np.abs(cache.cells[k] - pos).max() > 1e-6
        if off_lattice and exact:
            return math.inf
        return float(dist[k, h]) + (0.5 if off_lattice else 0.0)

    def oracle_action(self) -> int:
        """The scripted solver (privileged state): BFS on the pose lattice to a pose where the
        target object is in view, then toggle it."""
        obj = self._target_object()
        if obj in self._visible():
            if obj == "pillow":
                return ROTATE_LEFT  # already successful; any action
            return TOGGLE_ON if self._goal in (LAMP_ON, TV_ON) else TOGGLE_OFF
        dist = self._field(obj)
        # On the lattice (always, from a reset) the solver stays on it; a pose a policy left
        # off the lattice is approximated by its nearest lattice node.
        exact = math.isfinite(self._pose_distance(self._pos, self._heading, dist, exact=True))
        best, best_a = math.inf, ROTATE_LEFT
        for a in (MOVE_AHEAD, MOVE_BACK, MOVE_LEFT, MOVE_RIGHT, ROTATE_LEFT, ROTATE_RIGHT):
            pos, h = self._next_pose(self._pos, self._heading, a)
            if a in MOVE_OFFSETS and np.array_equal(pos, self._pos):
                continue
            d = self._pose_distance(pos, h, dist, exact)
            if d < best:
                best, best_a = d, a
        return best_a

    # ----------------------------------------------------------------- pair collection
    def exploration_step(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Teleport to a pose whose view intent is uniform over the 5 intents + empty.

        A lattice pose that sees exactly the wanted task object (or none) is drawn, moved off
        the lattice by up to half a cell when the view stays the same, and the seen object's
        on/off state is set to show the intent.
        """
        cache = self._cache[self._plan_id]
        label = int(rng.integers(self.n_intents + 1))
        vis = cache.visible
        count = vis["lamp"].astype(int) + vis["tv"] + vis["pillow"]
        if label == self.empty_intent:
            ok = count == 0
        else:
            obj = ("lamp", "lamp", "tv", "tv", "pillow")[label]
            ok = vis[obj] & (count == 1)
        if not ok.any():
            ok = np.ones_like(count, bool)
        k, h = self._draw_pose(rng, ok)
        self._on = {"lamp": bool(rng.random() < 0.5), "tv": bool(rng.random() < 0.5)}
        if label in (LAMP_ON, LAMP_OFF):
            self._on["lamp"] = label == LAMP_ON
        elif label in (TV_ON, TV_OFF):
            self._on["tv"] = label == TV_ON
        self._pos, self._heading = cache.cells[k].copy(), h
        want = {o for o in TASK_OBJECTS if vis[o][k, h]}
        jitter = cache.cells[k] + rng.uniform(-GRID / 2, GRID / 2, 2)
        if cache.occ.is_free(jitter) and self.visible_objects(jitter, h) == want:
            self._pos = jitter
        self._visible_cache = None
        self._sync_colors()
        return self._observe()

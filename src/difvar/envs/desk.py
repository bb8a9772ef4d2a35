"""Desk (paper App. B.3, modified from CALVIN): a Franka Panda at a desk with a drawer, a sliding
door, a button wired to an alarm clock, a switch driving a light bulb, and a pill case.

The world, built for speed and learnability on CPUs:

* the Panda (pybullet_data kinematics, low-poly visuals) is kinematic: its fingertip point moves
  by inverse kinematics, the gripper points straight down and its fingers close along world y;
* the desk is a URDF of primitives that difvar generates (:func:`desk_urdf`) with prismatic
  joints for the drawer, the sliding door, the switch handle and the button cap;
* contact is computed geometrically on axis-aligned footprints: the two fingers (and a held pill
  case) cannot enter any solid; a horizontal move into the switch handle, the drawer front or the
  door knob pushes it along its rail; a move down onto the button presses it; closing the
  fingers grasps a knob, the switch handle or the pill case only when that part lies between the
  open fingers at finger height; a held knob drags its slider along its rail (and only there);
  a released pill case falls onto whatever is below it (the drawer floor moves it with the
  drawer). Nothing else moves the pill case, so "lifted and touched only by the robot" (CALVIN)
  is "held by the gripper and 5 cm above where it last rested".

Actions (a documented simplification of CALVIN's 7-D relative end-effector control): 9 discrete
actions, stay, +x, -x, +y, -y, up, down (steps of ``action_step`` = 3 cm), open, close. Every
Desk task needs a vertical gripper only, so CALVIN's three rotation dimensions add nothing but
search; and the intrinsic-reward PPO used here (SB3, categorical policy, < 1M steps on 2 cores)
learns discrete moves far faster than a 7-D Gaussian policy.

Intents (env order): activate the light bulb, deactivate the light bulb, mute the alarm clock,
pick up the pill case. Episode length 100 (paper). Success (CALVIN): the bulb or the LED changed
state (the light tasks start with the bulb in the opposite state; the alarm always starts
ringing, LED green, and a press latches it muted, LED red); the pill case lifted > 5 cm by the
robot only. The pill case starts on the desk or inside the closed drawer (then the drawer must
be opened first).

Current sound S_t: the intent whose effect the camera shows, in priority order (1) the pill case
lifted, (2) the LED red and in view, (3) the bulb in view: lit = "activate", dark =
"deactivate"; otherwise (the arm hides the bulb) none. The view, not the episode's history,
decides (as in Home and the authors' iTHOR code): one image cannot show a *change*, and labels
that depend on the bulb at the start made the empty head unlearnable and let PPO earn the
"deactivate" and "mute" rewards by hiding the alarm clock behind the gripper (README, "Desk
labels"). Each
light task starts in the opposite state, so its goal's view appears only once it is reached.
"In view": at least half of a few points on the bulb (the LED) are not hidden by the arm or
the pill case (ray tests against the arm's primitives).

Unseen domain: another desk (colours, cabinet, floor and wall), the drawer, button, switch,
light bulb and alarm clock (LED) in other places, and another pill case (shape and colours).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from difvar.envs.assets_robots import lowpoly_panda_urdf
from difvar.envs.assets_urdf import RGBA, Joint, Primitive, UrdfBuilder
from difvar.envs.base import Camera, CommandEnv, quat_down

# ----------------------------------------------------------------------------- geometry (m)
# World frame: robot base at the origin facing +x, desk top surface at z = 0.
DESK_FRONT_X = 0.40
DESK_BACK_X = 0.86
DESK_HALF_Y = 0.50
DESK_TOP_THICKNESS = 0.03
APRON_BOTTOM_Z = -0.15
FLOOR_Z = -0.75
LEG_SIZE = 0.05
CABINET_X0 = 0.70
CABINET_TOP = 0.20
CABINET_HALF_Y = 0.42
BACK_WALL_X = 0.90
BACK_WALL_TOP = 1.2
SIDE_WALL_Y = 1.0
FLOOR_X0 = -0.8

DRAWER_HALF_Y = 0.15
DRAWER_DEPTH = 0.28
DRAWER_PANEL_T = 0.015
DRAWER_FRONT_CLOSED_X = 0.395  # the front face, 5 mm proud of the desk apron
DRAWER_PANEL_Z = (-0.14, -0.035)
DRAWER_WALL_TOP = -0.04
DRAWER_WALL_T = 0.01
DRAWER_FLOOR_TOP = -0.115
DRAWER_FLOOR_T = 0.01
DRAWER_MAX_OPEN = 0.16
DRAWER_KNOB_LENGTH = 0.05
DRAWER_KNOB_HALF_Y = 0.0075
DRAWER_KNOB_Z = (-0.095, -0.075)

DOOR_PANEL_X = (0.685, 0.70)
DOOR_HALF_Y = 0.19
DOOR_Z = (0.01, 0.19)
DOOR_TRAVEL = 0.42
DOOR_KNOB_X = (0.645, 0.685)
DOOR_KNOB_HALF_Y = 0.0075
DOOR_KNOB_Z = (0.06, 0.14)

SWITCH_HALF = 0.015
SWITCH_HEIGHT = 0.045
SWITCH_TRAVEL = 0.08
SWITCH_ON_Q = SWITCH_TRAVEL / 2  # the bulb is lit when the handle is past the middle
SWITCH_RAIL_HALF_Y = 0.01
SWITCH_RAIL_TOP = 0.002  # a flush slot, drawn a hair above the desk top

BUTTON_HOUSING_R = 0.035
BUTTON_HOUSING_TOP = 0.008
BUTTON_CAP_R = 0.025
BUTTON_CAP_TOP = 0.02
BUTTON_TRAVEL = 0.012
BUTTON_PRESS_DEPTH = 0.008

BULB_X = 0.78
BULB_SOCKET = (0.02, 0.03)  # radius, height
BULB_RADIUS = 0.035
CLOCK_X = 0.775
CLOCK_SIZE = (0.06, 0.15, 0.09)
LED_SIZE = (0.006, 0.07, 0.035)

# Gripper: Panda fingers, modelled as boxes below the grasp target.
FINGER_HALF_X = 0.01
FINGER_T = 0.02  # thickness along the closing axis (world y)
FINGER_PAD = 0.035  # height of the finger pads above the fingertip point
MAX_OPENING = 0.08
TIP_CLEARANCE = 0.005  # fingertip height above a supporting surface
FINGERTIP_BELOW_TARGET = 0.007  # Panda fingertips sit this far below ``panda_grasptarget``
LIFT_HEIGHT = 0.05  # CALVIN's "lifted": more than 5 cm above where it rested
CASE_DRAWER_DX = (0.05, 0.09)  # case centre behind the drawer front face, when in the drawer
CASE_DRAWER_DY = 0.06  # |case centre - drawer centre| along y, when in the drawer

# Workspace of the fingertip point (reachable with the gripper pointing down).
WS_LO = np.array([0.20, -0.36, -0.12])
WS_HI = np.array([0.66, 0.36, 0.30])
START_LO = np.array([0.42, -0.30, 0.10])
START_HI = np.array([0.62, 0.30, 0.25])
SAFE_Z = 0.08  # the scripted solver travels at this height
# Start-state distribution: with this probability an episode starts near a task object (the
# switch, the button, the pill case or the drawer knob, one drawn at random, not the goal's),
# within START_NEAR_STEPS action steps of where the solver would approach it, and above it.
START_NEAR_TASK = 0.5
START_NEAR_STEPS = 2
# Pair collection (exploration_step): where the arm can hide the bulb or the alarm clock.
NEAR_CABINET_LO = np.array([0.52, -0.36, 0.12])
EXPLORE_NEAR_CABINET = 0.35
EXPLORE_TRIES = 12
PANDA_REST = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]
IK_TOLERANCE = 0.002
IK_MAX_PASSES = 4

MOVES = np.array(
    [[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
    dtype=np.float64,
)
ACT_STAY, ACT_UP, ACT_DOWN, ACT_OPEN, ACT_CLOSE = 0, 5, 6, 7, 8
N_ACTIONS = 9
ACTION_NAMES = ("stay", "+x", "-x", "+y", "-y", "up", "down", "open", "close")

INTENT_LIGHT_ON, INTENT_LIGHT_OFF, INTENT_MUTE, INTENT_PICK = range(4)
EPS = 1e-6

BULB_ON_RGBA: RGBA = (1.0, 0.93, 0.35, 1.0)
BULB_OFF_RGBA: RGBA = (0.62, 0.62, 0.58, 1.0)
LED_RINGING_RGBA: RGBA = (0.1, 0.85, 0.2, 1.0)
LED_MUTED_RGBA: RGBA = (1.0, 0.08, 0.05, 1.0)

Rect = tuple[float, float, float, float]  # x0, x1, y0, y1


@dataclass(frozen=True)
class DeskLayout:
    """Where things are and what they look like, per domain (metres, RGBA)."""

    drawer_y: float
    button_xy: tuple[float, float]
    switch_x0: float  # handle centre x at q = 0 (off end)
    switch_y: float
    bulb_y: float
    clock_y: float
    case_region: tuple[float, float, float, float]  # x0, x1, y0, y1 of the case centre on the desk
    case_size: tuple[float, float, float]  # x (long), y (closing axis), z
    case_rgba: RGBA
    case_lid_rgba: RGBA
    desk_rgba: RGBA
    apron_rgba: RGBA
    cabinet_rgba: RGBA
    cabinet_front_rgba: RGBA
    door_rgba: RGBA
    drawer_rgba: RGBA
    knob_rgba: RGBA
    floor_rgba: RGBA
    wall_rgba: RGBA
    button_rgba: RGBA
    switch_rgba: RGBA
    clock_rgba: RGBA
    extras: tuple[Primitive, ...] = field(default_factory=tuple)


LAYOUTS: dict[str, DeskLayout] = {
    "original": DeskLayout(
        drawer_y=0.17,
        button_xy=(0.58, -0.26),
        switch_x0=0.48,
        switch_y=-0.10,
        bulb_y=-0.24,
        clock_y=0.18,
        case_region=(0.47, 0.60, 0.08, 0.30),
        case_size=(0.07, 0.035, 0.025),
        case_rgba=(0.15, 0.35, 0.85, 1.0),
        case_lid_rgba=(0.95, 0.95, 0.95, 1.0),
        desk_rgba=(0.74, 0.56, 0.38, 1.0),
        apron_rgba=(0.60, 0.44, 0.29, 1.0),
        cabinet_rgba=(0.66, 0.50, 0.34, 1.0),
        cabinet_front_rgba=(0.30, 0.22, 0.15, 1.0),
        door_rgba=(0.83, 0.80, 0.74, 1.0),
        drawer_rgba=(0.80, 0.66, 0.48, 1.0),
        knob_rgba=(0.15, 0.15, 0.15, 1.0),
        floor_rgba=(0.45, 0.47, 0.50, 1.0),
        wall_rgba=(0.86, 0.88, 0.90, 1.0),
        button_rgba=(0.9, 0.1, 0.1, 1.0),
        switch_rgba=(0.2, 0.2, 0.22, 1.0),
        clock_rgba=(0.25, 0.28, 0.40, 1.0),
    ),
    "unseen": DeskLayout(
        drawer_y=-0.16,
        button_xy=(0.56, 0.26),
        switch_x0=0.48,
        switch_y=0.10,
        bulb_y=0.26,
        clock_y=-0.16,
        case_region=(0.47, 0.60, -0.30, -0.02),
        case_size=(0.06, 0.04, 0.03),
        case_rgba=(0.95, 0.55, 0.10, 1.0),
        case_lid_rgba=(0.55, 0.20, 0.55, 1.0),
        desk_rgba=(0.88, 0.88, 0.90, 1.0),
        apron_rgba=(0.35, 0.36, 0.40, 1.0),
        cabinet_rgba=(0.28, 0.30, 0.34, 1.0),
        cabinet_front_rgba=(0.10, 0.10, 0.12, 1.0),
        door_rgba=(0.55, 0.75, 0.70, 1.0),
        drawer_rgba=(0.45, 0.46, 0.52, 1.0),
        knob_rgba=(0.85, 0.75, 0.2, 1.0),
        floor_rgba=(0.62, 0.52, 0.42, 1.0),
        wall_rgba=(0.70, 0.78, 0.88, 1.0),
        button_rgba=(0.1, 0.3, 0.95, 1.0),
        switch_rgba=(0.75, 0.75, 0.78, 1.0),
        clock_rgba=(0.75, 0.70, 0.62, 1.0),
    ),
}


def _box(
    center: tuple[float, float, float], size: tuple[float, float, float], rgba: RGBA, name: str = ""
) -> Primitive:
    return Primitive("box", size, center, rgba=rgba, name=name)


def desk_urdf(layout: DeskLayout) -> Path:
    """Generate (once, cached) the desk URDF of a layout.

    Links: ``desk`` (base: top, apron, legs, cabinet, floor, wall, fixed fixtures), ``drawer``
    (prismatic, axis -x, q = opening in [0, 0.16] m), ``door`` (prismatic, axis +y), ``switch``
    (prismatic, axis +x, q in [0, 0.08] m), ``button`` (prismatic, axis -z), ``bulb`` and ``led``
    (fixed; the env recolours them).
    """
    lo = layout
    b = UrdfBuilder("difvar_desk")
    top_c = ((DESK_FRONT_X + DESK_BACK_X) / 2, 0.0, -DESK_TOP_THICKNESS / 2)
    top_s = (DESK_BACK_X - DESK_FRONT_X, 2 * DESK_HALF_Y, DESK_TOP_THICKNESS)
    apron_h = -DESK_TOP_THICKNESS - APRON_BOTTOM_Z
    apron_c = (top_c[0], 0.0, APRON_BOTTOM_Z + apron_h / 2)
    leg_h = APRON_BOTTOM_Z - FLOOR_Z
    parts = [
        _box(top_c, top_s, lo.desk_rgba),
        _box(apron_c, (top_s[0], top_s[1], apron_h), lo.apron_rgba),
        # Floor, back wall (behind the cabinet) and side wall (behind the desk as the camera
        # sees it): large boxes, a few triangles each.
        _box(
            ((FLOOR_X0 + BACK_WALL_X) / 2, (SIDE_WALL_Y - 1.0) / 2, FLOOR_Z - 0.01),
            (BACK_WALL_X - FLOOR_X0, SIDE_WALL_Y + 1.0, 0.02),
            lo.floor_rgba,
        ),
        _box(
            (BACK_WALL_X + 0.01, (SIDE_WALL_Y - 1.0) / 2, (FLOOR_Z + BACK_WALL_TOP) / 2),
            (0.02, SIDE_WALL_Y + 1.0, BACK_WALL_TOP - FLOOR_Z),
            lo.wall_rgba,
        ),
        _box(
            ((FLOOR_X0 + BACK_WALL_X) / 2, SIDE_WALL_Y + 0.01, (FLOOR_Z + BACK_WALL_TOP) / 2),
            (BACK_WALL_X - FLOOR_X0, 0.02, BACK_WALL_TOP - FLOOR_Z),
            lo.wall_rgba,
        ),
        # Robot pedestal.
        _box((0.0, 0.0, FLOOR_Z / 2 - 0.005), (0.16, 0.16, -FLOOR_Z - 0.01), (0.55, 0.55, 0.58, 1)),
        # Cabinet on the desk (body, dark front openings), bulb socket, alarm clock.
        _box(
            ((CABINET_X0 + DESK_BACK_X) / 2 + 0.005, 0.0, CABINET_TOP / 2),
            (DESK_BACK_X - CABINET_X0 - 0.01, 2 * CABINET_HALF_Y, CABINET_TOP),
            lo.cabinet_rgba,
        ),
        _box(
            (CABINET_X0 + 0.0025, 0.0, CABINET_TOP / 2 - 0.005),
            (0.005, 2 * CABINET_HALF_Y - 0.04, CABINET_TOP - 0.03),
            lo.cabinet_front_rgba,
        ),
        Primitive(
            "cylinder",
            (BULB_SOCKET[0], BULB_SOCKET[1], 0.0),
            (BULB_X, lo.bulb_y, CABINET_TOP + BULB_SOCKET[1] / 2),
            rgba=(0.2, 0.2, 0.2, 1),
        ),
        _box((CLOCK_X, lo.clock_y, CABINET_TOP + CLOCK_SIZE[2] / 2), CLOCK_SIZE, lo.clock_rgba),
        # Switch rail and button housing.
        _box(
            (lo.switch_x0 + SWITCH_TRAVEL / 2, lo.switch_y, SWITCH_RAIL_TOP / 2),
            (SWITCH_TRAVEL + 4 * SWITCH_HALF, 2 * SWITCH_RAIL_HALF_Y, SWITCH_RAIL_TOP),
            (0.35, 0.35, 0.38, 1),
        ),
        Primitive(
            "cylinder",
            (BUTTON_HOUSING_R, BUTTON_HOUSING_TOP, 0.0),
            (*lo.button_xy, BUTTON_HOUSING_TOP / 2),
            rgba=(0.25, 0.25, 0.25, 1),
        ),
        *lo.extras,
    ]
    for sx in (DESK_FRONT_X + LEG_SIZE, DESK_BACK_X - LEG_SIZE):
        for sy in (-DESK_HALF_Y + LEG_SIZE, DESK_HALF_Y - LEG_SIZE):
            parts.append(
                _box((sx, sy, FLOOR_Z + leg_h / 2), (LEG_SIZE, LEG_SIZE, leg_h), lo.apron_rgba)
            )
    b.link("desk", parts)

    # Drawer: link frame at the closed front face (x), drawer centre (y), z = 0.
    pz0, pz1 = DRAWER_PANEL_Z
    wall_h = DRAWER_WALL_TOP - (DRAWER_FLOOR_TOP - DRAWER_FLOOR_T)
    wall_zc = (DRAWER_WALL_TOP + DRAWER_FLOOR_TOP - DRAWER_FLOOR_T) / 2
    inner = DRAWER_DEPTH - DRAWER_PANEL_T
    b.link(
        "drawer",
        [
            _box(
                (DRAWER_PANEL_T / 2, 0.0, (pz0 + pz1) / 2),
                (DRAWER_PANEL_T, 2 * DRAWER_HALF_Y, pz1 - pz0),
                lo.drawer_rgba,
            ),
            _box(
                (DRAWER_PANEL_T + inner / 2, 0.0, DRAWER_FLOOR_TOP - DRAWER_FLOOR_T / 2),
                (inner, 2 * DRAWER_HALF_Y, DRAWER_FLOOR_T),
                lo.apron_rgba,
            ),
            _box(
                (DRAWER_PANEL_T + inner / 2, DRAWER_HALF_Y - DRAWER_WALL_T / 2, wall_zc),
                (inner, DRAWER_WALL_T, wall_h),
                lo.drawer_rgba,
            ),
            _box(
                (DRAWER_PANEL_T + inner / 2, -DRAWER_HALF_Y + DRAWER_WALL_T / 2, wall_zc),
                (inner, DRAWER_WALL_T, wall_h),
                lo.drawer_rgba,
            ),
            _box(
                (DRAWER_DEPTH - DRAWER_WALL_T / 2, 0.0, wall_zc),
                (DRAWER_WALL_T, 2 * DRAWER_HALF_Y, wall_h),
                lo.drawer_rgba,
            ),
            _box(
                (-DRAWER_KNOB_LENGTH / 2, 0.0, sum(DRAWER_KNOB_Z) / 2),
                (DRAWER_KNOB_LENGTH, 2 * DRAWER_KNOB_HALF_Y, DRAWER_KNOB_Z[1] - DRAWER_KNOB_Z[0]),
                lo.knob_rgba,
            ),
        ],
    )
    b.joint(
        Joint(
            "drawer_joint",
            "prismatic",
            "desk",
            "drawer",
            xyz=(DRAWER_FRONT_CLOSED_X, lo.drawer_y, 0.0),
            axis=(-1, 0, 0),
            lower=0.0,
            upper=DRAWER_MAX_OPEN,
        )
    )
    # Sliding door: link frame at the door centre for q = 0 (y = -DOOR_TRAVEL / 2).
    b.link(
        "door",
        [
            _box(
                (sum(DOOR_PANEL_X) / 2, 0.0, sum(DOOR_Z) / 2),
                (DOOR_PANEL_X[1] - DOOR_PANEL_X[0], 2 * DOOR_HALF_Y, DOOR_Z[1] - DOOR_Z[0]),
                lo.door_rgba,
            ),
            _box(
                (sum(DOOR_KNOB_X) / 2, 0.0, sum(DOOR_KNOB_Z) / 2),
                (
                    DOOR_KNOB_X[1] - DOOR_KNOB_X[0],
                    2 * DOOR_KNOB_HALF_Y,
                    DOOR_KNOB_Z[1] - DOOR_KNOB_Z[0],
                ),
                lo.knob_rgba,
            ),
        ],
    )
    b.joint(
        Joint(
            "door_joint",
            "prismatic",
            "desk",
            "door",
            xyz=(0.0, -DOOR_TRAVEL / 2, 0.0),
            axis=(0, 1, 0),
            lower=0.0,
            upper=DOOR_TRAVEL,
        )
    )
    b.link(
        "switch",
        [
            _box(
                (0.0, 0.0, SWITCH_HEIGHT / 2),
                (2 * SWITCH_HALF, 2 * SWITCH_HALF, SWITCH_HEIGHT),
                lo.switch_rgba,
            )
        ],
    )
    b.joint(
        Joint(
            "switch_joint",
            "prismatic",
            "desk",
            "switch",
            xyz=(lo.switch_x0, lo.switch_y, 0.0),
            axis=(1, 0, 0),
            lower=0.0,
            upper=SWITCH_TRAVEL,
        )
    )
    b.link(
        "button",
        [
            Primitive(
                "cylinder",
                (BUTTON_CAP_R, BUTTON_CAP_TOP, 0.0),
                (0.0, 0.0, BUTTON_CAP_TOP / 2),
                rgba=lo.button_rgba,
            )
        ],
    )
    b.joint(
        Joint(
            "button_joint",
            "prismatic",
            "desk",
            "button",
            xyz=(*lo.button_xy, 0.0),
            axis=(0, 0, -1),
            lower=0.0,
            upper=BUTTON_TRAVEL,
        )
    )
    b.link("bulb", [Primitive("sphere", (BULB_RADIUS, 0.0, 0.0), rgba=BULB_OFF_RGBA)])
    b.joint(
        Joint(
            "bulb_joint",
            "fixed",
            "desk",
            "bulb",
            xyz=(BULB_X, lo.bulb_y, CABINET_TOP + BULB_SOCKET[1] + BULB_RADIUS * 0.85),
        )
    )
    b.link("led", [_box((0.0, 0.0, 0.0), LED_SIZE, LED_RINGING_RGBA)])
    b.joint(
        Joint(
            "led_joint",
            "fixed",
            "desk",
            "led",
            xyz=(
                CLOCK_X - CLOCK_SIZE[0] / 2 - LED_SIZE[0] / 2,
                lo.clock_y,
                CABINET_TOP + CLOCK_SIZE[2] * 0.62,
            ),
        )
    )
    return b.write()


def pill_case_urdf(layout: DeskLayout) -> Path:
    """The pill case of a layout: a box with a lid stripe; the link frame is its centre."""
    sx, sy, sz = layout.case_size
    b = UrdfBuilder("difvar_pill_case")
    b.link(
        "case",
        [
            _box((0.0, 0.0, -0.1 * sz), (sx, sy, 0.8 * sz), layout.case_rgba),
            _box((0.0, 0.0, 0.4 * sz), (sx * 1.02, sy * 1.02, 0.2 * sz), layout.case_lid_rgba),
        ],
        mass=0.05,
    )
    return b.write()


def _overlap(a: Rect, b: Rect) -> bool:
    return a[0] < b[1] - EPS and b[0] < a[1] - EPS and a[2] < b[3] - EPS and b[2] < a[3] - EPS


@dataclass(frozen=True)
class Column:
    """A solid seen from above: footprint, top height, owner (what pushing it moves)."""

    rect: Rect
    top: float
    owner: str


@dataclass
class Slider:
    """A prismatic part: joint position ``q`` in ``[0, hi]`` and the world axis it moves along.

    ``sign`` = world displacement along ``axis`` per unit of ``q``; ``push`` = the world move
    directions (+1 / -1 along ``axis``) in which a finger pushing the part moves it.
    """

    name: str
    joint: int
    axis: int
    sign: float
    hi: float
    push: tuple[int, ...]
    q: float = 0.0


class DeskEnv(CommandEnv):
    """The Desk task. See the module docstring; extra args beyond :class:`CommandEnv`:

    Args:
        action_step: fingertip displacement per move action (m).
        camera: override the static camera.
        start_near_task: probability that an episode starts near a task object (any of them,
            drawn at random; see ``START_NEAR_TASK``), else anywhere over the desk. Training and
            evaluation use the same distribution.
    """

    intent_names = (
        "activate light bulb",
        "deactivate light bulb",
        "mute alarm clock",
        "pick up pill case",
    )
    robot_dim = 4

    def __init__(
        self,
        sounds: str = "mix-desk",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 100,
        action_step: float = 0.03,
        camera: Camera | None = None,
        start_near_task: float = START_NEAR_TASK,
        **kwargs: Any,
    ) -> None:
        if not 0.0 <= start_near_task <= 1.0:
            raise ValueError(f"start_near_task must be in [0, 1], got {start_near_task}")
        self.start_near_task = float(start_near_task)
        if domain not in LAYOUTS:
            raise ValueError(f"domain must be one of {tuple(LAYOUTS)}, got {domain!r}")
        self.layout = LAYOUTS[domain]
        self.action_step = float(action_step)
        self.camera = camera or Camera(
            eye=(0.25, -1.30, 0.95), target=(0.50, 0.02, -0.05), fov=35.0, far=4.0
        )
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self._tip = np.zeros(3)
        self._opening = MAX_OPENING
        self._held: str | None = None
        self._case_xyz = np.zeros(3)  # centre of the case
        self._case_parent = "desk"
        self._case_drawer_dx = 0.0
        self._case_rest_bottom = 0.0
        self._case_offset = 0.0  # tip z - case bottom while held
        self._muted = False
        super().__init__(
            sounds=sounds,
            domain=domain,
            image_size=image_size,
            episode_length=episode_length,
            **kwargs,
        )

    # ----------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        c = self.client
        self.desk = c.loadURDF(str(desk_urdf(self.layout)), useFixedBase=True)
        joints = {
            c.getJointInfo(self.desk, j)[1].decode(): j for j in range(c.getNumJoints(self.desk))
        }
        lo = self.layout
        self._sliders = {
            "drawer": Slider("drawer", joints["drawer_joint"], 0, -1.0, DRAWER_MAX_OPEN, (1,)),
            "door": Slider("door", joints["door_joint"], 1, 1.0, DOOR_TRAVEL, (1, -1)),
            "switch": Slider("switch", joints["switch_joint"], 0, 1.0, SWITCH_TRAVEL, (1, -1)),
        }
        self._button_joint = joints["button_joint"]
        self._button_q = 0.0
        self._bulb_link = joints["bulb_joint"]
        self._led_link = joints["led_joint"]
        self._bulb_points = self._probe_points(self._bulb_link, (0.6 * BULB_RADIUS,))
        self._led_points = self._probe_points(
            self._led_link, (0.35 * LED_SIZE[1], 0.3 * LED_SIZE[2])
        )
        self.case = c.loadURDF(str(pill_case_urdf(lo)), useFixedBase=False)
        self.robot = c.loadURDF(lowpoly_panda_urdf(), useFixedBase=True)
        names = {
            c.getJointInfo(self.robot, j)[12].decode(): j for j in range(c.getNumJoints(self.robot))
        }
        self._tip_link = names["panda_grasptarget"]
        self._finger_joints = [names["panda_leftfinger"], names["panda_rightfinger"]]
        self._arm_joints = list(range(7))
        for j, q in zip(self._arm_joints, PANDA_REST, strict=True):
            c.resetJointState(self.robot, j, q)
        self._down = quat_down(0.0)
        self._bulb_shown: bool | None = None
        self._ik_goal: np.ndarray | None = None
        self._led_shown: bool | None = None

    def _probe_points(self, link: int, offsets: tuple[float, ...]) -> np.ndarray:
        """Points on a fixed desk part for the visibility test, ``(K, 3)`` m: the link's centre
        and the centre moved by each offset (m) along world y and z, both signs."""
        centre = np.asarray(self.client.getLinkState(self.desk, link)[0], dtype=np.float64)
        pts = [centre]
        for d in offsets:
            for axis in (1, 2):
                for sign in (-1.0, 1.0):
                    q = centre.copy()
                    q[axis] += sign * d
                    pts.append(q)
        return np.stack(pts)

    def _in_view(self, points: np.ndarray) -> bool:
        """Whether at least half of ``points`` are hidden neither by the arm nor by the pill
        case, seen from the camera (ray tests; rays stop 1 cm short of each point)."""
        eye = np.asarray(self._current_camera().eye, dtype=np.float64)
        d = points - eye
        ends = points - 0.01 * d / np.linalg.norm(d, axis=1, keepdims=True)
        hits = self.client.rayTestBatch([eye.tolist()] * len(points), ends.tolist())
        hidden = sum(h[0] in (self.robot, self.case) for h in hits)
        return 2 * hidden <= len(points)

    def bulb_in_view(self) -> bool:
        """Whether the camera sees the light bulb (not hidden by the arm or the pill case)."""
        return self._in_view(self._bulb_points)

    def led_in_view(self) -> bool:
        """Whether the camera sees the alarm clock's LED."""
        return self._in_view(self._led_points)

    # ----------------------------------------------------------------- state helpers
    @property
    def bulb_on(self) -> bool:
        """Whether the light bulb is lit (the switch handle is past the middle of its rail)."""
        return self._sliders["switch"].q > SWITCH_ON_Q

    @property
    def muted(self) -> bool:
        """Whether the alarm clock has been muted (its LED is red)."""
        return self._muted

    def tip_position(self) -> np.ndarray:
        """Commanded fingertip point ``(3,)`` m (the arm follows it by IK)."""
        return self._tip.copy()

    def _drawer_front(self) -> float:
        return DRAWER_FRONT_CLOSED_X - self._sliders["drawer"].q

    def _switch_x(self) -> float:
        return self.layout.switch_x0 + self._sliders["switch"].q

    def _door_y(self) -> float:
        return -DOOR_TRAVEL / 2 + self._sliders["door"].q

    def _case_rect(self, xyz: np.ndarray | None = None) -> Rect:
        x, y = (self._case_xyz if xyz is None else xyz)[:2]
        hx, hy = self.layout.case_size[0] / 2, self.layout.case_size[1] / 2
        return (x - hx, x + hx, y - hy, y + hy)

    def _case_bottom(self) -> float:
        return float(self._case_xyz[2] - self.layout.case_size[2] / 2)

    def case_lifted(self) -> bool:
        """CALVIN's "lifted": held by the gripper, more than 5 cm above where it rested."""
        return self._held == "case" and self._case_bottom() > self._case_rest_bottom + LIFT_HEIGHT

    def _columns(self, pressing: bool = False) -> list[Column]:
        """All solids as (footprint, top, owner), given the current joint positions.

        The button cap's top is its current height, or its fully pressed height when
        ``pressing`` (fingers coming down on it push it in).
        """
        lo = self.layout
        cols = [
            Column((DESK_FRONT_X, DESK_BACK_X, -DESK_HALF_Y, DESK_HALF_Y), 0.0, "desk"),
            Column(
                (CABINET_X0, DESK_BACK_X, -CABINET_HALF_Y, CABINET_HALF_Y), CABINET_TOP, "cabinet"
            ),
        ]
        dy = self._door_y()
        cols.append(Column((*DOOR_PANEL_X, dy - DOOR_HALF_Y, dy + DOOR_HALF_Y), DOOR_Z[1], "door"))
        cols.append(
            Column(
                (*DOOR_KNOB_X, dy - DOOR_KNOB_HALF_Y, dy + DOOR_KNOB_HALF_Y), DOOR_KNOB_Z[1], "door"
            )
        )
        sy = lo.switch_y  # the rail is a flush slot in the desk top: not a solid
        hx = self._switch_x()
        cols.append(
            Column(
                (hx - SWITCH_HALF, hx + SWITCH_HALF, sy - SWITCH_HALF, sy + SWITCH_HALF),
                SWITCH_HEIGHT,
                "switch",
            )
        )
        bx, by = lo.button_xy
        cols.append(
            Column(
                (
                    bx - BUTTON_HOUSING_R,
                    bx + BUTTON_HOUSING_R,
                    by - BUTTON_HOUSING_R,
                    by + BUTTON_HOUSING_R,
                ),
                BUTTON_HOUSING_TOP,
                "desk",
            )
        )
        cols.append(
            Column(
                (bx - BUTTON_CAP_R, bx + BUTTON_CAP_R, by - BUTTON_CAP_R, by + BUTTON_CAP_R),
                BUTTON_CAP_TOP - (BUTTON_TRAVEL if pressing else self._button_q),
                "button",
            )
        )
        xf, yd = self._drawer_front(), lo.drawer_y
        x_in0, x_back = xf + DRAWER_PANEL_T, xf + DRAWER_DEPTH
        cols += [
            Column(
                (xf, x_in0, yd - DRAWER_HALF_Y, yd + DRAWER_HALF_Y), DRAWER_PANEL_Z[1], "drawer"
            ),
            Column(
                (x_in0, x_back, yd - DRAWER_HALF_Y, yd - DRAWER_HALF_Y + DRAWER_WALL_T),
                DRAWER_WALL_TOP,
                "drawer",
            ),
            Column(
                (x_in0, x_back, yd + DRAWER_HALF_Y - DRAWER_WALL_T, yd + DRAWER_HALF_Y),
                DRAWER_WALL_TOP,
                "drawer",
            ),
            Column(
                (x_back - DRAWER_WALL_T, x_back, yd - DRAWER_HALF_Y, yd + DRAWER_HALF_Y),
                DRAWER_WALL_TOP,
                "drawer",
            ),
            Column(
                (x_in0, x_back, yd - DRAWER_HALF_Y, yd + DRAWER_HALF_Y),
                DRAWER_FLOOR_TOP,
                "drawer_floor",
            ),
            Column(
                (xf - DRAWER_KNOB_LENGTH, xf, yd - DRAWER_KNOB_HALF_Y, yd + DRAWER_KNOB_HALF_Y),
                DRAWER_KNOB_Z[1],
                "drawer",
            ),
        ]
        if self._held != "case":
            cols.append(Column(self._case_rect(), self._case_bottom() + lo.case_size[2], "case"))
        return cols

    def _finger_rects(self, tip: np.ndarray, opening: float) -> list[Rect]:
        tx, ty = float(tip[0]), float(tip[1])
        h = opening / 2
        return [
            (tx - FINGER_HALF_X, tx + FINGER_HALF_X, ty + h, ty + h + FINGER_T),
            (tx - FINGER_HALF_X, tx + FINGER_HALF_X, ty - h - FINGER_T, ty - h),
        ]

    def _support(self, rects: list[Rect], cols: list[Column]) -> tuple[float, str]:
        """Highest top under any of ``rects`` and its owner (the floor when nothing is below)."""
        best, owner = FLOOR_Z, "floor"
        for col in cols:
            if col.top > best and any(_overlap(r, col.rect) for r in rects):
                best, owner = col.top, col.owner
        return best, owner

    def _blockers(self, tip: np.ndarray) -> list[Column]:
        """Solids the fingers (and a held case) would penetrate with the fingertip at ``tip``."""
        cols = self._columns()
        out = [
            c
            for c in cols
            if c.top > tip[2] - TIP_CLEARANCE + EPS
            and any(_overlap(r, c.rect) for r in self._finger_rects(tip, self._opening))
        ]
        if self._held == "case":
            bottom = tip[2] - self._case_offset
            rect = self._case_rect(np.r_[tip[:2], 0.0])
            out += [c for c in cols if c.top > bottom + EPS and _overlap(rect, c.rect)]
        return out

    # ----------------------------------------------------------------- reset
    def _reset_scene(self, rng: np.random.Generator) -> None:
        goal = self._goal
        self._held = None
        self._opening = MAX_OPENING
        self._muted = False
        self._button_q = 0.0
        self._sliders["door"].q = float(rng.uniform(0, DOOR_TRAVEL))
        if goal == INTENT_LIGHT_ON:
            on = False
        elif goal == INTENT_LIGHT_OFF:
            on = True
        else:
            on = bool(rng.random() < 0.5)
        self._set_switch(on, rng)
        in_drawer = bool(rng.random() < 0.5)
        self._sliders["drawer"].q = (
            0.0 if in_drawer or rng.random() < 0.5 else float(rng.uniform(0, DRAWER_MAX_OPEN))
        )
        self._place_case(in_drawer, rng)
        self._tip = self._free_start(rng)
        if rng.random() < self.start_near_task:
            self._tip = self._start_near(int(rng.integers(self.n_intents)), rng)
        self._sync(full=True)

    def _start_near(self, task: int, rng: np.random.Generator) -> np.ndarray:
        """A fingertip start within ``START_NEAR_STEPS`` steps of where the solver would first
        approach ``task``'s object (drawn independently of the episode's goal), never below
        that point, lifted above anything under the fingers."""
        goal, opening = self._goal, self._opening
        self._goal, self._opening = task, 0.0  # the approach point, not "close the fingers"
        try:
            _, target = self._plan()
        finally:
            self._goal, self._opening = goal, opening
        offset = rng.integers(-START_NEAR_STEPS, START_NEAR_STEPS + 1, size=3).astype(float)
        offset[2] = abs(offset[2])
        if rng.random() < 0.5:
            self._opening = 0.0
        tip = np.clip(target + offset * self.action_step, WS_LO, WS_HI)
        return self._free_start(rng, tip, tip)

    def _set_switch(self, on: bool, rng: np.random.Generator) -> None:
        margin = 0.01
        lo, hi = (SWITCH_ON_Q + margin, SWITCH_TRAVEL) if on else (0.0, SWITCH_ON_Q - margin)
        # Mostly at the end stops (where a push leaves it), sometimes in between.
        end = SWITCH_TRAVEL if on else 0.0
        self._sliders["switch"].q = end if rng.random() < 0.7 else float(rng.uniform(lo, hi))

    def _place_case(self, in_drawer: bool, rng: np.random.Generator) -> None:
        sx, sy, sz = self.layout.case_size
        if in_drawer:
            dx = float(rng.uniform(CASE_DRAWER_DX[0], CASE_DRAWER_DX[1]))
            dy = float(rng.uniform(-CASE_DRAWER_DY, CASE_DRAWER_DY))
            self._case_parent = "drawer"
            self._case_drawer_dx = dx
            self._case_xyz = np.array(
                [self._drawer_front() + dx, self.layout.drawer_y + dy, DRAWER_FLOOR_TOP + sz / 2]
            )
        else:
            x0, x1, y0, y1 = self.layout.case_region
            self._case_parent = "desk"
            self._case_xyz = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), sz / 2])
        self._case_rest_bottom = self._case_bottom()

    def _free_start(
        self, rng: np.random.Generator, lo: np.ndarray = START_LO, hi: np.ndarray = START_HI
    ) -> np.ndarray:
        """A random fingertip point in a box, lifted above anything below the fingers."""
        tip = rng.uniform(lo, hi)
        cols = self._columns()
        floor, _ = self._support(self._finger_rects(tip, self._opening), cols)
        tip[2] = min(max(tip[2], floor + TIP_CLEARANCE), WS_HI[2])
        return tip

    # ----------------------------------------------------------------- dynamics
    def _apply_action(self, action: Any) -> None:
        a = int(np.asarray(action).item())
        if not 0 <= a < N_ACTIONS:
            raise ValueError(f"DeskEnv action must be in [0, {N_ACTIONS}), got {action!r}")
        if a == ACT_OPEN:
            self._open()
        elif a == ACT_CLOSE:
            self._close()
        elif a != ACT_STAY:
            self._move(MOVES[a] * self.action_step)
        self._sync()

    def _move(self, d: np.ndarray) -> None:
        axis = int(np.argmax(np.abs(d)))
        if self._held in self._sliders:
            s = self._sliders[self._held]
            if axis != s.axis:
                return  # a held knob only slides along its rail
            reach = float(np.clip(self._tip[axis] + d[axis], WS_LO[axis], WS_HI[axis]))
            q = float(np.clip(s.q + (reach - self._tip[axis]) / s.sign, 0.0, s.hi))
            self._tip[axis] += (q - s.q) * s.sign
            self._shift_slider(s, q)
            return
        target = np.clip(self._tip + d, WS_LO, WS_HI)
        if np.allclose(target, self._tip):
            return
        if axis == 2:
            if d[2] < 0:
                target[2] = max(target[2], self._lowest_z(target))
                if target[2] >= self._tip[2] - EPS:
                    return
        else:
            blockers = self._blockers(target)
            if blockers and not self._push(blockers, axis, float(np.sign(d[axis])), target):
                return
        self._tip = target
        self._update_button()

    def _lowest_z(self, tip: np.ndarray) -> float:
        """The lowest fingertip height at ``tip``'s xy (fingers and a held case on the solids)."""
        cols = self._columns(pressing=True)
        floor, _ = self._support(self._finger_rects(tip, self._opening), cols)
        z = floor + TIP_CLEARANCE
        if self._held == "case":
            cfloor, _ = self._support([self._case_rect(np.r_[tip[:2], 0.0])], cols)
            z = max(z, cfloor + self._case_offset)
        return z

    def _push(
        self, blockers: list[Column], axis: int, direction: float, target: np.ndarray
    ) -> bool:
        """Push the one slider in the way along its rail; False when the move is blocked."""
        owners = {c.owner for c in blockers}
        if len(owners) != 1 or self._held == "case":
            return False
        name = owners.pop()
        s = self._sliders.get(name)
        if s is None or s.axis != axis or int(direction) not in s.push:
            return False
        lead = [
            r
            for r in self._finger_rects(target, self._opening)
            if any(_overlap(r, c.rect) for c in blockers)
        ]
        if direction > 0:
            need = max(r[2 * axis + 1] for r in lead) - min(c.rect[2 * axis] for c in blockers)
        else:
            need = max(c.rect[2 * axis + 1] for c in blockers) - min(r[2 * axis] for r in lead)
        q = float(np.clip(s.q + direction * need / s.sign, 0.0, s.hi))
        moved = abs(q - s.q)
        if moved < need - EPS:  # at the end stop: the fingers stop at the part
            target[axis] -= direction * (need - moved)
            if abs(target[axis] - self._tip[axis]) < EPS:
                return False
        self._shift_slider(s, q)
        return True

    def _shift_slider(self, s: Slider, q: float) -> None:
        s.q = q
        if s.name == "drawer" and self._case_parent == "drawer" and self._held != "case":
            self._case_xyz[0] = self._drawer_front() + self._case_drawer_dx

    def _update_button(self) -> None:
        bx, by = self.layout.button_xy
        cap = (bx - BUTTON_CAP_R, bx + BUTTON_CAP_R, by - BUTTON_CAP_R, by + BUTTON_CAP_R)
        over = any(_overlap(r, cap) for r in self._finger_rects(self._tip, self._opening))
        depth = BUTTON_CAP_TOP - (self._tip[2] - TIP_CLEARANCE) if over else 0.0
        self._button_q = float(np.clip(depth, 0.0, BUTTON_TRAVEL))
        if self._button_q >= BUTTON_PRESS_DEPTH - EPS:
            self._muted = True

    def _grasp_candidates(self) -> list[tuple[str, Rect, tuple[float, float]]]:
        """Graspable parts: (owner, footprint, z range)."""
        lo = self.layout
        xf, yd = self._drawer_front(), lo.drawer_y
        dy, hx = self._door_y(), self._switch_x()
        out = [
            (
                "drawer",
                (xf - DRAWER_KNOB_LENGTH, xf, yd - DRAWER_KNOB_HALF_Y, yd + DRAWER_KNOB_HALF_Y),
                DRAWER_KNOB_Z,
            ),
            ("door", (*DOOR_KNOB_X, dy - DOOR_KNOB_HALF_Y, dy + DOOR_KNOB_HALF_Y), DOOR_KNOB_Z),
            (
                "switch",
                (
                    hx - SWITCH_HALF,
                    hx + SWITCH_HALF,
                    lo.switch_y - SWITCH_HALF,
                    lo.switch_y + SWITCH_HALF,
                ),
                (0.0, SWITCH_HEIGHT),
            ),
        ]
        if self._held is None:
            b = self._case_bottom()
            out.append(("case", self._case_rect(), (b, b + lo.case_size[2])))
        return out

    def _close(self) -> None:
        if self._held is not None or self._opening <= 0.0:
            return
        tx, ty, tz = self._tip
        gap = (ty - self._opening / 2, ty + self._opening / 2)
        fingers_x = (tx - FINGER_HALF_X, tx + FINGER_HALF_X)
        for owner, rect, (z0, z1) in self._grasp_candidates():
            between = gap[0] < rect[2] and rect[3] < gap[1]
            x_ok = fingers_x[0] < rect[1] and rect[0] < fingers_x[1]
            z_ok = tz < z1 and z0 < tz + FINGER_PAD
            if between and x_ok and z_ok:
                width = rect[3] - rect[2]
                # The fingers centre on the part (the hand is compliant along y).
                self._tip[1] = (rect[2] + rect[3]) / 2
                self._opening = width
                self._held = owner
                if owner == "case":
                    self._case_offset = tz - self._case_bottom()
                    self._case_parent = "gripper"
                return
        self._opening = 0.0

    def _open(self) -> None:
        if self._opening >= MAX_OPENING:
            return
        held, self._held = self._held, None
        wide = self._finger_rects(self._tip, MAX_OPENING)
        cols = self._columns()
        if held != "case" and any(
            c.top > self._tip[2] - TIP_CLEARANCE + EPS and _overlap(r, c.rect)
            for c in cols
            for r in wide
        ):
            self._held = held  # no room to open the fingers here
            return
        self._opening = MAX_OPENING
        if held == "case":
            self._drop_case()

    def _drop_case(self) -> None:
        """A released pill case falls onto the highest solid under it."""
        cols = [c for c in self._columns() if c.owner != "case"]
        floor, owner = self._support([self._case_rect()], cols)
        self._case_xyz[2] = floor + self.layout.case_size[2] / 2
        self._case_parent = "drawer" if owner.startswith("drawer") else owner
        if self._case_parent == "drawer":
            self._case_drawer_dx = float(self._case_xyz[0] - self._drawer_front())
        self._case_rest_bottom = self._case_bottom()

    # ----------------------------------------------------------------- rendering sync
    def _sync(self, full: bool = False) -> None:
        """Push the logical state into PyBullet (arm by IK, joints, case pose, colours)."""
        c = self.client
        goal = self._tip + np.array([0.0, 0.0, FINGERTIP_BELOW_TARGET])
        if full:  # a teleport: solve from the rest pose, not from a far-away configuration
            for j, q in zip(self._arm_joints, PANDA_REST, strict=True):
                c.resetJointState(self.robot, j, q)
            self._ik_goal = None
        if self._ik_goal is None or not np.array_equal(goal, self._ik_goal):
            self._ik(goal)
            self._ik_goal = goal
        for j in self._finger_joints:
            c.resetJointState(self.robot, j, self._opening / 2)
        for s in self._sliders.values():
            c.resetJointState(self.desk, s.joint, s.q)
        c.resetJointState(self.desk, self._button_joint, self._button_q)
        if self._held == "case":
            self._case_xyz = np.r_[
                self._tip[:2], self._tip[2] - self._case_offset + self.layout.case_size[2] / 2
            ]
        c.resetBasePositionAndOrientation(self.case, self._case_xyz.tolist(), [0, 0, 0, 1])
        if full or self._bulb_shown != self.bulb_on:
            self._bulb_shown = self.bulb_on
            rgba = BULB_ON_RGBA if self.bulb_on else BULB_OFF_RGBA
            c.changeVisualShape(self.desk, self._bulb_link, rgbaColor=list(rgba))
        if full or self._led_shown != self._muted:
            self._led_shown = self._muted
            rgba = LED_MUTED_RGBA if self._muted else LED_RINGING_RGBA
            c.changeVisualShape(self.desk, self._led_link, rgbaColor=list(rgba))

    def _ik(self, goal: np.ndarray) -> None:
        g = goal.tolist()
        for _ in range(IK_MAX_PASSES):  # re-solve from the last solution until within tolerance
            q = self.client.calculateInverseKinematics(
                self.robot,
                self._tip_link,
                g,
                self._down,
                maxNumIterations=50,
                residualThreshold=1e-5,
            )
            for j in self._arm_joints:
                self.client.resetJointState(self.robot, j, q[j])
            pos = self.client.getLinkState(
                self.robot, self._tip_link, computeForwardKinematics=True
            )[4]
            if math.dist(pos, g) < IK_TOLERANCE:
                break

    # ----------------------------------------------------------------- task
    def _view_intent(self) -> int:
        if self.case_lifted():
            return INTENT_PICK
        if self._muted and self.led_in_view():
            return INTENT_MUTE
        if self.bulb_in_view():
            return INTENT_LIGHT_ON if self.bulb_on else INTENT_LIGHT_OFF
        return self.empty_intent

    def _robot_state(self) -> np.ndarray:
        xyz = 2 * (self._tip - WS_LO) / (WS_HI - WS_LO) - 1
        return np.r_[np.clip(xyz, -1, 1), 2 * self._opening / MAX_OPENING - 1]

    def _goal_done(self, goal: int) -> bool:
        if goal == INTENT_LIGHT_ON:
            return self.bulb_on
        if goal == INTENT_LIGHT_OFF:
            return not self.bulb_on
        if goal == INTENT_MUTE:
            return self._muted
        return self.case_lifted()

    def _is_success(self) -> bool:
        return self._goal_done(self._goal)

    def _task_reward(self) -> float:
        """Hand-tuned reward (E2E / Oracle only): 1 on success, else minus the distance (m) from
        the fingertip to where the scripted solver is heading next."""
        if self._is_success():
            return 1.0
        return -float(np.linalg.norm(self._plan()[1] - self._tip))

    # ----------------------------------------------------------------- scripted solver
    def _case_accessible(self) -> bool:
        """Whether the open fingers can descend around the case (not under the desk top)."""
        if self._case_parent != "drawer":
            return self._case_parent != "floor"
        return self._case_xyz[0] + FINGER_HALF_X + self.action_step / 2 < DESK_FRONT_X - 0.005

    def _plan(self) -> tuple[str, np.ndarray]:
        """The solver's next step: ``(kind, target)``: ``goto`` a point, or an ``act`` to take.

        Targets are fingertip points; kinds ``push``/``press``/``lift``/``pull`` move towards
        the target along one axis, ``open``/``close`` actuate the gripper, ``stay`` waits.
        """
        goal, tip, lo = self._goal, self._tip, self.layout
        if self._goal_done(goal):
            return "stay", tip.copy()
        if goal in (INTENT_LIGHT_ON, INTENT_LIGHT_OFF):
            side = -1.0 if goal == INTENT_LIGHT_ON else 1.0  # push +x to switch on, -x off
            stand_off = SWITCH_HALF + FINGER_HALF_X + self.action_step / 2 + 0.005
            pre = np.array([self._switch_x() + side * stand_off, lo.switch_y, TIP_CLEARANCE])
            if self._held is not None:
                return "open", tip.copy()
            if self._opening > 0:
                return "close", tip.copy()
            at = (
                abs(tip[1] - pre[1]) <= self.action_step / 2 + EPS
                and tip[2] < SWITCH_HEIGHT
                and side * (tip[0] - self._switch_x()) > SWITCH_HALF
            )
            if at:
                return "push", np.r_[self._switch_x() - side * 0.05, tip[1], tip[2]]
            return "goto", pre
        if goal == INTENT_MUTE:
            bx, by = lo.button_xy
            if self._held is not None:
                return "open", tip.copy()
            if self._opening > 0:
                return "close", tip.copy()
            return "goto", np.array([bx, by, WS_LO[2]])
        # Pick up the pill case.
        if self._held == "case":
            return "lift", np.r_[
                tip[:2],
                self._case_rest_bottom + self._case_offset + LIFT_HEIGHT + 2 * self.action_step,
            ]
        if not self._case_accessible():
            xf = self._drawer_front()
            knob = np.array([xf - DRAWER_KNOB_LENGTH / 2, lo.drawer_y, DRAWER_KNOB_Z[0] - 0.005])
            if self._held == "drawer":
                return "pull", np.r_[tip[0] - 0.1, tip[1:]]
            if self._held is not None:
                return "open", tip.copy()
            return "grasp", knob
        if self._held is not None:
            return "open", tip.copy()
        floor = self._case_bottom() + TIP_CLEARANCE
        return "grasp", np.r_[self._case_xyz[:2], floor]

    def _goto(self, target: np.ndarray, approach_open: bool = False) -> int | None:
        """A move towards ``target``: up to the travel height, across, (open,) then down.

        ``None`` once there: within half a step, or as low as the solids below let it go.
        """
        tip, tol = self._tip, self.action_step / 2 + EPS
        dxy = target[:2] - tip[:2]
        if np.max(np.abs(dxy)) > tol:
            if tip[2] < SAFE_Z - tol:
                return ACT_UP
            k = int(np.argmax(np.abs(dxy)))
            return (1 if dxy[0] > 0 else 2) if k == 0 else (3 if dxy[1] > 0 else 4)
        if approach_open and self._opening < MAX_OPENING:
            return ACT_OPEN
        if tip[2] > target[2] + tol and self._lowest_z(tip) < tip[2] - EPS:
            return ACT_DOWN
        if tip[2] < target[2] - tol:
            return ACT_UP
        return None

    def oracle_action(self) -> int:
        """The scripted solver's action (privileged state: part poses, joint positions)."""
        kind, target = self._plan()
        if kind == "stay":
            return ACT_STAY
        if kind == "open":
            return ACT_OPEN
        if kind == "close":
            return ACT_CLOSE
        if kind in ("push", "pull"):
            return 1 if target[0] > self._tip[0] else 2
        if kind == "lift":
            return ACT_UP
        step = self._goto(target, approach_open=kind == "grasp")
        if step is None:
            # There: grasp, or keep pressing down (button) / wait (switch stand-off).
            return ACT_CLOSE if kind == "grasp" else ACT_DOWN
        return step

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
        label = int(rng.integers(self.n_intents + 1))
        self._held = None
        self._opening = MAX_OPENING if rng.random() < 0.5 else 0.0
        self._button_q = 0.0
        self._sliders["door"].q = float(rng.uniform(0, DOOR_TRAVEL))
        in_drawer = bool(rng.random() < 0.5)
        self._sliders["drawer"].q = (
            float(rng.uniform(0, DRAWER_MAX_OPEN))
            if rng.random() < 0.6
            else (0.0 if in_drawer else DRAWER_MAX_OPEN)
        )
        self._place_case(in_drawer, rng)
        lit = {INTENT_LIGHT_ON: True, INTENT_LIGHT_OFF: False}.get(label, bool(rng.random() < 0.5))
        self._set_switch(lit, rng)
        self._muted = label == INTENT_MUTE or (label == INTENT_PICK and bool(rng.random() < 0.5))
        if label == INTENT_PICK or rng.random() < 0.1:
            self._hold_case_at(rng, lifted=label == INTENT_PICK)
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
                self._tip = self._free_start(rng, NEAR_CABINET_LO if near else WS_LO, WS_HI)
                self._sync(full=True)
                if wish():
                    return self._observe()
        return self._observe()

    def _hold_case_at(self, rng: np.random.Generator, lifted: bool) -> None:
        """Put the (accessible) case in the closed gripper, lifted > 5 cm or under 3 cm."""
        if self._case_parent == "drawer":
            self._sliders["drawer"].q = DRAWER_MAX_OPEN
            self._case_xyz[0] = self._drawer_front() + self._case_drawer_dx
        rest = self._case_bottom()
        rise = rng.uniform(LIFT_HEIGHT + 0.01, 0.2) if lifted else rng.uniform(0.0, 0.03)
        self._tip = np.r_[self._case_xyz[:2], rest + TIP_CLEARANCE + rise]
        self._held = "case"
        self._case_parent = "gripper"
        self._case_rest_bottom = rest
        self._opening = self.layout.case_size[1]
        self._case_offset = TIP_CLEARANCE

"""The Desk world's layout: the geometry of its fixed parts, its two domains, actions, intents.

All lengths are metres in the world frame: the robot base at the origin facing +x, the desk top
surface at z = 0. The parts both domains share are frozen dataclasses (:data:`DESK`,
:data:`DRAWER`, :data:`DOOR`, :data:`SWITCH`, :data:`BUTTON`, :data:`BULB`, :data:`CLOCK`, the
gripper :data:`GRIPPER`); what a domain moves or recolours is its :class:`DeskLayout`
(:data:`LAYOUTS`). The workspace, start-state and pair-collection constants, the 9 discrete
actions and the 4 intents follow.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from difvar.envs.assets import RGBA, Primitive

Rect = tuple[float, float, float, float]  # x0, x1, y0, y1


@dataclass(frozen=True)
class DeskFrame:
    """The desk, its cabinet, the floor and the walls."""

    front_x: float = 0.40
    back_x: float = 0.86
    half_y: float = 0.50
    top_thickness: float = 0.03
    apron_bottom_z: float = -0.15
    floor_z: float = -0.75
    leg_size: float = 0.05
    cabinet_x0: float = 0.70
    cabinet_top: float = 0.20
    cabinet_half_y: float = 0.42
    back_wall_x: float = 0.90
    back_wall_top: float = 1.2
    side_wall_y: float = 1.0
    floor_x0: float = -0.8


@dataclass(frozen=True)
class DrawerGeometry:
    """The drawer under the desk top; ``q`` = opening along -x in ``[0, max_open]``."""

    half_y: float = 0.15
    depth: float = 0.28
    panel_t: float = 0.015
    front_closed_x: float = 0.395  # the front face, 5 mm proud of the desk apron
    panel_z: tuple[float, float] = (-0.14, -0.035)
    wall_top: float = -0.04
    wall_t: float = 0.01
    floor_top: float = -0.115
    floor_t: float = 0.01
    max_open: float = 0.16
    knob_length: float = 0.05
    knob_half_y: float = 0.0075
    knob_z: tuple[float, float] = (-0.095, -0.075)


@dataclass(frozen=True)
class DoorGeometry:
    """The sliding door in front of the cabinet; ``q`` = travel along +y in ``[0, travel]``."""

    panel_x: tuple[float, float] = (0.685, 0.70)
    half_y: float = 0.19
    z: tuple[float, float] = (0.01, 0.19)
    travel: float = 0.42
    knob_x: tuple[float, float] = (0.645, 0.685)
    knob_half_y: float = 0.0075
    knob_z: tuple[float, float] = (0.06, 0.14)


@dataclass(frozen=True)
class SwitchGeometry:
    """The light switch: a square handle sliding along +x on a flush rail, ``q`` in
    ``[0, travel]``."""

    half: float = 0.015
    height: float = 0.045
    travel: float = 0.08
    rail_half_y: float = 0.01
    rail_top: float = 0.002  # a flush slot, drawn a hair above the desk top

    @property
    def on_q(self) -> float:
        """The bulb is lit when the handle is past the middle of its rail."""
        return self.travel / 2


@dataclass(frozen=True)
class ButtonGeometry:
    """The alarm clock's button: a cap in a housing, pressed along -z."""

    housing_r: float = 0.035
    housing_top: float = 0.008
    cap_r: float = 0.025
    cap_top: float = 0.02
    travel: float = 0.012
    press_depth: float = 0.008  # a press this deep mutes the alarm


@dataclass(frozen=True)
class BulbGeometry:
    """The light bulb on the cabinet (its y is the layout's)."""

    x: float = 0.78
    socket: tuple[float, float] = (0.02, 0.03)  # radius, height
    radius: float = 0.035


@dataclass(frozen=True)
class ClockGeometry:
    """The alarm clock on the cabinet and its LED (its y is the layout's)."""

    x: float = 0.775
    size: tuple[float, float, float] = (0.06, 0.15, 0.09)
    led_size: tuple[float, float, float] = (0.006, 0.07, 0.035)


@dataclass(frozen=True)
class GripperGeometry:
    """The Panda fingers, modelled as boxes below the grasp target; they close along world y."""

    finger_half_x: float = 0.01
    finger_t: float = 0.02  # thickness along the closing axis (world y)
    finger_pad: float = 0.035  # height of the finger pads above the fingertip point
    max_opening: float = 0.08
    tip_clearance: float = 0.005  # fingertip height above a supporting surface
    fingertip_below_target: float = 0.007  # Panda fingertips sit this far below the grasp target


DESK = DeskFrame()
DRAWER = DrawerGeometry()
DOOR = DoorGeometry()
SWITCH = SwitchGeometry()
BUTTON = ButtonGeometry()
BULB = BulbGeometry()
CLOCK = ClockGeometry()
GRIPPER = GripperGeometry()

# The pill case.
LIFT_HEIGHT = 0.05  # CALVIN's "lifted": more than 5 cm above where it rested
CASE_DRAWER_DX = (0.05, 0.09)  # case centre behind the drawer front face, when in the drawer
CASE_DRAWER_DY = 0.06  # |case centre - drawer centre| along y, when in the drawer
# DeskEnv(narrow_case=True): the case's width along the fingers' closing axis (y) per domain.
# The grasp's margin along y is (max_opening - width) / 2: 2.25 cm for the original case (3.5
# cm), under one 3 cm move; at 1.5 cm it is 3.25 cm, so fingers one move off the case's centre
# line still close on it, as they do along x (finger half-width + half the case's 7 cm length).
NARROW_CASE_WIDTH = {"original": 0.015, "unseen": 0.018}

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
# ... or, with this probability (checked first), part of the way along the scripted solver's path
# for a task drawn independently of the goal (DeskEnv.walk_solver_path).
START_ON_PATH = 0.5
START_PATH_REMAINING = 4  # ... at most this many solver steps short of the task done
# Pair collection (exploration_step): where the arm can hide the bulb or the alarm clock.
NEAR_CABINET_LO = np.array([0.52, -0.36, 0.12])
EXPLORE_NEAR_CABINET = 0.35
EXPLORE_TRIES = 12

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

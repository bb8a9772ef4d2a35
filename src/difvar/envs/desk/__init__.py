"""Desk (paper App. B.3, modified from CALVIN): a Franka Panda at a desk with a drawer, a sliding
door, a button wired to an alarm clock, a switch driving a light bulb, and a pill case.

The world, built for speed and learnability on CPUs:

* the Panda (pybullet_data kinematics, low-poly visuals) is kinematic: its fingertip point moves
  by inverse kinematics, the gripper points straight down and its fingers close along world y;
* the desk is a URDF of primitives that difvar generates (:func:`desk_urdf`, in
  :mod:`.scene`) with prismatic joints for the drawer, the sliding door, the switch handle and
  the button cap;
* contact is computed geometrically on axis-aligned footprints: the two fingers (and a held pill
  case) cannot enter any solid; a horizontal move into the switch handle, the drawer front or the
  door knob pushes it along its rail; a move down onto the button presses it; closing the
  fingers grasps a knob, the switch handle or the pill case only when that part lies between the
  open fingers at finger height; a held knob drags its slider along its rail (and only there);
  a released pill case falls onto whatever is below it (the drawer floor moves it with the
  drawer). Nothing else moves the pill case, so "lifted and touched only by the robot" (CALVIN)
  is "held by the gripper and 5 cm above where it last rested" (:mod:`.mechanics`).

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
"deactivate" and "mute" rewards by hiding the alarm clock behind the gripper. Each light task
starts in the opposite state, so its goal's view appears only once it is reached. "In view": at
least half of a few points on the bulb (the LED) are not hidden by the arm or the pill case (ray
tests against the arm's primitives, :mod:`.labels`).

Unseen domain: another desk (colours, cabinet, floor and wall), the drawer, button, switch,
light bulb and alarm clock (LED) in other places, and another pill case (shape and colours).

The package: :mod:`.layout` (geometry, the two domains' layouts, actions, intents), :mod:`.scene`
(the URDFs), :mod:`.mechanics` (the logical state and contact rules), :mod:`.labels` (visibility),
:mod:`.solver` (the scripted solver) and :mod:`.env` (:class:`DeskEnv`).
"""

from __future__ import annotations

from difvar.envs.desk.env import DESK_CAMERA, DeskEnv, act_on
from difvar.envs.desk.layout import (
    ACT_CLOSE,
    ACT_DOWN,
    ACT_OPEN,
    ACT_STAY,
    ACT_UP,
    ACTION_NAMES,
    BULB,
    BUTTON,
    CLOCK,
    DESK,
    DOOR,
    DRAWER,
    GRIPPER,
    INTENT_LIGHT_OFF,
    INTENT_LIGHT_ON,
    INTENT_MUTE,
    INTENT_PICK,
    LAYOUTS,
    LIFT_HEIGHT,
    MOVES,
    N_ACTIONS,
    NARROW_CASE_WIDTH,
    NEAR_CABINET_LO,
    START_HI,
    START_LO,
    START_NEAR_STEPS,
    START_NEAR_TASK,
    START_ON_PATH,
    START_PATH_REMAINING,
    SWITCH,
    WS_HI,
    WS_LO,
    DeskLayout,
)
from difvar.envs.desk.mechanics import Column, DeskMechanics, Slider
from difvar.envs.desk.scene import desk_urdf, pill_case_urdf
from difvar.envs.desk.solver import case_accessible, oracle_action

__all__ = [
    "ACTION_NAMES",
    "ACT_CLOSE",
    "ACT_DOWN",
    "ACT_OPEN",
    "ACT_STAY",
    "ACT_UP",
    "BULB",
    "BUTTON",
    "CLOCK",
    "DESK",
    "DESK_CAMERA",
    "DOOR",
    "DRAWER",
    "GRIPPER",
    "INTENT_LIGHT_OFF",
    "INTENT_LIGHT_ON",
    "INTENT_MUTE",
    "INTENT_PICK",
    "LAYOUTS",
    "LIFT_HEIGHT",
    "MOVES",
    "N_ACTIONS",
    "NARROW_CASE_WIDTH",
    "NEAR_CABINET_LO",
    "START_HI",
    "START_LO",
    "START_NEAR_STEPS",
    "START_NEAR_TASK",
    "START_ON_PATH",
    "START_PATH_REMAINING",
    "SWITCH",
    "WS_HI",
    "WS_LO",
    "Column",
    "DeskEnv",
    "DeskLayout",
    "DeskMechanics",
    "Slider",
    "act_on",
    "case_accessible",
    "oracle_action",
    "desk_urdf",
    "pill_case_urdf",
]

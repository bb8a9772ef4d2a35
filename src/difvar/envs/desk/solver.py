"""The Desk's scripted solver (privileged state): the next step towards a goal, and its action.

:func:`plan` says what the solver does next from the mechanics' state (``goto`` a point, ``push``
the switch, ``grasp`` a knob or the pill case, ``pull`` the drawer, ``lift``, ``open`` /
``close`` the fingers, ``stay``); :func:`oracle_action` turns that into one of the 9 actions.
The env's hand-tuned task reward is minus the distance to the plan's target.
"""

from __future__ import annotations

import numpy as np

from difvar.envs.desk.layout import (
    ACT_CLOSE,
    ACT_DOWN,
    ACT_OPEN,
    ACT_STAY,
    ACT_UP,
    DESK,
    DRAWER,
    EPS,
    GRIPPER,
    INTENT_LIGHT_OFF,
    INTENT_LIGHT_ON,
    INTENT_MUTE,
    LIFT_HEIGHT,
    SAFE_Z,
    SWITCH,
    WS_LO,
)
from difvar.envs.desk.mechanics import DeskMechanics


def case_accessible(m: DeskMechanics, step: float) -> bool:
    """Whether the open fingers can descend around the case (not under the desk top)."""
    if m.case_parent != "drawer":
        return m.case_parent != "floor"
    return m.case_xyz[0] + GRIPPER.finger_half_x + step / 2 < DESK.front_x - 0.005


def _close_clear(m: DeskMechanics, step: float) -> tuple[str, np.ndarray]:
    """Close the fingers for a push or a press, first rising one step while closing them here
    would grasp a part (a start beside the pill case or a knob)."""
    if m.grasp_candidate() is not None:
        return "goto", m.tip + np.array([0.0, 0.0, step])
    return "close", m.tip.copy()


def plan(m: DeskMechanics, goal: int, step: float) -> tuple[str, np.ndarray]:
    """The solver's next step towards intent ``goal`` with moves of ``step`` (m): ``(kind,
    target)``, ``goto`` a point, or an ``act`` to take.

    Targets are fingertip points ``(3,)`` m; kinds ``push``/``press``/``lift``/``pull`` move towards
    the target along one axis, ``open``/``close`` actuate the gripper, ``stay`` waits.
    """
    tip, lo = m.tip, m.layout
    if m.goal_done(goal):
        return "stay", tip.copy()
    if goal in (INTENT_LIGHT_ON, INTENT_LIGHT_OFF):
        side = -1.0 if goal == INTENT_LIGHT_ON else 1.0  # push +x to switch on, -x off
        stand_off = SWITCH.half + GRIPPER.finger_half_x + step / 2 + 0.005
        pre = np.array([m.switch_x() + side * stand_off, lo.switch_y, GRIPPER.tip_clearance])
        if m.held is not None:
            return "open", tip.copy()
        if m.opening > 0:
            return _close_clear(m, step)
        at = (
            abs(tip[1] - pre[1]) <= step / 2 + EPS
            and tip[2] < SWITCH.height
            and side * (tip[0] - m.switch_x()) > SWITCH.half
        )
        if at:
            return "push", np.r_[m.switch_x() - side * 0.05, tip[1], tip[2]]
        return "goto", pre
    if goal == INTENT_MUTE:
        bx, by = lo.button_xy
        if m.held is not None:
            return "open", tip.copy()
        if m.opening > 0:
            return _close_clear(m, step)
        return "goto", np.array([bx, by, WS_LO[2]])
    # Pick up the pill case.
    if m.held == "case":
        return "lift", np.r_[tip[:2], m.case_rest_bottom + m.case_offset + LIFT_HEIGHT + 2 * step]
    if not case_accessible(m, step):
        xf = m.drawer_front()
        knob = np.array([xf - DRAWER.knob_length / 2, lo.drawer_y, DRAWER.knob_z[0] - 0.005])
        if m.held == "drawer":
            return "pull", np.r_[tip[0] - 0.1, tip[1:]]
        if m.held is not None:
            return "open", tip.copy()
        return "grasp", knob
    if m.held is not None:
        return "open", tip.copy()
    floor = m.case_bottom() + GRIPPER.tip_clearance
    return "grasp", np.r_[m.case_xyz[:2], floor]


def goto(
    m: DeskMechanics, target: np.ndarray, step: float, approach_open: bool = False
) -> int | None:
    """A move towards ``target``: up to the travel height, across, (open,) then down.

    ``None`` once there: within half a step, or as low as the solids below let it go.
    """
    tip, tol = m.tip, step / 2 + EPS
    dxy = target[:2] - tip[:2]
    if np.max(np.abs(dxy)) > tol:
        if tip[2] < SAFE_Z - tol:
            return ACT_UP
        k = int(np.argmax(np.abs(dxy)))
        return (1 if dxy[0] > 0 else 2) if k == 0 else (3 if dxy[1] > 0 else 4)
    if approach_open and m.opening < GRIPPER.max_opening:
        return ACT_OPEN
    if tip[2] > target[2] + tol and m.lowest_z(tip) < tip[2] - EPS:
        return ACT_DOWN
    if tip[2] < target[2] - tol:
        return ACT_UP
    return None


def oracle_action(m: DeskMechanics, goal: int, step: float) -> int:
    """The scripted solver's action (privileged state: part poses, joint positions)."""
    kind, target = plan(m, goal, step)
    if kind == "stay":
        return ACT_STAY
    if kind == "open":
        return ACT_OPEN
    if kind == "close":
        return ACT_CLOSE
    if kind in ("push", "pull"):
        return 1 if target[0] > m.tip[0] else 2
    if kind == "lift":
        return ACT_UP
    action = goto(m, target, step, approach_open=kind == "grasp")
    if action is None:
        # There: grasp, or keep pressing down (button) / wait (switch stand-off).
        return ACT_CLOSE if kind == "grasp" else ACT_DOWN
    return action

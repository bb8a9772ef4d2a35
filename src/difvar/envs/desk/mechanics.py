"""The Desk's contact rules: the logical state of the arm, the parts and the pill case.

:class:`DeskMechanics` holds what moves (the commanded fingertip point, the finger opening, what
the fingers hold, the sliders' joint positions, the button, the pill case) and computes contact
geometrically on axis-aligned footprints (:class:`Column`): the two fingers (and a held pill case)
cannot enter any solid; a horizontal move into the switch handle, the drawer front or the door
knob pushes it along its rail; a move down onto the button presses it (a press mutes the alarm);
closing the fingers grasps a knob, the switch handle or the pill case only when that part lies
between the open fingers at finger height; a held knob drags its slider along its rail; a released
pill case falls onto whatever is below it. Nothing here touches PyBullet: the env draws the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from difvar.envs.desk.layout import (
    BUTTON,
    CASE_DRAWER_DX,
    CASE_DRAWER_DY,
    DESK,
    DOOR,
    DRAWER,
    EPS,
    GRIPPER,
    INTENT_LIGHT_OFF,
    INTENT_LIGHT_ON,
    INTENT_MUTE,
    LIFT_HEIGHT,
    START_HI,
    START_LO,
    SWITCH,
    WS_HI,
    WS_LO,
    DeskLayout,
    Rect,
)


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
    axis: int
    sign: float
    hi: float
    push: tuple[int, ...]
    q: float = 0.0


class DeskMechanics:
    """The Desk's logical state and contact rules (metres, world frame).

    Attributes:
        layout: the domain's :class:`~difvar.envs.desk.layout.DeskLayout`.
        tip: commanded fingertip point ``(3,)``; the env's arm follows it by IK.
        opening: distance between the fingers (m), ``0`` closed to ``GRIPPER.max_opening``.
        held: what the fingers hold: ``None``, ``"case"`` or a slider's name.
        sliders: ``drawer``, ``door`` and ``switch``, by name.
        guarded_down: whether a move down goes on until the fingers (or a held case) touch the
            solids below, or the workspace's floor (a guarded move), rather than one step.
        button_q: how far the button cap is pressed in (m).
        muted: whether the alarm clock has been muted (its LED is red).
        case_xyz: the pill case's centre ``(3,)``; ``case_parent`` what it rests on (``desk``,
            ``drawer``, ``gripper``, ...); ``case_drawer_dx`` its x behind the drawer front
            when in the drawer; ``case_rest_bottom`` its bottom where it last rested;
            ``case_offset`` fingertip z minus its bottom while held.
    """

    def __init__(self, layout: DeskLayout, guarded_down: bool = False) -> None:
        self.layout = layout
        self.guarded_down = guarded_down
        self.tip = np.zeros(3)
        self.opening = GRIPPER.max_opening
        self.held: str | None = None
        self.case_xyz = np.zeros(3)
        self.case_parent = "desk"
        self.case_drawer_dx = 0.0
        self.case_rest_bottom = 0.0
        self.case_offset = 0.0
        self.muted = False
        self.button_q = 0.0
        self.sliders = {
            "drawer": Slider("drawer", 0, -1.0, DRAWER.max_open, (1,)),
            "door": Slider("door", 1, 1.0, DOOR.travel, (1, -1)),
            "switch": Slider("switch", 0, 1.0, SWITCH.travel, (1, -1)),
        }

    @property
    def bulb_on(self) -> bool:
        """Whether the light bulb is lit (the switch handle is past the middle of its rail)."""
        return self.sliders["switch"].q > SWITCH.on_q

    def drawer_front(self) -> float:
        """x of the drawer's front face (m)."""
        return DRAWER.front_closed_x - self.sliders["drawer"].q

    def switch_x(self) -> float:
        """x of the switch handle's centre (m)."""
        return self.layout.switch_x0 + self.sliders["switch"].q

    def door_y(self) -> float:
        """y of the sliding door's centre (m)."""
        return -DOOR.travel / 2 + self.sliders["door"].q

    def case_rect(self, xyz: np.ndarray | None = None) -> Rect:
        """The pill case's footprint, at its centre or centred at ``xyz``."""
        x, y = (self.case_xyz if xyz is None else xyz)[:2]
        hx, hy = self.layout.case_size[0] / 2, self.layout.case_size[1] / 2
        return (x - hx, x + hx, y - hy, y + hy)

    def case_bottom(self) -> float:
        """z of the pill case's bottom (m)."""
        return float(self.case_xyz[2] - self.layout.case_size[2] / 2)

    def carry_case(self) -> None:
        """A held pill case follows the fingertip (its centre under the tip by its offset)."""
        if self.held == "case":
            half_z = self.layout.case_size[2] / 2
            self.case_xyz = np.r_[self.tip[:2], self.tip[2] - self.case_offset + half_z]

    def case_lifted(self) -> bool:
        """CALVIN's "lifted": held by the gripper, more than 5 cm above where it rested."""
        return self.held == "case" and self.case_bottom() > self.case_rest_bottom + LIFT_HEIGHT

    def columns(self, pressing: bool = False) -> list[Column]:
        """All solids as (footprint, top, owner), given the current joint positions.

        The button cap's top is its current height, or its fully pressed height when
        ``pressing`` (fingers coming down on it push it in).
        """
        lo = self.layout
        cols = [
            Column((DESK.front_x, DESK.back_x, -DESK.half_y, DESK.half_y), 0.0, "desk"),
            Column(
                (DESK.cabinet_x0, DESK.back_x, -DESK.cabinet_half_y, DESK.cabinet_half_y),
                DESK.cabinet_top,
                "cabinet",
            ),
        ]
        dy = self.door_y()
        cols.append(Column((*DOOR.panel_x, dy - DOOR.half_y, dy + DOOR.half_y), DOOR.z[1], "door"))
        cols.append(
            Column(
                (*DOOR.knob_x, dy - DOOR.knob_half_y, dy + DOOR.knob_half_y), DOOR.knob_z[1], "door"
            )
        )
        sy = lo.switch_y  # the rail is a flush slot in the desk top: not a solid
        hx = self.switch_x()
        cols.append(
            Column(
                (hx - SWITCH.half, hx + SWITCH.half, sy - SWITCH.half, sy + SWITCH.half),
                SWITCH.height,
                "switch",
            )
        )
        bx, by = lo.button_xy
        cols.append(
            Column(
                (
                    bx - BUTTON.housing_r,
                    bx + BUTTON.housing_r,
                    by - BUTTON.housing_r,
                    by + BUTTON.housing_r,
                ),
                BUTTON.housing_top,
                "desk",
            )
        )
        cols.append(
            Column(
                (bx - BUTTON.cap_r, bx + BUTTON.cap_r, by - BUTTON.cap_r, by + BUTTON.cap_r),
                BUTTON.cap_top - (BUTTON.travel if pressing else self.button_q),
                "button",
            )
        )
        xf, yd = self.drawer_front(), lo.drawer_y
        x_in0, x_back = xf + DRAWER.panel_t, xf + DRAWER.depth
        cols += [
            Column(
                (xf, x_in0, yd - DRAWER.half_y, yd + DRAWER.half_y), DRAWER.panel_z[1], "drawer"
            ),
            Column(
                (x_in0, x_back, yd - DRAWER.half_y, yd - DRAWER.half_y + DRAWER.wall_t),
                DRAWER.wall_top,
                "drawer",
            ),
            Column(
                (x_in0, x_back, yd + DRAWER.half_y - DRAWER.wall_t, yd + DRAWER.half_y),
                DRAWER.wall_top,
                "drawer",
            ),
            Column(
                (x_back - DRAWER.wall_t, x_back, yd - DRAWER.half_y, yd + DRAWER.half_y),
                DRAWER.wall_top,
                "drawer",
            ),
            Column(
                (x_in0, x_back, yd - DRAWER.half_y, yd + DRAWER.half_y),
                DRAWER.floor_top,
                "drawer_floor",
            ),
            Column(
                (xf - DRAWER.knob_length, xf, yd - DRAWER.knob_half_y, yd + DRAWER.knob_half_y),
                DRAWER.knob_z[1],
                "drawer",
            ),
        ]
        if self.held != "case":
            cols.append(Column(self.case_rect(), self.case_bottom() + lo.case_size[2], "case"))
        return cols

    def finger_rects(self, tip: np.ndarray, opening: float) -> list[Rect]:
        """Footprints of the two fingers with the fingertip point at ``tip``, ``opening`` apart."""
        tx, ty = float(tip[0]), float(tip[1])
        h = opening / 2
        return [
            (
                tx - GRIPPER.finger_half_x,
                tx + GRIPPER.finger_half_x,
                ty + h,
                ty + h + GRIPPER.finger_t,
            ),
            (
                tx - GRIPPER.finger_half_x,
                tx + GRIPPER.finger_half_x,
                ty - h - GRIPPER.finger_t,
                ty - h,
            ),
        ]

    def support(self, rects: list[Rect], cols: list[Column]) -> tuple[float, str]:
        """Highest top under any of ``rects`` and its owner (the floor when nothing is below)."""
        best, owner = DESK.floor_z, "floor"
        for col in cols:
            if col.top > best and any(_overlap(r, col.rect) for r in rects):
                best, owner = col.top, col.owner
        return best, owner

    def blockers(self, tip: np.ndarray) -> list[Column]:
        """Solids the fingers (and a held case) would penetrate with the fingertip at ``tip``."""
        cols = self.columns()
        out = [
            c
            for c in cols
            if c.top > tip[2] - GRIPPER.tip_clearance + EPS
            and any(_overlap(r, c.rect) for r in self.finger_rects(tip, self.opening))
        ]
        if self.held == "case":
            bottom = tip[2] - self.case_offset
            rect = self.case_rect(np.r_[tip[:2], 0.0])
            out += [c for c in cols if c.top > bottom + EPS and _overlap(rect, c.rect)]
        return out

    def set_switch(self, on: bool, rng: np.random.Generator) -> None:
        """Put the switch handle on the ``on`` (or off) half of its rail, at random."""
        margin = 0.01
        lo, hi = (SWITCH.on_q + margin, SWITCH.travel) if on else (0.0, SWITCH.on_q - margin)
        # Mostly at the end stops (where a push leaves it), sometimes in between.
        end = SWITCH.travel if on else 0.0
        self.sliders["switch"].q = end if rng.random() < 0.7 else float(rng.uniform(lo, hi))

    def place_case(
        self, in_drawer: bool, rng: np.random.Generator, lattice_step: float | None = None
    ) -> None:
        """Put the pill case at random in the drawer or in the layout's region of the desk.

        With ``lattice_step`` (m) a case in the drawer lies a whole number of such moves off
        the drawer's centre line along y, where the fingers centre on its knob: the lattice
        of moves that passes through the knob passes through the case."""
        sx, sy, sz = self.layout.case_size
        if in_drawer:
            dx = float(rng.uniform(CASE_DRAWER_DX[0], CASE_DRAWER_DX[1]))
            if lattice_step is None:
                dy = float(rng.uniform(-CASE_DRAWER_DY, CASE_DRAWER_DY))
            else:
                n = int(CASE_DRAWER_DY / lattice_step + 1e-9)
                dy = float(rng.integers(-n, n + 1)) * lattice_step
            self.case_parent = "drawer"
            self.case_drawer_dx = dx
            self.case_xyz = np.array(
                [self.drawer_front() + dx, self.layout.drawer_y + dy, DRAWER.floor_top + sz / 2]
            )
        else:
            x0, x1, y0, y1 = self.layout.case_region
            self.case_parent = "desk"
            self.case_xyz = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), sz / 2])
        self.case_rest_bottom = self.case_bottom()

    def free_start(
        self, rng: np.random.Generator, lo: np.ndarray = START_LO, hi: np.ndarray = START_HI
    ) -> np.ndarray:
        """A random fingertip point in a box, lifted above anything below the fingers."""
        return self.lifted(rng.uniform(lo, hi))

    def lifted(self, tip: np.ndarray) -> np.ndarray:
        """``tip`` ``(3,)`` m raised, if need be, to clear what lies below the fingers."""
        floor, _ = self.support(self.finger_rects(tip, self.opening), self.columns())
        tip[2] = min(max(tip[2], floor + GRIPPER.tip_clearance), WS_HI[2])
        return tip

    def on_case_lattice(self, tip: np.ndarray, step: float) -> np.ndarray:
        """``tip`` ``(3,)`` m moved by at most ``step / 2`` along x and along y so that its
        offset from the pill case's centre is a whole number of moves of ``step`` m on both
        axes (staying in the workspace), then lifted as :meth:`lifted`: the lattice of the
        fingertip's moves passes through the case."""
        out = np.asarray(tip, dtype=np.float64).copy()
        for axis in (0, 1):
            c = float(self.case_xyz[axis])
            k = round((out[axis] - c) / step)
            for kk in (k, k - 1, k + 1):  # the nearest lattice line inside the workspace
                if WS_LO[axis] <= c + kk * step <= WS_HI[axis]:
                    out[axis] = c + kk * step
                    break
        return self.lifted(out)

    def move(self, d: np.ndarray) -> None:
        """Move the fingertip by ``d`` (m, one axis): a held knob slides along its rail only,
        a horizontal move into a slider pushes it, a move down stops on the solids below (with
        ``guarded_down`` it goes on down to them, whatever ``d``'s length), and a move the
        solids block is a no-op."""
        axis = int(np.argmax(np.abs(d)))
        if self.held in self.sliders:
            s = self.sliders[self.held]
            if axis != s.axis:
                return  # a held knob only slides along its rail
            reach = float(np.clip(self.tip[axis] + d[axis], WS_LO[axis], WS_HI[axis]))
            q = float(np.clip(s.q + (reach - self.tip[axis]) / s.sign, 0.0, s.hi))
            self.tip[axis] += (q - s.q) * s.sign
            self._shift_slider(s, q)
            return
        target = np.clip(self.tip + d, WS_LO, WS_HI)
        if np.allclose(target, self.tip):
            return
        if axis == 2:
            if d[2] < 0:
                if self.guarded_down:
                    target[2] = WS_LO[2]
                target[2] = max(target[2], self.lowest_z(target))
                if target[2] >= self.tip[2] - EPS:
                    return
        else:
            blockers = self.blockers(target)
            if blockers and not self._push(blockers, axis, float(np.sign(d[axis])), target):
                return
        self.tip = target
        self.carry_case()
        self._update_button()

    def lowest_z(self, tip: np.ndarray) -> float:
        """The lowest fingertip height at ``tip``'s xy (fingers and a held case on the solids)."""
        cols = self.columns(pressing=True)
        floor, _ = self.support(self.finger_rects(tip, self.opening), cols)
        z = floor + GRIPPER.tip_clearance
        if self.held == "case":
            cfloor, _ = self.support([self.case_rect(np.r_[tip[:2], 0.0])], cols)
            z = max(z, cfloor + self.case_offset)
        return z

    def _push(
        self, blockers: list[Column], axis: int, direction: float, target: np.ndarray
    ) -> bool:
        """Push the one slider in the way along its rail; False when the move is blocked."""
        owners = {c.owner for c in blockers}
        if len(owners) != 1 or self.held == "case":
            return False
        name = owners.pop()
        s = self.sliders.get(name)
        if s is None or s.axis != axis or int(direction) not in s.push:
            return False
        lead = [
            r
            for r in self.finger_rects(target, self.opening)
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
            if abs(target[axis] - self.tip[axis]) < EPS:
                return False
        self._shift_slider(s, q)
        return True

    def _shift_slider(self, s: Slider, q: float) -> None:
        s.q = q
        if s.name == "drawer" and self.case_parent == "drawer" and self.held != "case":
            self.case_xyz[0] = self.drawer_front() + self.case_drawer_dx

    def _update_button(self) -> None:
        bx, by = self.layout.button_xy
        cap = (bx - BUTTON.cap_r, bx + BUTTON.cap_r, by - BUTTON.cap_r, by + BUTTON.cap_r)
        over = any(_overlap(r, cap) for r in self.finger_rects(self.tip, self.opening))
        depth = BUTTON.cap_top - (self.tip[2] - GRIPPER.tip_clearance) if over else 0.0
        self.button_q = float(np.clip(depth, 0.0, BUTTON.travel))
        if self.button_q >= BUTTON.press_depth - EPS:
            self.muted = True

    def _grasp_candidates(self) -> list[tuple[str, Rect, tuple[float, float]]]:
        """Graspable parts: (owner, footprint, z range)."""
        lo = self.layout
        xf, yd = self.drawer_front(), lo.drawer_y
        dy, hx = self.door_y(), self.switch_x()
        out = [
            (
                "drawer",
                (xf - DRAWER.knob_length, xf, yd - DRAWER.knob_half_y, yd + DRAWER.knob_half_y),
                DRAWER.knob_z,
            ),
            ("door", (*DOOR.knob_x, dy - DOOR.knob_half_y, dy + DOOR.knob_half_y), DOOR.knob_z),
            (
                "switch",
                (
                    hx - SWITCH.half,
                    hx + SWITCH.half,
                    lo.switch_y - SWITCH.half,
                    lo.switch_y + SWITCH.half,
                ),
                (0.0, SWITCH.height),
            ),
        ]
        if self.held is None:
            b = self.case_bottom()
            out.append(("case", self.case_rect(), (b, b + lo.case_size[2])))
        return out

    def grasp_candidate(self) -> tuple[str, Rect] | None:
        """What closing the fingers now would grasp: the first part between the open fingers
        at finger height, as (owner, footprint), or None."""
        if self.held is not None or self.opening <= 0.0:
            return None
        tx, ty, tz = self.tip
        gap = (ty - self.opening / 2, ty + self.opening / 2)
        fingers_x = (tx - GRIPPER.finger_half_x, tx + GRIPPER.finger_half_x)
        for owner, rect, (z0, z1) in self._grasp_candidates():
            between = gap[0] < rect[2] and rect[3] < gap[1]
            x_ok = fingers_x[0] < rect[1] and rect[0] < fingers_x[1]
            z_ok = tz < z1 and z0 < tz + GRIPPER.finger_pad
            if between and x_ok and z_ok:
                return owner, rect
        return None

    def close_fingers(self) -> None:
        """Close the fingers: they grasp the first part between them at finger height (and
        centre on it), else close fully."""
        if self.held is not None or self.opening <= 0.0:
            return
        tz = self.tip[2]
        found = self.grasp_candidate()
        if found is not None:
            owner, rect = found
            # The fingers centre on the part (the hand is compliant along y).
            self.tip[1] = (rect[2] + rect[3]) / 2
            self.opening = rect[3] - rect[2]
            self.held = owner
            if owner == "case":
                self.case_offset = tz - self.case_bottom()
                self.case_parent = "gripper"
            return
        self.opening = 0.0

    def open_fingers(self) -> None:
        """Open the fingers fully, where there is room; a held pill case is released."""
        if self.opening >= GRIPPER.max_opening:
            return
        held, self.held = self.held, None
        wide = self.finger_rects(self.tip, GRIPPER.max_opening)
        cols = self.columns()
        if held != "case" and any(
            c.top > self.tip[2] - GRIPPER.tip_clearance + EPS and _overlap(r, c.rect)
            for c in cols
            for r in wide
        ):
            self.held = held  # no room to open the fingers here
            return
        self.opening = GRIPPER.max_opening
        if held == "case":
            self._drop_case()

    def _drop_case(self) -> None:
        """A released pill case falls onto the highest solid under it."""
        cols = [c for c in self.columns() if c.owner != "case"]
        floor, owner = self.support([self.case_rect()], cols)
        self.case_xyz[2] = floor + self.layout.case_size[2] / 2
        self.case_parent = "drawer" if owner.startswith("drawer") else owner
        if self.case_parent == "drawer":
            self.case_drawer_dx = float(self.case_xyz[0] - self.drawer_front())
        self.case_rest_bottom = self.case_bottom()

    def goal_done(self, goal: int) -> bool:
        """Whether intent ``goal`` is achieved (CALVIN's success of that task)."""
        if goal == INTENT_LIGHT_ON:
            return self.bulb_on
        if goal == INTENT_LIGHT_OFF:
            return not self.bulb_on
        if goal == INTENT_MUTE:
            return self.muted
        return self.case_lifted()

    def hold_case_at(self, rng: np.random.Generator, lifted: bool) -> None:
        """Put the (accessible) case in the closed gripper, lifted > 5 cm or under 3 cm."""
        if self.case_parent == "drawer":
            self.sliders["drawer"].q = DRAWER.max_open
            self.case_xyz[0] = self.drawer_front() + self.case_drawer_dx
        rest = self.case_bottom()
        rise = rng.uniform(LIFT_HEIGHT + 0.01, 0.2) if lifted else rng.uniform(0.0, 0.03)
        self.tip = np.r_[self.case_xyz[:2], rest + GRIPPER.tip_clearance + rise]
        self.held = "case"
        self.case_parent = "gripper"
        self.case_rest_bottom = rest
        self.opening = self.layout.case_size[1]
        self.case_offset = GRIPPER.tip_clearance

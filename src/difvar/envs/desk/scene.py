"""Building the Desk scene: the URDF of a layout's desk and the URDF of its pill case.

Both are made of primitives by :class:`~difvar.envs.assets.UrdfBuilder` and cached by content.
The desk is one URDF whose base link holds the top, apron, legs, cabinet, floor, walls and fixed
fixtures; the drawer, the sliding door, the switch handle and the button cap are prismatic links,
the bulb and the LED fixed links the env recolours.
"""

from __future__ import annotations

from pathlib import Path

from difvar.envs.assets import RGBA, Joint, Primitive, UrdfBuilder
from difvar.envs.desk.layout import (
    BULB,
    BULB_OFF_RGBA,
    BUTTON,
    CLOCK,
    DESK,
    DOOR,
    DRAWER,
    LED_RINGING_RGBA,
    SWITCH,
    DeskLayout,
)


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
    top_c = ((DESK.front_x + DESK.back_x) / 2, 0.0, -DESK.top_thickness / 2)
    top_s = (DESK.back_x - DESK.front_x, 2 * DESK.half_y, DESK.top_thickness)
    apron_h = -DESK.top_thickness - DESK.apron_bottom_z
    apron_c = (top_c[0], 0.0, DESK.apron_bottom_z + apron_h / 2)
    leg_h = DESK.apron_bottom_z - DESK.floor_z
    parts = [
        _box(top_c, top_s, lo.desk_rgba),
        _box(apron_c, (top_s[0], top_s[1], apron_h), lo.apron_rgba),
        # Floor, back wall (behind the cabinet) and side wall (behind the desk as the camera
        # sees it): large boxes, a few triangles each.
        _box(
            (
                (DESK.floor_x0 + DESK.back_wall_x) / 2,
                (DESK.side_wall_y - 1.0) / 2,
                DESK.floor_z - 0.01,
            ),
            (DESK.back_wall_x - DESK.floor_x0, DESK.side_wall_y + 1.0, 0.02),
            lo.floor_rgba,
        ),
        _box(
            (
                DESK.back_wall_x + 0.01,
                (DESK.side_wall_y - 1.0) / 2,
                (DESK.floor_z + DESK.back_wall_top) / 2,
            ),
            (0.02, DESK.side_wall_y + 1.0, DESK.back_wall_top - DESK.floor_z),
            lo.wall_rgba,
        ),
        _box(
            (
                (DESK.floor_x0 + DESK.back_wall_x) / 2,
                DESK.side_wall_y + 0.01,
                (DESK.floor_z + DESK.back_wall_top) / 2,
            ),
            (DESK.back_wall_x - DESK.floor_x0, 0.02, DESK.back_wall_top - DESK.floor_z),
            lo.wall_rgba,
        ),
        # Robot pedestal.
        _box(
            (0.0, 0.0, DESK.floor_z / 2 - 0.005),
            (0.16, 0.16, -DESK.floor_z - 0.01),
            (0.55, 0.55, 0.58, 1),
        ),
        # Cabinet on the desk (body, dark front openings), bulb socket, alarm clock.
        _box(
            ((DESK.cabinet_x0 + DESK.back_x) / 2 + 0.005, 0.0, DESK.cabinet_top / 2),
            (DESK.back_x - DESK.cabinet_x0 - 0.01, 2 * DESK.cabinet_half_y, DESK.cabinet_top),
            lo.cabinet_rgba,
        ),
        _box(
            (DESK.cabinet_x0 + 0.0025, 0.0, DESK.cabinet_top / 2 - 0.005),
            (0.005, 2 * DESK.cabinet_half_y - 0.04, DESK.cabinet_top - 0.03),
            lo.cabinet_front_rgba,
        ),
        Primitive(
            "cylinder",
            (BULB.socket[0], BULB.socket[1], 0.0),
            (BULB.x, lo.bulb_y, DESK.cabinet_top + BULB.socket[1] / 2),
            rgba=(0.2, 0.2, 0.2, 1),
        ),
        _box(
            (CLOCK.x, lo.clock_y, DESK.cabinet_top + CLOCK.size[2] / 2), CLOCK.size, lo.clock_rgba
        ),
        # Switch rail and button housing.
        _box(
            (lo.switch_x0 + SWITCH.travel / 2, lo.switch_y, SWITCH.rail_top / 2),
            (SWITCH.travel + 4 * SWITCH.half, 2 * SWITCH.rail_half_y, SWITCH.rail_top),
            (0.35, 0.35, 0.38, 1),
        ),
        Primitive(
            "cylinder",
            (BUTTON.housing_r, BUTTON.housing_top, 0.0),
            (*lo.button_xy, BUTTON.housing_top / 2),
            rgba=(0.25, 0.25, 0.25, 1),
        ),
        *lo.extras,
    ]
    for sx in (DESK.front_x + DESK.leg_size, DESK.back_x - DESK.leg_size):
        for sy in (-DESK.half_y + DESK.leg_size, DESK.half_y - DESK.leg_size):
            parts.append(
                _box(
                    (sx, sy, DESK.floor_z + leg_h / 2),
                    (DESK.leg_size, DESK.leg_size, leg_h),
                    lo.apron_rgba,
                )
            )
    b.link("desk", parts)

    # Drawer: link frame at the closed front face (x), drawer centre (y), z = 0.
    pz0, pz1 = DRAWER.panel_z
    wall_h = DRAWER.wall_top - (DRAWER.floor_top - DRAWER.floor_t)
    wall_zc = (DRAWER.wall_top + DRAWER.floor_top - DRAWER.floor_t) / 2
    inner = DRAWER.depth - DRAWER.panel_t
    b.link(
        "drawer",
        [
            _box(
                (DRAWER.panel_t / 2, 0.0, (pz0 + pz1) / 2),
                (DRAWER.panel_t, 2 * DRAWER.half_y, pz1 - pz0),
                lo.drawer_rgba,
            ),
            _box(
                (DRAWER.panel_t + inner / 2, 0.0, DRAWER.floor_top - DRAWER.floor_t / 2),
                (inner, 2 * DRAWER.half_y, DRAWER.floor_t),
                lo.apron_rgba,
            ),
            _box(
                (DRAWER.panel_t + inner / 2, DRAWER.half_y - DRAWER.wall_t / 2, wall_zc),
                (inner, DRAWER.wall_t, wall_h),
                lo.drawer_rgba,
            ),
            _box(
                (DRAWER.panel_t + inner / 2, -DRAWER.half_y + DRAWER.wall_t / 2, wall_zc),
                (inner, DRAWER.wall_t, wall_h),
                lo.drawer_rgba,
            ),
            _box(
                (DRAWER.depth - DRAWER.wall_t / 2, 0.0, wall_zc),
                (DRAWER.wall_t, 2 * DRAWER.half_y, wall_h),
                lo.drawer_rgba,
            ),
            _box(
                (-DRAWER.knob_length / 2, 0.0, sum(DRAWER.knob_z) / 2),
                (DRAWER.knob_length, 2 * DRAWER.knob_half_y, DRAWER.knob_z[1] - DRAWER.knob_z[0]),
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
            xyz=(DRAWER.front_closed_x, lo.drawer_y, 0.0),
            axis=(-1, 0, 0),
            lower=0.0,
            upper=DRAWER.max_open,
        )
    )
    # Sliding door: link frame at the door centre for q = 0 (y = -DOOR.travel / 2).
    b.link(
        "door",
        [
            _box(
                (sum(DOOR.panel_x) / 2, 0.0, sum(DOOR.z) / 2),
                (DOOR.panel_x[1] - DOOR.panel_x[0], 2 * DOOR.half_y, DOOR.z[1] - DOOR.z[0]),
                lo.door_rgba,
            ),
            _box(
                (sum(DOOR.knob_x) / 2, 0.0, sum(DOOR.knob_z) / 2),
                (
                    DOOR.knob_x[1] - DOOR.knob_x[0],
                    2 * DOOR.knob_half_y,
                    DOOR.knob_z[1] - DOOR.knob_z[0],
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
            xyz=(0.0, -DOOR.travel / 2, 0.0),
            axis=(0, 1, 0),
            lower=0.0,
            upper=DOOR.travel,
        )
    )
    b.link(
        "switch",
        [
            _box(
                (0.0, 0.0, SWITCH.height / 2),
                (2 * SWITCH.half, 2 * SWITCH.half, SWITCH.height),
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
            upper=SWITCH.travel,
        )
    )
    b.link(
        "button",
        [
            Primitive(
                "cylinder",
                (BUTTON.cap_r, BUTTON.cap_top, 0.0),
                (0.0, 0.0, BUTTON.cap_top / 2),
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
            upper=BUTTON.travel,
        )
    )
    b.link("bulb", [Primitive("sphere", (BULB.radius, 0.0, 0.0), rgba=BULB_OFF_RGBA)])
    b.joint(
        Joint(
            "bulb_joint",
            "fixed",
            "desk",
            "bulb",
            xyz=(BULB.x, lo.bulb_y, DESK.cabinet_top + BULB.socket[1] + BULB.radius * 0.85),
        )
    )
    b.link("led", [_box((0.0, 0.0, 0.0), CLOCK.led_size, LED_RINGING_RGBA)])
    b.joint(
        Joint(
            "led_joint",
            "fixed",
            "desk",
            "led",
            xyz=(
                CLOCK.x - CLOCK.size[0] / 2 - CLOCK.led_size[0] / 2,
                lo.clock_y,
                DESK.cabinet_top + CLOCK.size[2] * 0.62,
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

"""Row-real's four objects (paper App. B.2: a mug, a soup can, a pudding box and an orange),
each a few primitives with collision shapes, and the gripper yaws that grasp them."""

from __future__ import annotations

import math
from dataclasses import dataclass

from difvar.envs.assets import Primitive, UrdfBuilder

YAWS = (0.0, math.pi / 2)  # gripper yaws (rad): fingers close along x, or along y


@dataclass(frozen=True)
class ObjectSpec:
    """An object of the row: collision/visual primitives in its frame (origin: bottom centre)."""

    name: str
    parts: tuple[Primitive, ...]
    height: float
    pregrasp_yaws: tuple[float, ...]  # gripper yaws from which it can be grasped (documentation)


def _solid(
    kind: str,
    size: tuple[float, float, float],
    xyz: tuple[float, float, float],
    rgba: tuple[float, float, float, float],
) -> Primitive:
    return Primitive(kind, size, xyz, rgba=rgba, collide=True)


def _deco(
    kind: str,
    size: tuple[float, float, float],
    xyz: tuple[float, float, float],
    rgba: tuple[float, float, float, float],
) -> Primitive:
    return Primitive(kind, size, xyz, rgba=rgba)


OBJECTS: tuple[ObjectSpec, ...] = (
    ObjectSpec(
        "mug",
        (
            _solid("cylinder", (0.04, 0.09, 0.0), (0.0, 0.0, 0.045), (0.85, 0.15, 0.15, 1)),
            _deco("cylinder", (0.034, 0.002, 0.0), (0.0, 0.0, 0.0905), (0.35, 0.08, 0.08, 1)),
            # Handle towards -x (the robot): closing the fingers along x lands one on it.
            _solid("box", (0.045, 0.014, 0.055), (-0.0625, 0.0, 0.0475), (0.80, 0.12, 0.12, 1)),
        ),
        0.09,
        (math.pi / 2,),
    ),
    ObjectSpec(
        "soup can",
        (
            _solid("cylinder", (0.033, 0.10, 0.0), (0.0, 0.0, 0.05), (0.80, 0.10, 0.10, 1)),
            _deco("cylinder", (0.0335, 0.04, 0.0), (0.0, 0.0, 0.05), (0.95, 0.95, 0.92, 1)),
        ),
        0.10,
        YAWS,
    ),
    ObjectSpec(
        "pudding box",
        (
            _solid("box", (0.045, 0.13, 0.075), (0.0, 0.0, 0.0375), (0.45, 0.28, 0.15, 1)),
            _deco("box", (0.046, 0.09, 0.03), (0.0, 0.0, 0.045), (0.95, 0.85, 0.70, 1)),
        ),
        0.075,
        (0.0,),
    ),
    ObjectSpec(
        "orange",
        (_solid("sphere", (0.037, 0.0, 0.0), (0.0, 0.0, 0.037), (1.0, 0.55, 0.05, 1)),),
        0.074,
        YAWS,
    ),
)


def object_urdf(spec: ObjectSpec) -> str:
    """Path of the (cached) URDF of one object."""
    b = UrdfBuilder(f"difvar_{spec.name.replace(' ', '_')}")
    b.link("object", list(spec.parts), mass=0.1)
    return str(b.write())


__all__ = ["OBJECTS", "YAWS", "ObjectSpec", "object_urdf"]

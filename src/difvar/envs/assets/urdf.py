"""A tiny URDF writer for scenes made of primitives (boxes, cylinders, spheres).

TinyRenderer's cost follows triangles and covered pixels, so difvar's worlds are built from a few
primitives. :class:`UrdfBuilder` collects links (each with any number of coloured primitive
visuals and optional box collisions) and joints, and writes a URDF into the asset cache, named by
a hash of its content so that equal scenes share one file.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from difvar.envs.assets.mesh import cache_dir
from difvar.utils import write_text_atomic

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]


def _fmt(v: tuple[float, ...]) -> str:
    return " ".join(f"{x:.5f}" for x in v)


@dataclass(frozen=True)
class Primitive:
    """One visual primitive in its link's frame.

    Attributes:
        kind: ``box`` (``size`` = full extents x, y, z), ``cylinder`` (``size`` = radius,
            length, unused) along the local z axis, or ``sphere`` (``size`` = radius, unused,
            unused). Metres.
        xyz / rpy: pose in the link frame (m, rad).
        rgba: colour.
        name: visual name (lets the env find it again; optional).
        collide: also add a collision of the same shape (needed by ray tests).
    """

    kind: str
    size: Vec3
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    rgba: RGBA = (0.7, 0.7, 0.7, 1.0)
    name: str = ""
    collide: bool = False

    def geometry(self, parent: ET.Element) -> None:
        geom = ET.SubElement(parent, "geometry")
        if self.kind == "box":
            ET.SubElement(geom, "box", size=_fmt(self.size))
        elif self.kind == "cylinder":
            ET.SubElement(
                geom, "cylinder", radius=f"{self.size[0]:.5f}", length=f"{self.size[1]:.5f}"
            )
        elif self.kind == "sphere":
            ET.SubElement(geom, "sphere", radius=f"{self.size[0]:.5f}")
        else:
            raise ValueError(f"unknown primitive kind {self.kind!r} (box, cylinder, sphere)")


@dataclass
class Link:
    """A link: primitives and a mass (0 = static when it is the base)."""

    name: str
    parts: list[Primitive] = field(default_factory=list)
    mass: float = 0.0


@dataclass(frozen=True)
class Joint:
    """A joint between two links: ``fixed``, ``prismatic`` or ``revolute`` about/along ``axis``."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (1.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0


class UrdfBuilder:
    """Collects links and joints; :meth:`write` returns the path of the cached URDF."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.links: list[Link] = []
        self.joints: list[Joint] = []

    def link(self, name: str, parts: list[Primitive], mass: float = 0.0) -> Link:
        if any(link.name == name for link in self.links):
            raise ValueError(f"link {name!r} defined twice in {self.name}")
        lk = Link(name, list(parts), mass)
        self.links.append(lk)
        return lk

    def joint(self, joint: Joint) -> None:
        names = {link.name for link in self.links}
        for end in (joint.parent, joint.child):
            if end not in names:
                raise ValueError(f"joint {joint.name!r}: unknown link {end!r}")
        self.joints.append(joint)

    def to_xml(self) -> str:
        root = ET.Element("robot", name=self.name)
        for lk in self.links:
            el = ET.SubElement(root, "link", name=lk.name)
            inertial = ET.SubElement(el, "inertial")
            ET.SubElement(inertial, "mass", value=f"{lk.mass:.4f}")
            ET.SubElement(
                inertial, "inertia", ixx="1e-4", ixy="0", ixz="0", iyy="1e-4", iyz="0", izz="1e-4"
            )
            for i, part in enumerate(lk.parts):
                vis = ET.SubElement(el, "visual", name=part.name or f"{lk.name}_{i}")
                ET.SubElement(vis, "origin", xyz=_fmt(part.xyz), rpy=_fmt(part.rpy))
                part.geometry(vis)
                mat = ET.SubElement(vis, "material", name=f"{lk.name}_m{i}")
                ET.SubElement(mat, "color", rgba=_fmt(part.rgba))
                if part.collide:
                    col = ET.SubElement(el, "collision")
                    ET.SubElement(col, "origin", xyz=_fmt(part.xyz), rpy=_fmt(part.rpy))
                    part.geometry(col)
        for j in self.joints:
            el = ET.SubElement(root, "joint", name=j.name, type=j.kind)
            ET.SubElement(el, "parent", link=j.parent)
            ET.SubElement(el, "child", link=j.child)
            ET.SubElement(el, "origin", xyz=_fmt(j.xyz), rpy=_fmt(j.rpy))
            if j.kind != "fixed":
                ET.SubElement(el, "axis", xyz=_fmt(j.axis))
                ET.SubElement(
                    el,
                    "limit",
                    lower=f"{j.lower:.5f}",
                    upper=f"{j.upper:.5f}",
                    effort="100",
                    velocity="1",
                )
        ET.indent(root)  # Bullet's URDF reader fails on very long lines
        return ET.tostring(root, encoding="unicode")

    def write(self) -> Path:
        """Write the URDF (once per content) into the asset cache and return its path."""
        text = self.to_xml()
        digest = hashlib.sha1(text.encode()).hexdigest()[:12]
        out = cache_dir() / f"{self.name}_{digest}.urdf"
        if not out.is_file():
            write_text_atomic(out, text)
        return out

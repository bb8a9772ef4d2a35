"""The low-poly Franka Panda of the Desk world, generated at run time from pybullet_data.

:func:`lowpoly_panda_urdf` keeps the stock Franka Panda kinematics (joints, limits, the prismatic
fingers and the ``panda_grasptarget`` frame) and replaces every link's visual by one primitive
fitted to the link's collision mesh: the stock meshes cost ~20 ms per TinyRenderer frame, the
primitives a fraction of a millisecond. Each primitive is also the link's collision shape, for
ray tests only (does the arm hide the bulb?): the Desk arm is kinematic and nothing steps its
physics (its interactions are computed geometrically, see :mod:`difvar.envs.desk`).
"""

from __future__ import annotations

import copy
import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import pybullet_data

from difvar.envs.assets.mesh import cache_dir, fit_cylinder, read_obj_vertices, rpy_matrix
from difvar.utils import write_text_atomic

PANDA_WHITE = (0.92, 0.92, 0.92, 1.0)
PANDA_DARK = (0.22, 0.22, 0.24, 1.0)
PANDA_DARK_LINKS = ("panda_link0", "panda_link7", "panda_leftfinger", "panda_rightfinger")
PANDA_BOX_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
# The collision hulls include the joint housings: a cylinder of their mean width looks too fat.
PANDA_RADIUS_SCALE = 0.72
PANDA_REST_POSE = (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785)  # arm joints 0-6 (rad), gripper down


def _add_visual(
    link: ET.Element,
    name: str,
    xyz: str,
    rpy: str,
    geom: ET.Element,
    rgba: tuple[float, float, float, float],
) -> None:
    vis = ET.SubElement(link, "visual")
    ET.SubElement(vis, "origin", xyz=xyz, rpy=rpy)
    g = ET.SubElement(vis, "geometry")
    g.append(geom)
    mat = ET.SubElement(vis, "material", name=f"lp_{name}")
    ET.SubElement(mat, "color", rgba=" ".join(f"{c:.3f}" for c in rgba))
    # The same primitive as a collision shape: ray tests (what the camera sees) hit the arm.
    # Nothing in difvar steps the physics of the kinematic arm, so it never collides.
    col = ET.SubElement(link, "collision")
    ET.SubElement(col, "origin", xyz=xyz, rpy=rpy)
    ET.SubElement(col, "geometry").append(copy.deepcopy(geom))


@functools.lru_cache(maxsize=2)
def lowpoly_panda_urdf() -> str:
    """Path of a Franka Panda URDF with one primitive per link, as visual and as collision (for
    ray tests; the arm is kinematic)."""
    out = cache_dir() / "panda_lowpoly_v3.urdf"
    if out.is_file():
        return str(out)
    src_dir = Path(pybullet_data.getDataPath()) / "franka_panda"
    tree = ET.parse(src_dir / "panda.urdf")
    root = tree.getroot()
    for link in root.findall("link"):
        name = link.get("name", "")
        col = link.find("collision")
        mesh = col.find("geometry/mesh") if col is not None else None
        for el in link.findall("visual") + link.findall("collision"):
            link.remove(el)
        if mesh is None:
            continue
        fname = mesh.get("filename", "").replace("package://", "")
        verts = read_obj_vertices(src_dir / fname)
        origin = col.find("origin") if col is not None else None
        if origin is not None and origin.get("rpy"):
            verts = verts @ rpy_matrix(origin.get("rpy", "0 0 0")).T
        rgba = PANDA_DARK if name in PANDA_DARK_LINKS else PANDA_WHITE
        if name in PANDA_BOX_LINKS:
            lo, hi = verts.min(0), verts.max(0)
            ctr, ext = (lo + hi) / 2, hi - lo
            geom = ET.Element("box", size=" ".join(f"{e:.4f}" for e in ext))
            _add_visual(link, name, " ".join(f"{c:.4f}" for c in ctr), "0 0 0", geom, rgba)
        else:
            xyz, rpy, radius, length = fit_cylinder(verts)
            radius *= PANDA_RADIUS_SCALE
            geom = ET.Element("cylinder", radius=f"{radius:.4f}", length=f"{length:.4f}")
            _add_visual(link, name, xyz, rpy, geom, rgba)
    write_text_atomic(out, ET.tostring(root, encoding="unicode"))
    return str(out)

"""Low-poly robots for the Desk and Row-real worlds, generated from pybullet_data.

* :func:`lowpoly_panda_urdf` keeps the stock Franka Panda kinematics (joints, limits, the
  prismatic fingers and the ``panda_grasptarget`` frame) and replaces every link's visual by one
  primitive fitted to the link's collision mesh: the stock meshes cost ~20 ms per TinyRenderer
  frame, the primitives a fraction of a millisecond. Each primitive is also the link's collision
  shape, for ray tests only (does the arm hide the bulb?): the Desk arm is kinematic and nothing
  steps its physics (its interactions are computed geometrically, see :mod:`difvar.envs.desk`).
* :func:`lowpoly_kuka_gripper_urdf` is the low-poly Kuka of :mod:`difvar.envs.assets` with a
  two-finger gripper whose fingers are prismatic joints with box collisions, so that a grasp can
  be checked against the objects' real geometry (Row-real).
"""

from __future__ import annotations

import copy
import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet_data

from difvar.envs.assets import _cache_dir, _fit_cylinder, lowpoly_kuka_urdf
from difvar.utils import write_text_atomic

PANDA_WHITE = (0.92, 0.92, 0.92, 1.0)
PANDA_DARK = (0.22, 0.22, 0.24, 1.0)
PANDA_DARK_LINKS = ("panda_link0", "panda_link7", "panda_leftfinger", "panda_rightfinger")
PANDA_BOX_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
# The collision hulls include the joint housings: a cylinder of their mean width looks too fat.
PANDA_RADIUS_SCALE = 0.72

# Row-real gripper (metres, in the Kuka gripper link frame; z points from the flange to the tip).
KUKA_FINGER_MAX_OPENING = 0.06  # each finger's travel from the centre: opening up to 0.12
KUKA_FINGER_SIZE = (0.012, 0.022, 0.075)  # thickness (closing axis x), width (y), length (z)
KUKA_FINGER_Z = 0.0575  # finger centre below the flange (tip at 0.095, the tool tip)


def read_obj_vertices(path: str | Path) -> np.ndarray:
    """Vertices of a Wavefront OBJ file, ``(n, 3)`` float32 (the file's units, metres here)."""
    verts = [
        [float(v) for v in line.split()[1:4]]
        for line in Path(path).read_text(errors="ignore").splitlines()
        if line.startswith("v ")
    ]
    if not verts:
        raise ValueError(f"{path}: no vertices (not an OBJ mesh?)")
    return np.asarray(verts, dtype=np.float32)


def _rpy_matrix(rpy: str) -> np.ndarray:
    r, p_, y = (float(v) for v in rpy.split())
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p_), np.sin(p_), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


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
    out = _cache_dir() / "panda_lowpoly_v3.urdf"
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
            verts = verts @ _rpy_matrix(origin.get("rpy", "0 0 0")).T
        rgba = PANDA_DARK if name in PANDA_DARK_LINKS else PANDA_WHITE
        if name in PANDA_BOX_LINKS:
            lo, hi = verts.min(0), verts.max(0)
            ctr, ext = (lo + hi) / 2, hi - lo
            geom = ET.Element("box", size=" ".join(f"{e:.4f}" for e in ext))
            _add_visual(link, name, " ".join(f"{c:.4f}" for c in ctr), "0 0 0", geom, rgba)
        else:
            xyz, rpy, radius, length = _fit_cylinder(verts)
            radius *= PANDA_RADIUS_SCALE
            geom = ET.Element("cylinder", radius=f"{radius:.4f}", length=f"{length:.4f}")
            _add_visual(link, name, xyz, rpy, geom, rgba)
    write_text_atomic(out, ET.tostring(root, encoding="unicode"))
    return str(out)


@functools.lru_cache(maxsize=2)
def lowpoly_kuka_gripper_urdf() -> str:
    """Path of the low-poly Kuka with prismatic box fingers (joints ``finger_l/r_joint``).

    Each finger slides along the gripper's x axis from ``0`` (touching the centre line) to
    :data:`KUKA_FINGER_MAX_OPENING`; links ``finger_l`` / ``finger_r`` carry box collisions of
    :data:`KUKA_FINGER_SIZE` so contact with objects can be queried (``getClosestPoints``).
    The ``tool_tip`` link (between the finger tips) stays the end-effector point.
    """
    out = _cache_dir() / "kuka_lowpoly_gripper_v2.urdf"
    if out.is_file():
        return str(out)
    root = ET.parse(lowpoly_kuka_urdf()).getroot()
    gripper = next(lk for lk in root.findall("link") if lk.get("name") == "gripper")
    for vis in gripper.findall("visual"):
        if vis.get("name", "").startswith("finger"):
            gripper.remove(vis)
    t, w, h = KUKA_FINGER_SIZE
    tool_rgba = "0.15 0.15 0.15 1.0"
    for side, sign in (("l", 1.0), ("r", -1.0)):
        link = ET.SubElement(root, "link", name=f"finger_{side}")
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "mass", value="0.02")
        ET.SubElement(
            inertial, "inertia", ixx="1e-6", ixy="0", ixz="0", iyy="1e-6", iyz="0", izz="1e-6"
        )
        # The finger frame sits on the centre line; the box is offset outwards by half its
        # thickness, so joint position q = distance of the finger's inner face from the centre.
        box_xyz = f"{sign * t / 2:.4f} 0 0"
        for tag in ("visual", "collision"):
            el = ET.SubElement(link, tag)
            ET.SubElement(el, "origin", xyz=box_xyz, rpy="0 0 0")
            ET.SubElement(ET.SubElement(el, "geometry"), "box", size=f"{t} {w} {h}")
            if tag == "visual":
                mat = ET.SubElement(el, "material", name=f"finger_{side}_m")
                ET.SubElement(mat, "color", rgba=tool_rgba)
        j = ET.SubElement(root, "joint", name=f"finger_{side}_joint", type="prismatic")
        ET.SubElement(j, "parent", link="gripper")
        ET.SubElement(j, "child", link=f"finger_{side}")
        ET.SubElement(j, "origin", xyz=f"0 0 {KUKA_FINGER_Z}", rpy="0 0 0")
        ET.SubElement(j, "axis", xyz=f"{sign:.0f} 0 0")
        ET.SubElement(
            j,
            "limit",
            lower="0",
            upper=f"{KUKA_FINGER_MAX_OPENING}",
            effort="20",
            velocity="0.2",
        )
    write_text_atomic(out, ET.tostring(root, encoding="unicode"))
    return str(out)

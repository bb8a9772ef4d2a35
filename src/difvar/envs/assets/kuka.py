"""The low-poly Kuka iiwa of Row and Row-real, generated at run time from pybullet_data.

TinyRenderer's cost follows the triangle count, and the stock Kuka iiwa meshes make a 64 px frame
cost 4-6 ms. :func:`lowpoly_kuka_urdf` keeps the stock kinematics and collision meshes and swaps
each link's visual for a primitive (a capped cylinder fitted to the link's collision mesh), then
adds a two-finger gripper of boxes. :func:`lowpoly_kuka_gripper_urdf` makes the fingers prismatic
joints with box collisions, so that a grasp can be checked against the objects' real geometry
(Row-real). The generated URDFs live in the asset cache folder and are rebuilt when missing.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import pybullet_data

from difvar.envs.assets.mesh import cache_dir, fit_cylinder, read_stl
from difvar.utils import write_text_atomic

# Row-real gripper of :func:`lowpoly_kuka_gripper_urdf` (metres, in the Kuka gripper link frame; z points from the flange to the tip).
KUKA_FINGER_MAX_OPENING = 0.06  # each finger's travel from the centre: opening up to 0.12
KUKA_FINGER_SIZE = (0.012, 0.022, 0.075)  # thickness (closing axis x), width (y), length (z)
KUKA_FINGER_Z = 0.0575  # finger centre below the flange (tip at 0.095, the tool tip)
KUKA_REST_POSE = (0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0)  # arm joints 0-6 (rad), tool above the table

KUKA_COLORS = {
    0: (0.25, 0.25, 0.28, 1.0),
    "default": (0.85, 0.45, 0.12, 1.0),
    "tool": (0.15, 0.15, 0.15, 1.0),
}


@functools.lru_cache(maxsize=4)
def lowpoly_kuka_urdf(finger_gap: float = 0.03) -> str:
    """Path of a Kuka iiwa URDF with primitive visuals and a box gripper (tool tip link)."""
    out = cache_dir() / f"kuka_lowpoly_v2_{finger_gap:.3f}.urdf"
    if out.is_file():
        return str(out)
    src_dir = Path(pybullet_data.getDataPath()) / "kuka_iiwa"
    tree = ET.parse(src_dir / "model.urdf")
    root = tree.getroot()
    for i, link in enumerate(root.findall("link")):
        col = link.find("collision/geometry/mesh")
        for vis in link.findall("visual"):
            link.remove(vis)
        for colel in link.findall("collision"):
            mesh = colel.find("geometry/mesh")
            if mesh is not None:
                mesh.set("filename", str(src_dir / mesh.get("filename", "")))
        if col is None:
            continue
        verts = read_stl(src_dir / col.get("filename", ""))
        xyz, rpy, r, length = fit_cylinder(verts)
        rgba = KUKA_COLORS.get(i, KUKA_COLORS["default"])
        vis = ET.SubElement(link, "visual")
        ET.SubElement(vis, "origin", xyz=xyz, rpy=rpy)
        geom = ET.SubElement(vis, "geometry")
        ET.SubElement(geom, "cylinder", radius=f"{r:.4f}", length=f"{length:.4f}")
        mat = ET.SubElement(vis, "material", name=f"lp{i}")
        ET.SubElement(mat, "color", rgba=" ".join(map(str, rgba)))
    # Gripper: a palm and two fingers of boxes; the "tool_tip" link marks the end-effector point.
    last = root.findall("link")[-1].get("name")
    tool = ET.SubElement(root, "link", name="gripper")
    ET.SubElement(ET.SubElement(tool, "inertial"), "mass", value="0.1")
    tool.find("inertial").append(
        ET.Element("inertia", ixx="1e-4", ixy="0", ixz="0", iyy="1e-4", iyz="0", izz="1e-4")
    )
    tc = KUKA_COLORS["tool"]
    for name, xyz, size in (
        ("palm", "0 0 0.015", "0.09 0.03 0.03"),
        ("finger_l", f"{finger_gap:.3f} 0 0.06", "0.012 0.025 0.07"),
        ("finger_r", f"{-finger_gap:.3f} 0 0.06", "0.012 0.025 0.07"),
    ):
        vis = ET.SubElement(tool, "visual", name=name)
        ET.SubElement(vis, "origin", xyz=xyz, rpy="0 0 0")
        ET.SubElement(ET.SubElement(vis, "geometry"), "box", size=size)
        mat = ET.SubElement(vis, "material", name=f"tool_{name}")
        ET.SubElement(mat, "color", rgba=" ".join(map(str, tc)))
    j = ET.SubElement(root, "joint", name="gripper_joint", type="fixed")
    ET.SubElement(j, "parent", link=last)
    ET.SubElement(j, "child", link="gripper")
    ET.SubElement(j, "origin", xyz="0 0 0.045", rpy="0 0 0")
    tip = ET.SubElement(root, "link", name="tool_tip")
    ET.SubElement(ET.SubElement(tip, "inertial"), "mass", value="0.01")
    tip.find("inertial").append(
        ET.Element("inertia", ixx="1e-6", ixy="0", ixz="0", iyy="1e-6", iyz="0", izz="1e-6")
    )
    j2 = ET.SubElement(root, "joint", name="tool_tip_joint", type="fixed")
    ET.SubElement(j2, "parent", link="gripper")
    ET.SubElement(j2, "child", link="tool_tip")
    ET.SubElement(j2, "origin", xyz="0 0 0.095", rpy="0 0 0")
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
    out = cache_dir() / "kuka_lowpoly_gripper_v2.urdf"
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

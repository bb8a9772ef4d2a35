"""Low-poly robot and object assets, generated at run time from pybullet_data.

TinyRenderer's cost follows the triangle count, and the stock Kuka iiwa meshes make a 64 px frame
cost 4-6 ms. We keep the stock kinematics and collision meshes and swap each link's visual for a
primitive (a capped cylinder fitted to the link's collision mesh), then add a two-finger gripper
of boxes. The generated URDF lives in a per-user cache folder and is rebuilt when missing.
"""

from __future__ import annotations

import functools
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet_data

from difvar.utils import write_text_atomic

KUKA_COLORS = {
    0: (0.25, 0.25, 0.28, 1.0),
    "default": (0.85, 0.45, 0.12, 1.0),
    "tool": (0.15, 0.15, 0.15, 1.0),
}


def read_stl(path: str | Path) -> np.ndarray:
    """Vertices of a binary or ASCII STL file, ``(n, 3)`` float32 in metres."""
    data = Path(path).read_bytes()
    if data[:5] == b"solid" and b"facet" in data[:512]:
        verts = [
            [float(v) for v in line.split()[1:4]]
            for line in data.decode(errors="ignore").splitlines()
            if line.strip().startswith("vertex")
        ]
        return np.asarray(verts, dtype=np.float32)
    n = int(np.frombuffer(data[80:84], dtype="<u4")[0])
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    tris = np.frombuffer(data[84 : 84 + n * 50], dtype=rec, count=n)
    return tris["v"].reshape(-1, 3).astype(np.float32)


def _cache_dir() -> Path:
    d = Path(
        os.environ.get("DIFVAR_CACHE", Path(tempfile.gettempdir()) / f"difvar-assets-{os.getuid()}")
    )
    d.mkdir(parents=True, exist_ok=True)
    return d


def _fit_cylinder(verts: np.ndarray) -> tuple[str, str, float, float]:
    """An (origin xyz, rpy, radius, length) cylinder covering a link's AABB along its long axis."""
    lo, hi = verts.min(0), verts.max(0)
    ext, ctr = hi - lo, (hi + lo) / 2
    axis = int(np.argmax(ext))
    others = [i for i in range(3) if i != axis]
    radius = float(np.mean(ext[others]) / 2)
    length = float(max(ext[axis] - radius, 0.02))
    rpy = {0: "0 1.5708 0", 1: "1.5708 0 0", 2: "0 0 0"}[axis]
    return " ".join(f"{c:.4f}" for c in ctr), rpy, radius, length


@functools.lru_cache(maxsize=4)
def lowpoly_kuka_urdf(finger_gap: float = 0.03) -> str:
    """Path of a Kuka iiwa URDF with primitive visuals and a box gripper (tool tip link)."""
    out = _cache_dir() / f"kuka_lowpoly_v2_{finger_gap:.3f}.urdf"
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
        xyz, rpy, r, length = _fit_cylinder(verts)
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

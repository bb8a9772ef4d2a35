"""Mesh helpers for the generated robot assets: vertices of STL and OBJ files, a cylinder fitted
to a link's mesh, URDF ``rpy`` rotations, and the per-user cache folder the URDFs are written to
(``$DIFVAR_CACHE``, else ``<tmp>/difvar-assets-<uid>``)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def cache_dir() -> Path:
    """The asset cache folder (created when missing)."""
    d = Path(
        os.environ.get("DIFVAR_CACHE", Path(tempfile.gettempdir()) / f"difvar-assets-{os.getuid()}")
    )
    d.mkdir(parents=True, exist_ok=True)
    return d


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


def fit_cylinder(verts: np.ndarray) -> tuple[str, str, float, float]:
    """An (origin xyz, rpy, radius, length) cylinder covering a link's AABB along its long axis.

    ``verts``: ``(n, 3)`` metres. The origin and rpy are URDF strings; radius and length metres.
    """
    lo, hi = verts.min(0), verts.max(0)
    ext, ctr = hi - lo, (hi + lo) / 2
    axis = int(np.argmax(ext))
    others = [i for i in range(3) if i != axis]
    radius = float(np.mean(ext[others]) / 2)
    length = float(max(ext[axis] - radius, 0.02))
    rpy = {0: "0 1.5708 0", 1: "1.5708 0 0", 2: "0 0 0"}[axis]
    return " ".join(f"{c:.4f}" for c in ctr), rpy, radius, length


def rpy_matrix(rpy: str) -> np.ndarray:
    """The ``(3, 3)`` rotation of a URDF ``rpy`` string (roll, pitch, yaw in rad; R = Rz Ry Rx)."""
    r, p_, y = (float(v) for v in rpy.split())
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p_), np.sin(p_), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx

"""What the Home agent sees: its camera, and iTHOR-style visibility of the task objects.

An object is "in view" when some of its visibility points lies in the camera frustum, within
:data:`~difvar.envs.home.layout.VIEW_DISTANCE`, and the ray from the camera reaches it first
(:func:`visible_batch`; one PyBullet body per room part, :func:`build_bodies`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from difvar.envs.base import Camera
from difvar.envs.home.layout import (
    CAMERA_FOV,
    CAMERA_HEIGHT,
    CAMERA_NEAR,
    CAMERA_PITCH,
    N_HEADINGS,
    TASK_OBJECTS,
    VIEW_DISTANCE,
    FloorPlan,
    Part,
)
from difvar.envs.home.navigation import heading_vector


def camera_for(pos: np.ndarray, h: int) -> Camera:
    """The agent's camera at ``pos`` facing heading ``h`` (pitched down)."""
    fwd = heading_vector(h)
    eye = (float(pos[0]), float(pos[1]), CAMERA_HEIGHT)
    c, s = math.cos(CAMERA_PITCH), math.sin(CAMERA_PITCH)
    target = (eye[0] + fwd[0] * c, eye[1] + fwd[1] * c, CAMERA_HEIGHT - s)
    return Camera(eye=eye, target=target, fov=CAMERA_FOV, near=CAMERA_NEAR, far=12.0)


def in_frustum(eyes: np.ndarray, headings: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which points are in view and within :data:`VIEW_DISTANCE`, ignoring occlusion.

    Args:
        eyes: camera positions ``(n, 3)``; headings: ``(n,)`` ints; pts: ``(m, 3)``.

    Returns:
        ``(n, m)`` bool.
    """
    basis = _CAMERA_BASIS[np.asarray(headings) % N_HEADINGS]  # (n, 3 axes, 3)
    d = pts[None, :, :] - eyes[:, None, :]
    fru = np.einsum("nmk,nak->anm", d, basis)
    f, r, u = fru[0], fru[1], fru[2]
    t = math.tan(math.radians(CAMERA_FOV) / 2)
    dist2 = np.einsum("nmk,nmk->nm", d, d)
    return (
        (f > CAMERA_NEAR)
        & (np.abs(r) <= f * t)
        & (np.abs(u) <= f * t)
        & (dist2 <= VIEW_DISTANCE**2)
    )


def _camera_basis() -> np.ndarray:
    """Per heading, the camera's forward, right and up unit vectors, ``(N_HEADINGS, 3, 3)``."""
    a = np.arange(N_HEADINGS) * 2 * np.pi / N_HEADINGS
    c, s = math.cos(CAMERA_PITCH), math.sin(CAMERA_PITCH)
    fwd = np.stack([np.cos(a) * c, np.sin(a) * c, np.full_like(a, -s)], 1)
    right = np.stack([np.sin(a), -np.cos(a), np.zeros_like(a)], 1)
    up = np.cross(right, fwd)
    return np.stack([fwd, right, up], 1)


_CAMERA_BASIS = _camera_basis()


def build_bodies(
    client: Any, fp: FloorPlan, visuals: Any = None
) -> tuple[list[int], dict[str, set[int]]]:
    """Create one static body per part (collision shape, and a visual when ``visuals`` gives
    one: ``visuals(part) -> (visual id, collision id)``). Returns the bodies and, per task
    object, its body ids."""
    bodies: list[int] = []
    owners: dict[str, set[int]] = {o: set() for o in TASK_OBJECTS}
    for part in fp.parts:
        if visuals is not None:
            vis, col = visuals(part)
        else:
            vis, col = -1, _collision_shape(client, part)
        body = client.createMultiBody(0, col, vis, list(part.center))
        bodies.append(body)
        if part.obj:
            owners[part.obj].add(body)
    return bodies, owners


def _collision_shape(client: Any, part: Part) -> int:
    if part.shape == "box":
        return client.createCollisionShape(client.GEOM_BOX, halfExtents=[s / 2 for s in part.size])
    if part.shape == "cylinder":
        return client.createCollisionShape(
            client.GEOM_CYLINDER, radius=part.size[0], height=part.size[1]
        )
    return client.createCollisionShape(client.GEOM_SPHERE, radius=part.size[0])


def visibility_points(fp: FloorPlan) -> dict[str, np.ndarray]:
    """Per task object, the points that make it "in view": the lamp's shade, the TV's screen
    panel, the pillows (the parts that show the object's state), ``(k, 3)`` each."""
    return {
        o: np.vstack(
            [p_.visibility_points() for p_ in fp.parts if p_.obj == o and (p_.role or o == "tv")]
        )
        for o in TASK_OBJECTS
    }


def visible_batch(
    client: Any, eyes: np.ndarray, heads: np.ndarray, pts: np.ndarray, owners: np.ndarray
) -> np.ndarray:
    """iTHOR-style visibility from many camera poses, ``(n,)`` bool: some point of ``pts`` is
    in the frustum, within :data:`VIEW_DISTANCE`, and the ray from the camera reaches the
    object (first hit is one of ``owners``' bodies, or nothing) before anything else."""
    cand = in_frustum(eyes, heads, pts)
    out = np.zeros(len(eyes), bool)
    pose_idx, pt_idx = np.nonzero(cand)
    batch = 16_000  # below PyBullet's MAX_RAY_INTERSECTION_BATCH_SIZE
    for s in range(0, len(pose_idx), batch):
        pi, qi = pose_idx[s : s + batch], pt_idx[s : s + batch]
        hits = client.rayTestBatch(eyes[pi].tolist(), pts[qi].tolist())
        hit_ids = np.array([h[0] for h in hits])
        ok = np.isin(hit_ids, owners) | (hit_ids < 0)
        out[pi[ok]] = True
    return out

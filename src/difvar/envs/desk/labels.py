"""The Desk's visibility tests, which decide the current sound S_t: is the bulb (the LED) in view?

A part is "in view" when at least half of a few points on it (:func:`probe_points`) are hidden
neither by the arm nor by the pill case, seen from the camera (:func:`points_in_view`, ray tests
against the arm's primitives). The env labels a view, in priority order, with the pill case
lifted, then the muted alarm clock's red LED in view, then the bulb in view (lit = "activate",
dark = "deactivate"), else the empty intent.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from difvar.envs.bullet import DirectClient

RAY_STOP_SHORT = 0.01  # m: rays stop this far before each probe point (not to hit the part)


def probe_points(
    client: DirectClient, body: int, link: int, offsets: tuple[float, ...]
) -> np.ndarray:
    """Points on a fixed part for the visibility test, ``(K, 3)`` m: the link's centre and the
    centre moved by each offset (m) along world y and z, both signs (``K = 1 + 4 len(offsets)``)."""
    centre = np.asarray(client.getLinkState(body, link)[0], dtype=np.float64)
    pts = [centre]
    for d in offsets:
        for axis in (1, 2):
            for sign in (-1.0, 1.0):
                q = centre.copy()
                q[axis] += sign * d
                pts.append(q)
    return np.stack(pts)


def points_in_view(
    client: DirectClient, eye: np.ndarray, points: np.ndarray, hiders: Collection[int]
) -> bool:
    """Whether at least half of ``points`` ``(K, 3)`` are hidden by none of the bodies
    ``hiders``, seen from ``eye`` ``(3,)`` (one batch of ray tests)."""
    d = points - eye
    ends = points - RAY_STOP_SHORT * d / np.linalg.norm(d, axis=1, keepdims=True)
    hits = client.rayTestBatch([eye.tolist()] * len(points), ends.tolist())
    hidden = sum(h[0] in hiders for h in hits)
    return 2 * hidden <= len(points)

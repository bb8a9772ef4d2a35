"""Moving in a Home floor plan: floor occupancy, the agent's moves, the reachable pose lattice.

The agent's centre may stand where the floor is free of furniture and walls inflated by its
radius (:class:`OccupancyMap`); a move is allowed when the points along it are free
(:func:`can_move`). Resets and the scripted solver use the lattice of reachable points
(multiples of :data:`~difvar.envs.home.layout.GRID`, :func:`lattice_cells`,
:func:`largest_component`).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from difvar.envs.home.layout import (
    AGENT_RADIUS,
    GRID,
    MOVE_OFFSETS,
    N_HEADINGS,
    OCC_RES,
    FloorPlan,
)


class OccupancyMap:
    """Floor occupancy of a plan at :data:`OCC_RES`: raw (furniture, walls) and inflated by the
    agent radius (where the agent's centre may be)."""

    def __init__(self, fp: FloorPlan) -> None:
        self.width, self.depth = fp.width, fp.depth
        nx, ny = int(round(fp.width / OCC_RES)), int(round(fp.depth / OCC_RES))
        xs = (np.arange(nx) + 0.5) * OCC_RES
        ys = (np.arange(ny) + 0.5) * OCC_RES
        self.raw = np.zeros((nx, ny), bool)
        self.free = np.ones((nx, ny), bool)
        self.free[xs < AGENT_RADIUS, :] = False
        self.free[xs > fp.width - AGENT_RADIUS, :] = False
        self.free[:, ys < AGENT_RADIUS] = False
        self.free[:, ys > fp.depth - AGENT_RADIUS] = False
        for x0, x1, y0, y1 in fp.solid_rects():
            self.raw[np.ix_((xs >= x0) & (xs <= x1), (ys >= y0) & (ys <= y1))] = True
            # Minkowski sum of the rectangle and the agent's disc.
            dx = np.maximum(np.maximum(x0 - xs, xs - x1), 0.0)[:, None]
            dy = np.maximum(np.maximum(y0 - ys, ys - y1), 0.0)[None, :]
            self.free &= dx**2 + dy**2 > AGENT_RADIUS**2

    def _index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.floor(xy[..., 0] / OCC_RES).astype(int)
        j = np.floor(xy[..., 1] / OCC_RES).astype(int)
        inside = (i >= 0) & (j >= 0) & (i < self.raw.shape[0]) & (j < self.raw.shape[1])
        return np.clip(i, 0, self.raw.shape[0] - 1), np.clip(j, 0, self.raw.shape[1] - 1), inside

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """Whether the agent's centre may stand at ``xy`` ``(..., 2)``."""
        i, j, inside = self._index(np.asarray(xy, dtype=np.float64))
        return self.free[i, j] & inside

    def occupied(self, xy: np.ndarray) -> np.ndarray:
        """Raw occupancy at ``xy`` ``(..., 2)`` (outside the room counts as occupied)."""
        i, j, inside = self._index(np.asarray(xy, dtype=np.float64))
        return self.raw[i, j] | ~inside


def heading_vector(h: int) -> np.ndarray:
    a = h * 2 * math.pi / N_HEADINGS
    return np.array([math.cos(a), math.sin(a)])


def move_target(pos: np.ndarray, h: int, action: int) -> np.ndarray:
    """Where a move action would take the agent (before the collision check)."""
    return pos + GRID * heading_vector((h + MOVE_OFFSETS[action]) % N_HEADINGS)


def can_move(occ: OccupancyMap, pos: np.ndarray, target: np.ndarray) -> bool:
    """A straight move is allowed when the end point and the points along it are free."""
    pts = pos + np.linspace(0.25, 1.0, 4)[:, None] * (target - pos)
    return bool(np.all(occ.is_free(pts)))


def lattice_cells(fp: FloorPlan, occ: OccupancyMap) -> np.ndarray:
    """Free lattice points (multiples of :data:`GRID`) of a plan, ``(n, 2)``."""
    xs = np.arange(GRID, fp.width - 1e-9, GRID)
    ys = np.arange(GRID, fp.depth - 1e-9, GRID)
    pts = np.array([(x, y) for x in xs for y in ys])
    return pts[occ.is_free(pts)]


def largest_component(cells: np.ndarray, occ: OccupancyMap) -> np.ndarray:
    """Indices of the lattice cells in the largest 4-connected region the agent can move in."""
    index = {(round(x / GRID), round(y / GRID)): k for k, (x, y) in enumerate(cells)}
    seen = np.full(len(cells), -1)
    best: list[int] = []
    for start in range(len(cells)):
        if seen[start] >= 0:
            continue
        comp, queue = [], deque([start])
        seen[start] = start
        while queue:
            k = queue.popleft()
            comp.append(k)
            i, j = round(cells[k][0] / GRID), round(cells[k][1] / GRID)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = index.get((i + di, j + dj))
                if n is not None and seen[n] < 0 and can_move(occ, cells[k], cells[n]):
                    seen[n] = start
                    queue.append(n)
        if len(comp) > len(best):
            best = comp
    return np.array(sorted(best), dtype=int)

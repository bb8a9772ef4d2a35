"""The Home scripted solver's search: BFS on the lattice of reachable poses (point, heading).

:class:`PlanCache` holds a floor plan's per-pose data; :func:`distance_field` gives, for every
lattice pose, the number of actions to a pose that sees a task object, and :func:`pose_distance`
reads it for any pose. :meth:`~difvar.envs.home.env.HomeEnv.oracle_action` takes the action whose
next pose is closest, then toggles the object (or, for the pillow, is done).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from difvar.envs.home.layout import GRID, MOVE_OFFSETS, N_HEADINGS
from difvar.envs.home.navigation import OccupancyMap, can_move, move_target


@dataclass
class PlanCache:
    """Per-plan data: occupancy, lattice poses, what each pose sees, BFS distance fields."""

    occ: OccupancyMap
    cells: np.ndarray  # (n, 2) reachable lattice points
    index: dict[tuple[int, int], int]
    visible: dict[str, np.ndarray]  # obj -> (n, N_HEADINGS) bool
    fields: dict[str, np.ndarray] = field(default_factory=dict)  # obj -> (n, N_HEADINGS) int


def lattice_neighbours(cache: PlanCache, k: int, h: int) -> list[tuple[int, int]]:
    """The lattice poses one action from pose ``(k, h)`` (turns; moves along the axes)."""
    out = [(k, (h + 1) % N_HEADINGS), (k, (h - 1) % N_HEADINGS)]
    if h % 2 == 0:  # moves stay on the lattice only along the axes
        for a in MOVE_OFFSETS:
            target = move_target(cache.cells[k], h, a)
            nk = cache.index.get((round(target[0] / GRID), round(target[1] / GRID)))
            if nk is not None and can_move(cache.occ, cache.cells[k], target):
                out.append((nk, h))
    return out


def distance_field(cache: PlanCache, obj: str) -> np.ndarray:
    """BFS distance (actions) from every lattice pose to a pose that sees ``obj``,
    ``(n, N_HEADINGS)`` int64 (cached on ``cache``)."""
    if obj in cache.fields:
        return cache.fields[obj]
    n = len(cache.cells)
    dist = np.full((n, N_HEADINGS), np.iinfo(np.int32).max, dtype=np.int64)
    queue: deque[tuple[int, int]] = deque()
    for k, h in np.argwhere(cache.visible[obj]):
        dist[k, h] = 0
        queue.append((int(k), int(h)))
    while queue:
        k, h = queue.popleft()
        for nk, nh in lattice_neighbours(cache, k, h):
            if dist[nk, nh] > dist[k, h] + 1:
                dist[nk, nh] = dist[k, h] + 1
                queue.append((nk, nh))
    cache.fields[obj] = dist
    return dist


def pose_distance(
    cache: PlanCache, pos: np.ndarray, h: int, dist: np.ndarray, exact: bool
) -> float:
    """BFS distance of a pose: its lattice node's, plus 0.5 off the lattice (``exact``: inf
    when off the lattice)."""
    k = cache.index.get((round(pos[0] / GRID), round(pos[1] / GRID)))
    if k is None:
        return math.inf
    off_lattice = np.abs(cache.cells[k] - pos).max() > 1e-6
    if off_lattice and exact:
        return math.inf
    return float(dist[k, h]) + (0.5 if off_lattice else 0.0)

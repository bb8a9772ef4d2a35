"""The Home floor plans 201-230: living rooms generated from fixed seeds, and their analysis.

:func:`floor_plan` draws a room (size, arrangement, furniture styles, decorations, finishes) from
the plan's seed and keeps the first draw whose furniture fits and whose every task object can be
seen alone from a reachable pose; the analysis stores the reachable lattice points and which
poses see each task object on the :class:`~difvar.envs.home.layout.FloorPlan`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from difvar.envs.bullet import DirectClient
from difvar.envs.home.furniture import (
    PILLOW_COLORS,
    SHADES_OFF,
    TRAIN_STYLES,
    UNSEEN_STYLES,
    Piece,
    armchair,
    coffee_table,
    decoration,
    floor_lamp,
    side_table,
    sofa,
    table_top_decor,
    tv_unit,
)
from difvar.envs.home.layout import (
    ALL_PLANS,
    CAMERA_HEIGHT,
    HOME_SEED,
    MIN_REACHABLE_CELLS,
    N_HEADINGS,
    RUG_SIZE,
    TASK_OBJECTS,
    UNSEEN_PLANS,
    FloorPlan,
    Part,
    Rect,
    box_part,
    place_parts,
    rotate_quarters,
    shaded,
)
from difvar.envs.home.navigation import OccupancyMap, largest_component, lattice_cells
from difvar.envs.home.visibility import build_bodies, visibility_points, visible_batch

T = TypeVar("T")

FAILED_PLAN_TRIES = 50


class _Room:
    """Placement bookkeeping while a plan is generated."""

    def __init__(self, width: float, depth: float) -> None:
        self.width, self.depth = width, depth
        self.parts: list[Part] = []
        self.rects: list[Rect] = []

    def wall_frame(self, wall: int) -> tuple[tuple[float, float], int, float]:
        """(origin, quarter turns, wall length): world = origin + rot(quarter) @ (u, v)."""
        w, d = self.width, self.depth
        return [((0.0, 0.0), 0, w), ((w, 0.0), 1, d), ((w, d), 2, w), ((0.0, d), 3, d)][wall]

    def to_world(self, wall: int, u: float, v: float) -> tuple[float, float]:
        origin, quarter, _ = self.wall_frame(wall)
        du, dv = rotate_quarters(u, v, quarter)
        return origin[0] + du, origin[1] + dv

    def fits(self, rects: list[Rect], gap: float) -> bool:
        """Inside the room and at least ``gap`` away from every piece placed so far."""
        tol = 1e-9
        for r in rects:
            if r[0] < -tol or r[2] < -tol or r[1] > self.width + tol or r[3] > self.depth + tol:
                return False
            for o in self.rects:
                if (
                    r[0] < o[1] + gap
                    and o[0] < r[1] + gap
                    and r[2] < o[3] + gap
                    and o[2] < r[3] + gap
                ):
                    return False
        return True

    def add(
        self,
        piece: Piece,
        wall: int,
        u: float,
        v: float,
        gap: float = 0.05,
        facing: int | None = None,
        required: bool = True,
    ) -> list[Part]:
        """Put a piece with its back at distance ``v`` from ``wall``, centred at ``u`` along it.

        ``facing`` overrides the direction the front faces (a wall index whose inward normal it
        takes); by default it faces away from ``wall``. Returns the placed parts (none when an
        optional piece does not fit).
        """
        parts, _, _ = piece
        _, quarter, _ = self.wall_frame(wall if facing is None else facing)
        placed = place_parts(parts, self.to_world(wall, u, v), quarter)
        rects = [p.footprint() for p in placed if p.solid]
        if not self.fits(rects, gap):
            if required:
                raise _PlanRejected(f"cannot place a piece at wall {wall}, u={u:.2f}, v={v:.2f}")
            return []
        self.parts += placed
        self.rects += rects
        return placed

    def add_flat(self, parts: list[Part]) -> None:
        """Non-solid parts (rugs, paintings): no placement check."""
        self.parts += parts


class _PlanRejected(Exception):
    """A draw of a floor plan that does not fit; the generator draws again."""


def _pick(rng: np.random.Generator, seq: Sequence[T]) -> T:
    """One element of ``seq``, uniformly."""
    return seq[int(rng.integers(len(seq)))]


def _generate(plan: int, attempt: int) -> FloorPlan:
    rng = np.random.default_rng([HOME_SEED, plan, attempt])
    styles = UNSEEN_STYLES if plan in UNSEEN_PLANS else TRAIN_STYLES
    width = float(_pick(rng, (4.0, 4.5, 5.0)))
    depth = float(_pick(rng, (3.5, 4.0, 4.5)))
    room = _Room(width, depth)
    arrangement = _pick(rng, styles.arrangements)
    fabric = _pick(rng, styles.fabrics)
    wood = _pick(rng, styles.woods)
    sofa_style, tv_style = _pick(rng, styles.sofas), _pick(rng, styles.tvs)
    lamp_style, table_style = _pick(rng, styles.lamps), _pick(rng, styles.tables)
    n_pillows = int(rng.integers(2, 4))
    pillows = [PILLOW_COLORS[int(i)] for i in rng.choice(len(PILLOW_COLORS), n_pillows, False)]
    sofa_piece = sofa(sofa_style, fabric, pillows, shaded(wood, 0.7))
    lamp_piece = floor_lamp(lamp_style, _pick(rng, SHADES_OFF), (0.25, 0.25, 0.27, 1))
    # The TV goes on a long wall for "facing"/"floating", a short one for "offset"; any wall
    # for "corner".
    long_walls = (0, 2) if width >= depth else (1, 3)
    short_walls = (1, 3) if width >= depth else (0, 2)
    tv_wall = int(
        _pick(rng, {"offset": short_walls, "corner": (0, 1, 2, 3)}.get(arrangement, long_walls))
    )
    opposite = (tv_wall + 2) % 4
    _, _, tv_len = room.wall_frame(tv_wall)
    across = depth if tv_wall in (0, 2) else width  # distance from the TV wall to the opposite
    tv_piece = tv_unit(tv_style, wood)
    table_piece = coffee_table(table_style, shaded(wood, 1.1))
    if arrangement == "corner":
        # TV off-centre; the sofa along a side wall facing across the room (perpendicular to
        # the TV), the lamp in the corner beside the sofa, an armchair facing the TV.
        tv_u = tv_len * float(rng.uniform(0.35, 0.45))
        room.add(tv_piece, tv_wall, tv_u, 0.0)
        side = (tv_wall + 1) % 4 if rng.random() < 0.5 else (tv_wall + 3) % 4
        _, _, side_len = room.wall_frame(side)
        sofa_u = side_len * float(rng.uniform(0.45, 0.55))
        room.add(sofa_piece, side, sofa_u, 0.05)
        room.add(lamp_piece, side, sofa_u + sofa_piece[1] / 2 + 0.35, 0.05, gap=0.02)
        table = room.add(table_piece, side, sofa_u, 0.05 + sofa_piece[2] + 0.55)
        room.add(
            armchair("classic", _pick(rng, styles.fabrics)),
            opposite,
            float(rng.uniform(0.3, 0.7)) * room.wall_frame(opposite)[2],
            0.2,
            required=False,
        )
    else:
        tv_u = tv_len / 2 + float(rng.uniform(-0.4, 0.4))
        room.add(tv_piece, tv_wall, tv_u, 0.0)
        sofa_v = {"floating": min(2.3, across - sofa_piece[2] - 0.75)}.get(arrangement)
        if sofa_v is None or sofa_v < 1.9:
            sofa_v = across - sofa_piece[2] - 0.05
        # Sofa: faces the TV. Its u along the TV wall (offset arrangement: shifted aside).
        shift = (
            float(rng.uniform(-0.5, 0.5))
            if arrangement == "offset"
            else float(rng.uniform(-0.2, 0.2))
        )
        sofa_u = tv_u + shift
        # The sofa faces the TV: place it in the opposite wall's frame (u runs the other way).
        _, _, opp_len = room.wall_frame(opposite)
        ou = opp_len - sofa_u
        ov = across - (sofa_v + sofa_piece[2])
        room.add(sofa_piece, opposite, ou, ov)
        lamp_side = 1 if rng.random() < 0.5 else -1
        room.add(lamp_piece, opposite, ou + lamp_side * (sofa_piece[1] / 2 + 0.3), ov, gap=0.02)
        room.add(
            side_table(wood, table_top_decor(_pick(rng, styles.table_decor), 0.55, rng)),
            opposite,
            ou - lamp_side * (sofa_piece[1] / 2 + 0.33),
            ov,
            gap=0.02,
            required=False,
        )
        table_v = (tv_piece[2] + sofa_v) / 2 - table_piece[2] / 2
        table = room.add(table_piece, tv_wall, sofa_u, table_v)
        if rng.random() < 0.7:
            side = (tv_wall + 1) % 4 if rng.random() < 0.5 else (tv_wall + 3) % 4
            room.add(
                armchair(sofa_style, _pick(rng, styles.fabrics)),
                side,
                room.wall_frame(side)[2] / 2 + float(rng.uniform(-0.3, 0.3)),
                0.1,
                required=False,
            )
    # Decorations: corners and free walls, as many as fit.
    kinds = list(styles.decorations)
    for _ in range(int(rng.integers(3, 6))):
        kind = _pick(rng, kinds)
        piece = decoration(kind, rng)
        wall = int(rng.integers(4))
        length = room.wall_frame(wall)[2]
        u = float(
            rng.choice(
                [piece[1] / 2 + 0.05, length - piece[1] / 2 - 0.05, rng.uniform(0.5, length - 0.5)]
            )
        )
        room.add(piece, wall, u, 0.02, gap=0.05, required=False)
    # Rug under the coffee table, paintings on the walls (not solid).
    rects = np.array([p_.footprint() for p_ in table])
    x0, x1, y0, y1 = rects[:, 0].min(), rects[:, 1].max(), rects[:, 2].min(), rects[:, 3].max()
    rug = (RUG_SIZE[0], RUG_SIZE[1]) if x1 - x0 >= y1 - y0 else (RUG_SIZE[1], RUG_SIZE[0])
    rug_col = (0.3 + 0.5 * rng.random(), 0.3 + 0.4 * rng.random(), 0.3 + 0.4 * rng.random(), 1)
    room.add_flat(
        [Part("box", ((x0 + x1) / 2, (y0 + y1) / 2, 0.005), (*rug, 0.01), rug_col, solid=False)]
    )
    for _ in range(int(rng.integers(1, 4))):
        wall = int(rng.integers(4))
        length = room.wall_frame(wall)[2]
        u = float(rng.uniform(0.6, length - 0.6))
        col = (0.2 + 0.7 * rng.random(), 0.2 + 0.7 * rng.random(), 0.2 + 0.7 * rng.random(), 1)
        frame = [box_part(0.0, 0.015, 1.35, 0.8, 0.03, 0.55, col, solid=False)]
        room.add_flat(place_parts(frame, room.to_world(wall, u, 0.0), room.wall_frame(wall)[1]))
    fp = FloorPlan(
        plan=plan,
        width=width,
        depth=depth,
        floor_rgba=_pick(rng, styles.floors),
        wall_rgba=_pick(rng, styles.walls),
        ceiling_rgba=(0.95, 0.95, 0.95, 1.0),
        parts=room.parts,
        arrangement=arrangement,
        styles={"sofa": sofa_style, "tv": tv_style, "lamp": lamp_style, "table": table_style},
    )
    return fp


@functools.lru_cache(maxsize=64)
def floor_plan(plan: int) -> FloorPlan:
    """The living room of floor plan ``plan`` (201-230), generated from its fixed seed.

    Draws are repeated (deterministically) until the furniture fits and every task object can be
    seen from a reachable pose.
    """
    if plan not in ALL_PLANS:
        raise ValueError(f"floor plan must be in {ALL_PLANS[0]}..{ALL_PLANS[-1]}, got {plan}")
    for attempt in range(FAILED_PLAN_TRIES):
        try:
            fp = _generate(plan, attempt)
        except _PlanRejected:
            continue
        if _analyse(fp):
            return fp
    raise RuntimeError(f"floor plan {plan}: no valid room in {FAILED_PLAN_TRIES} draws")


def _analyse(fp: FloorPlan) -> bool:
    """Fill ``fp.cells`` / ``fp.visible``; False when the plan is unusable: too little room,
    or some task object cannot be seen alone (and some pose sees none) from a reachable pose."""
    occ = OccupancyMap(fp)
    cells = lattice_cells(fp, occ)
    comp = largest_component(cells, occ)
    if len(comp) < MIN_REACHABLE_CELLS:
        return False
    cells = cells[comp]
    n = len(cells)
    eyes = np.repeat(np.c_[cells, np.full(n, CAMERA_HEIGHT)], N_HEADINGS, 0)
    heads = np.tile(np.arange(N_HEADINGS), n)
    client = DirectClient()
    try:
        _, owners = build_bodies(client, fp)
        pts = visibility_points(fp)
        visible = {
            o: visible_batch(client, eyes, heads, pts[o], np.array(sorted(owners[o]))).reshape(
                n, N_HEADINGS
            )
            for o in TASK_OBJECTS
        }
    finally:
        client.disconnect()
    count = sum(v.astype(int) for v in visible.values())
    if not (count == 0).any() or not all((v & (count == 1)).any() for v in visible.values()):
        return False
    fp.cells, fp.visible = cells, visible
    return True

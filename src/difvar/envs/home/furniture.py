"""The Home world's furniture and decorations, and the style sets the floor plans draw from.

Each builder returns a piece ``(parts, width, depth)`` in its local frame: the back edge on
``y = 0``, the front facing ``+y``, centred on ``x = 0`` (metres). :data:`TRAIN_STYLES` (the
original plans) and :data:`UNSEEN_STYLES` (the unseen plans) share no arrangement, decoration,
furniture style or finish.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from difvar.envs.home.layout import (
    RGBA,
    SCREEN_OFF_RGBA,
    Part,
    box_part,
    cyl_part,
    shaded,
    sphere_part,
)

# Each builder returns (parts, width, depth): the piece's back edge lies on y = 0, its front
# faces +y, it is centred on x = 0.
Piece = tuple[list[Part], float, float]

FABRICS_TRAIN: tuple[RGBA, ...] = (
    (0.45, 0.30, 0.25, 1),
    (0.35, 0.40, 0.50, 1),
    (0.55, 0.55, 0.52, 1),
    (0.30, 0.42, 0.35, 1),
    (0.60, 0.48, 0.35, 1),
)
FABRICS_UNSEEN: tuple[RGBA, ...] = ((0.62, 0.18, 0.22, 1), (0.85, 0.80, 0.62, 1))
WOODS_TRAIN: tuple[RGBA, ...] = (
    (0.55, 0.38, 0.22, 1),
    (0.70, 0.55, 0.38, 1),
    (0.30, 0.22, 0.15, 1),
)
WOODS_UNSEEN: tuple[RGBA, ...] = ((0.92, 0.92, 0.94, 1), (0.18, 0.18, 0.20, 1))
PILLOW_COLORS: tuple[RGBA, ...] = (
    (0.90, 0.75, 0.20, 1),
    (0.85, 0.35, 0.30, 1),
    (0.30, 0.60, 0.85, 1),
    (0.95, 0.95, 0.90, 1),
    (0.55, 0.80, 0.40, 1),
)
SHADES_OFF: tuple[RGBA, ...] = ((0.80, 0.76, 0.66, 1), (0.70, 0.70, 0.72, 1), (0.62, 0.55, 0.46, 1))


def sofa(style: str, fabric: RGBA, pillow_colors: list[RGBA], wood: RGBA) -> Piece:
    """A sofa (seat, back, arms by style) with 2-3 pillows leaning on the back."""
    w, d = (2.0, 0.9) if style != "loveseat" else (1.5, 0.85)
    seat_h = 0.42
    back_h, arm_h, arm_w = {
        "classic": (0.85, 0.62, 0.18),
        "modern": (0.72, 0.52, 0.12),
        "bench": (0.70, 0.0, 0.0),
        "chesterfield": (0.80, 0.80, 0.22),
        "loveseat": (0.82, 0.60, 0.16),
    }[style]
    parts = [
        box_part(0, d / 2 + 0.05, 0.1, w - 2 * arm_w, d - 0.1, seat_h - 0.1, fabric),
        box_part(0, 0.11, 0.1, w, 0.22, back_h - 0.1, shaded(fabric, 0.85)),
    ]
    legs = 0.1
    parts.append(box_part(0, d / 2, 0.0, w - 0.1, d - 0.1, legs, wood))
    if arm_w:
        for sx in (-1, 1):
            parts.append(
                box_part(
                    sx * (w / 2 - arm_w / 2), d / 2, 0.1, arm_w, d, arm_h - 0.1, shaded(fabric, 0.9)
                )
            )
    n = len(pillow_colors)
    inner = w - 2 * arm_w
    for k, col in enumerate(pillow_colors):
        x = (k - (n - 1) / 2) * inner / (n + 0.3)
        parts.append(box_part(x, 0.30, seat_h, 0.40, 0.14, 0.38, col, obj="pillow", role="pillow"))
    return parts, w, d


def tv_unit(style: str, wood: RGBA) -> Piece:
    """A TV on a unit: a low cabinet, a stand with legs, or wall-mounted above a console."""
    w, d = 1.3, 0.42
    parts: list[Part] = []
    if style == "cabinet":
        parts.append(box_part(0, d / 2, 0.0, w, d, 0.5, wood))
        screen_z0 = 0.55
        parts.append(box_part(0, 0.2, 0.5, 0.3, 0.15, 0.05, (0.1, 0.1, 0.1, 1)))
    elif style == "legs":
        parts.append(box_part(0, d / 2, 0.45, w, d, 0.06, wood))
        for sx in (-1, 1):
            for sy in (0.05, d - 0.05):
                parts.append(box_part(sx * (w / 2 - 0.05), sy, 0.0, 0.05, 0.05, 0.45, wood))
        screen_z0 = 0.56
        parts.append(box_part(0, 0.2, 0.51, 0.3, 0.15, 0.05, (0.1, 0.1, 0.1, 1)))
    else:  # "mounted": TV on the wall above a long low console
        parts.append(box_part(0, d / 2, 0.0, w + 0.3, d, 0.35, wood))
        screen_z0 = 0.85
    tv_w, tv_h = 1.1, 0.64
    parts.append(box_part(0, 0.18, screen_z0, tv_w, 0.06, tv_h, (0.08, 0.08, 0.09, 1), obj="tv"))
    parts.append(
        box_part(
            0,
            0.215,
            screen_z0 + 0.04,
            tv_w - 0.08,
            0.012,
            tv_h - 0.08,
            SCREEN_OFF_RGBA,
            obj="tv",
            role="screen",
        )
    )
    return parts, w if style != "mounted" else w + 0.3, d


def floor_lamp(style: str, shade_off: RGBA, metal: RGBA) -> Piece:
    """A floor lamp: base, pole and a shade (drum, tall drum or globe by style)."""
    parts = [
        cyl_part(0, 0.2, 0.0, 0.17, 0.04, metal),
        cyl_part(0, 0.2, 0.04, 0.02, 1.32, metal),
    ]
    if style == "drum":
        parts.append(cyl_part(0, 0.2, 1.30, 0.22, 0.30, shade_off, obj="lamp", role="shade"))
    elif style == "tall":
        parts.append(cyl_part(0, 0.2, 1.25, 0.16, 0.42, shade_off, obj="lamp", role="shade"))
    else:  # "globe"
        parts.append(sphere_part(0, 0.2, 1.50, 0.21, shade_off, obj="lamp", role="shade"))
    return parts, 0.4, 0.4


def coffee_table(style: str, wood: RGBA) -> Piece:
    if style == "round":
        return (
            [cyl_part(0, 0.4, 0.0, 0.06, 0.38, wood), cyl_part(0, 0.4, 0.38, 0.42, 0.04, wood)],
            0.84,
            0.8,
        )
    if style == "block":
        return [box_part(0, 0.3, 0.0, 1.0, 0.6, 0.40, wood)], 1.0, 0.6
    parts = [box_part(0, 0.3, 0.38, 1.1, 0.6, 0.05, wood)]
    for sx in (-1, 1):
        for sy in (0.06, 0.54):
            parts.append(box_part(sx * 0.5, sy, 0.0, 0.05, 0.05, 0.38, shaded(wood, 0.8)))
    return parts, 1.1, 0.6


def side_table(wood: RGBA, top: list[Part]) -> Piece:
    return [box_part(0, 0.23, 0.0, 0.46, 0.46, 0.55, wood), *top], 0.46, 0.46


def armchair(style: str, fabric: RGBA) -> Piece:
    w, d = 0.85, 0.85
    arm = 0.14 if style != "bench" else 0.0
    parts = [
        box_part(0, d / 2 + 0.05, 0.0, w - 2 * arm, d - 0.1, 0.42, fabric),
        box_part(0, 0.1, 0.0, w, 0.2, 0.85, shaded(fabric, 0.85)),
    ]
    if arm:
        for sx in (-1, 1):
            parts.append(
                box_part(sx * (w / 2 - arm / 2), d / 2, 0.0, arm, d, 0.6, shaded(fabric, 0.9))
            )
    return parts, w, d


def decoration(kind: str, rng: np.random.Generator) -> Piece:
    """Floor-standing decorations (training kinds, then the unseen-only kinds)."""
    if kind == "plant":
        pot = (0.55, 0.30, 0.20, 1)
        leaf = (0.20, 0.50 + 0.2 * rng.random(), 0.20, 1)
        return (
            [cyl_part(0, 0.2, 0.0, 0.16, 0.32, pot), sphere_part(0, 0.2, 0.62, 0.30, leaf)],
            0.45,
            0.45,
        )
    if kind == "bookshelf":
        wood = WOODS_TRAIN[int(rng.integers(len(WOODS_TRAIN)))]
        parts = [box_part(0, 0.17, 0.0, 0.9, 0.34, 1.7, wood)]
        for k in range(3):
            col = (0.3 + 0.6 * rng.random(), 0.2 + 0.5 * rng.random(), 0.2 + 0.5 * rng.random(), 1)
            parts.append(box_part(0, 0.345, 0.35 + 0.45 * k, 0.8, 0.01, 0.28, col, solid=False))
        return parts, 0.9, 0.36
    if kind == "tall_plant":
        return (
            [
                cyl_part(0, 0.2, 0.0, 0.14, 0.4, (0.2, 0.2, 0.22, 1)),
                cyl_part(0, 0.2, 0.4, 0.03, 0.7, (0.35, 0.25, 0.15, 1)),
                sphere_part(0, 0.2, 1.25, 0.28, (0.15, 0.45, 0.18, 1)),
            ],
            0.4,
            0.4,
        )
    # Unseen-only kinds.
    if kind == "floor_clock":
        return (
            [
                box_part(0, 0.15, 0.0, 0.45, 0.3, 1.9, (0.35, 0.20, 0.12, 1)),
                cyl_part(0, 0.31, 1.45, 0.16, 0.02, (0.95, 0.92, 0.80, 1)),
            ],
            0.45,
            0.32,
        )
    if kind == "aquarium":
        return (
            [
                box_part(0, 0.22, 0.0, 1.0, 0.44, 0.7, (0.15, 0.15, 0.15, 1)),
                box_part(0, 0.22, 0.7, 0.96, 0.40, 0.5, (0.25, 0.55, 0.85, 1)),
            ],
            1.0,
            0.44,
        )
    if kind == "sculpture":
        return (
            [
                box_part(0, 0.2, 0.0, 0.35, 0.35, 0.9, (0.9, 0.9, 0.9, 1)),
                sphere_part(0, 0.2, 1.05, 0.15, (0.8, 0.5, 0.1, 1)),
                sphere_part(0, 0.2, 1.28, 0.09, (0.2, 0.3, 0.8, 1)),
            ],
            0.4,
            0.4,
        )
    if kind == "cactus":
        col = (0.25, 0.55, 0.30, 1)
        return (
            [
                cyl_part(0, 0.2, 0.0, 0.15, 0.25, (0.85, 0.45, 0.25, 1)),
                cyl_part(0, 0.2, 0.25, 0.08, 1.1, col),
                cyl_part(0.12, 0.2, 0.65, 0.04, 0.35, col),
            ],
            0.4,
            0.4,
        )
    raise ValueError(f"unknown decoration kind {kind!r}")


def table_top_decor(kind: str, z: float, rng: np.random.Generator) -> list[Part]:
    """Small things on a table top at height ``z`` (local frame, centred on the piece)."""
    if kind == "vase":
        return [cyl_part(0.0, 0.23, z, 0.07, 0.28, (0.2 + 0.7 * rng.random(), 0.3, 0.6, 1))]
    if kind == "books":
        return [
            box_part(0.0, 0.23, z, 0.25, 0.18, 0.08, (0.6, 0.15, 0.15, 1)),
            box_part(0.0, 0.23, z + 0.08, 0.22, 0.16, 0.06, (0.15, 0.3, 0.6, 1)),
        ]
    if kind == "bowl":  # unseen-only
        return [sphere_part(0.0, 0.23, z + 0.05, 0.11, (0.9, 0.6, 0.1, 1))]
    if kind == "candles":  # unseen-only
        return [
            cyl_part(dx, 0.23, z, 0.025, 0.2 + 0.05 * k, (0.95, 0.95, 0.85, 1))
            for k, dx in enumerate((-0.08, 0.0, 0.08))
        ]
    raise ValueError(f"unknown table decoration {kind!r}")


@dataclass(frozen=True)
class StyleSet:
    """The furniture styles, decorations, finishes and arrangements a set of plans draws from."""

    sofas: tuple[str, ...]
    tvs: tuple[str, ...]
    lamps: tuple[str, ...]
    tables: tuple[str, ...]
    decorations: tuple[str, ...]
    table_decor: tuple[str, ...]
    fabrics: tuple[RGBA, ...]
    woods: tuple[RGBA, ...]
    floors: tuple[RGBA, ...]
    walls: tuple[RGBA, ...]
    arrangements: tuple[str, ...]


TRAIN_STYLES = StyleSet(
    sofas=("classic", "modern", "bench"),
    tvs=("cabinet", "legs"),
    lamps=("drum", "tall"),
    tables=("legs", "block"),
    decorations=("plant", "bookshelf", "tall_plant"),
    table_decor=("vase", "books"),
    fabrics=FABRICS_TRAIN,
    woods=WOODS_TRAIN,
    floors=(
        (0.62, 0.48, 0.34, 1),
        (0.50, 0.40, 0.30, 1),
        (0.70, 0.66, 0.60, 1),
        (0.45, 0.45, 0.47, 1),
    ),
    walls=(
        (0.90, 0.88, 0.82, 1),
        (0.80, 0.85, 0.88, 1),
        (0.88, 0.82, 0.75, 1),
        (0.82, 0.86, 0.78, 1),
    ),
    arrangements=("facing", "floating", "offset"),
)
UNSEEN_STYLES = StyleSet(
    sofas=("chesterfield", "loveseat"),
    tvs=("mounted",),
    lamps=("globe",),
    tables=("round",),
    decorations=("floor_clock", "aquarium", "sculpture", "cactus"),
    table_decor=("bowl", "candles"),
    fabrics=FABRICS_UNSEEN,
    woods=WOODS_UNSEEN,
    floors=((0.25, 0.22, 0.20, 1), (0.78, 0.74, 0.62, 1)),
    walls=((0.55, 0.65, 0.75, 1), (0.75, 0.60, 0.58, 1)),
    arrangements=("corner",),
)

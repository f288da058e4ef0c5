"""Furniture kinds built from boxes and cylinders, with real-world sizes.

Every piece is made in a local frame: its front faces +x, it is centred on the origin in x/y and
stands on z = 0. Sizes follow common retail ranges (seat heights 0.40-0.65 m, table heights
0.72-0.76 m, mattress tops 0.45-0.60 m) so poses trained on them transfer to real rooms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh

from core.scene import labels as L

Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # centre, extents


@dataclass(frozen=True)
class Furniture:
    kind: str
    label: int
    depth: float  # along local x (front to back)
    width: float  # along local y
    height: float
    shapes: tuple[trimesh.Trimesh, ...]  # closed solids in the local frame
    seat_height: float | None = None


def _box(center, extents) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents).apply_translation(center)


def _cylinder(center, radius, height) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, height=height, sections=24).apply_translation(center)


def _legs(d: float, w: float, h: float, t: float) -> list[trimesh.Trimesh]:
    """Four square legs of side t under a d x w top whose underside is at height h."""
    xs, ys = (d / 2 - t / 2, -d / 2 + t / 2), (w / 2 - t / 2, -w / 2 + t / 2)
    return [_box((x, y, h / 2), (t, t, h)) for x in xs for y in ys]


def chair(rng: np.random.Generator) -> Furniture:
    d, w = rng.uniform(0.42, 0.50), rng.uniform(0.42, 0.50)
    seat, th = rng.uniform(0.43, 0.48), 0.05
    back_h = rng.uniform(0.35, 0.45)
    shapes = _legs(d, w, seat - th, 0.04) + [
        _box((0, 0, seat - th / 2), (d, w, th)),
        _box((-d / 2 + 0.025, 0, seat + back_h / 2), (0.05, w, back_h)),
    ]
    return Furniture("chair", L.CHAIR, d, w, seat + back_h, tuple(shapes), seat)


def armchair(rng: np.random.Generator) -> Furniture:
    d, w = rng.uniform(0.78, 0.92), rng.uniform(0.78, 0.95)
    seat, arm_w, back_t = rng.uniform(0.40, 0.45), rng.uniform(0.12, 0.16), rng.uniform(0.15, 0.20)
    top = rng.uniform(0.85, 1.0)
    arm_h = seat + rng.uniform(0.18, 0.24)
    shapes = [
        _box((back_t / 2, 0, seat / 2), (d - back_t, w - 2 * arm_w, seat)),
        _box((-d / 2 + back_t / 2, 0, top / 2), (back_t, w, top)),
    ] + [_box((back_t / 2, s * (w - arm_w) / 2, arm_h / 2), (d - back_t, arm_w, arm_h)) for s in (-1, 1)]
    return Furniture("armchair", L.CHAIR, d, w, top, tuple(shapes), seat)


def stool(rng: np.random.Generator) -> Furniture:
    r, seat = rng.uniform(0.17, 0.21), rng.uniform(0.42, 0.65)
    th = 0.05
    shapes = [
        _cylinder((0, 0, seat - th / 2), r, th),
        _cylinder((0, 0, (seat - th) / 2), 0.03, seat - th),
        _cylinder((0, 0, 0.01), r * 0.9, 0.02),
    ]
    return Furniture("stool", L.STOOL, 2 * r, 2 * r, seat, tuple(shapes), seat)


def sofa(rng: np.random.Generator) -> Furniture:
    d, w = rng.uniform(0.85, 0.98), rng.uniform(1.6, 2.3)
    seat, arm_w, back_t = rng.uniform(0.40, 0.45), rng.uniform(0.15, 0.22), rng.uniform(0.16, 0.22)
    top, arm_h = rng.uniform(0.78, 0.92), seat + rng.uniform(0.15, 0.22)
    shapes = [
        _box((back_t / 2, 0, seat / 2), (d - back_t, w - 2 * arm_w, seat)),
        _box((-d / 2 + back_t / 2, 0, top / 2), (back_t, w, top)),
    ] + [_box((back_t / 2, s * (w - arm_w) / 2, arm_h / 2), (d - back_t, arm_w, arm_h)) for s in (-1, 1)]
    return Furniture("sofa", L.SOFA, d, w, top, tuple(shapes), seat)


def bed(rng: np.random.Generator) -> Furniture:
    # Front is the foot end: the headboard stands against a wall.
    d, w = rng.uniform(1.95, 2.1), float(rng.choice([0.9, 1.4, 1.6, 1.8]))
    top, head_t, head_h = rng.uniform(0.45, 0.60), 0.06, rng.uniform(0.9, 1.15)
    shapes = [
        _box((head_t / 2, 0, top / 2), (d - head_t, w, top)),
        _box((-d / 2 + head_t / 2, 0, head_h / 2), (head_t, w, head_h)),
    ]
    return Furniture("bed", L.BED, d, w, head_h, tuple(shapes), top)


def _table_like(kind: str, d: float, w: float, h: float) -> Furniture:
    th = 0.04
    shapes = _legs(d, w, h - th, 0.05) + [_box((0, 0, h - th / 2), (d, w, th))]
    return Furniture(kind, L.TABLE, d, w, h, tuple(shapes))


def table(rng: np.random.Generator) -> Furniture:
    return _table_like("table", rng.uniform(0.75, 1.0), rng.uniform(0.8, 1.6), rng.uniform(0.72, 0.76))


def coffee_table(rng: np.random.Generator) -> Furniture:
    return _table_like("coffee_table", rng.uniform(0.5, 0.65), rng.uniform(0.9, 1.2), rng.uniform(0.40, 0.46))


def desk(rng: np.random.Generator) -> Furniture:
    d, w, h = rng.uniform(0.6, 0.75), rng.uniform(1.1, 1.6), rng.uniform(0.72, 0.76)
    th, side = 0.03, 0.04
    shapes = [_box((0, 0, h - th / 2), (d, w, th))] + [
        _box((0, s * (w - side) / 2, (h - th) / 2), (d, side, h - th)) for s in (-1, 1)
    ]
    return Furniture("desk", L.TABLE, d, w, h, tuple(shapes))


def cabinet(rng: np.random.Generator) -> Furniture:
    size = rng.choice(["nightstand", "low", "wardrobe"])
    d, w, h = {
        "nightstand": (rng.uniform(0.38, 0.45), rng.uniform(0.4, 0.55), rng.uniform(0.5, 0.62)),
        "low": (rng.uniform(0.4, 0.5), rng.uniform(0.9, 1.6), rng.uniform(0.45, 0.8)),
        "wardrobe": (rng.uniform(0.55, 0.62), rng.uniform(0.9, 1.6), rng.uniform(1.8, 2.1)),
    }[str(size)]
    return Furniture("cabinet", L.CABINET, d, w, h, (_box((0, 0, h / 2), (d, w, h)),))


def nightstand(rng: np.random.Generator) -> Furniture:
    d, w, h = rng.uniform(0.38, 0.45), rng.uniform(0.4, 0.5), rng.uniform(0.5, 0.62)
    return Furniture("nightstand", L.CABINET, d, w, h, (_box((0, 0, h / 2), (d, w, h)),))


def shelf(rng: np.random.Generator) -> Furniture:
    d, w, h = rng.uniform(0.3, 0.4), rng.uniform(0.8, 1.2), rng.uniform(1.6, 2.0)
    side, board = 0.03, 0.025
    n = int(rng.integers(4, 6))
    shapes = [_box((-d / 2 + 0.01, 0, h / 2), (0.02, w - 2 * side, h))]
    shapes += [_box((0, s * (w - side) / 2, h / 2), (d, side, h)) for s in (-1, 1)]
    shapes += [_box((0.01, 0, board / 2 + i * (h - board) / (n - 1)), (d - 0.02, w - 2 * side, board)) for i in range(n)]
    return Furniture("shelf", L.SHELVING, d, w, h, tuple(shapes))


KINDS: dict[str, Callable[[np.random.Generator], Furniture]] = {
    f.__name__: f
    for f in (chair, armchair, stool, sofa, bed, table, coffee_table, desk, cabinet, nightstand, shelf)
}

"""Procedural rooms: walls with doorways and furniture placed without overlaps, every vertex labelled.

The generator stands in for PROX's scanned rooms (licence-walled). It is deterministic per seed, and
the seed ranges below split it: models train on TRAIN_SEEDS, tables are reported on TEST_SEEDS, and
the built-in showcase scenes use neither.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from core.scene import furniture as F
from core.scene import labels as L
from core.scene.scene import Door, Scene, SceneObject
from core.scene.solid import union_parts

TRAIN_SEEDS = range(0, 100_000)
TEST_SEEDS = range(100_000, 101_000)
SHOWCASE_SEEDS = range(900_000, 901_000)

ROOM_TYPES = ("bedroom", "living_room", "office", "studio", "apartment")

WALL_T = 0.1  # wall thickness; walls stand outside the clear floor area
FLOOR_T = 0.05
DOOR_W, DOOR_H = 1.0, 2.05  # opening in the wall; the jambs leave 0.9 m clear
ACCESS = 0.65  # free depth kept in front of a piece so a person can use it
DOOR_ZONE = 1.1  # free depth kept inside each doorway


@dataclass
class Rect:
    """Axis-aligned rectangle on the floor, min/max corners."""

    x0: float
    y0: float
    x1: float
    y1: float

    def overlaps(self, o: "Rect", gap: float = 0.0) -> bool:
        return self.x0 < o.x1 + gap and o.x0 < self.x1 + gap and self.y0 < o.y1 + gap and o.y0 < self.y1 + gap

    def inside(self, o: "Rect") -> bool:
        return self.x0 >= o.x0 - 1e-9 and self.y0 >= o.y0 - 1e-9 and self.x1 <= o.x1 + 1e-9 and self.y1 <= o.y1 + 1e-9


@dataclass(frozen=True)
class Wall:
    """A straight wall along one footprint edge, given by its interior edge and inward normal."""

    a: np.ndarray
    b: np.ndarray
    normal: np.ndarray


@dataclass
class Layout:
    """Everything decided before any mesh is built."""

    room_type: str
    floor: list[Rect]  # union of rectangles = the clear floor area
    walls: list[Wall]
    height: float
    doors: list[tuple[int, float]] = field(default_factory=list)  # (wall index, offset of centre along it)
    placed: list[tuple[str, F.Furniture, np.ndarray, float]] = field(default_factory=list)  # name, piece, xy, yaw
    footprints: list[Rect] = field(default_factory=list)
    keepouts: list[tuple[str, Rect]] = field(default_factory=list)  # (owner, zone kept free)


def _footprint(room_type: str, rng: np.random.Generator, size: tuple[float, float] | None) -> list[Rect]:
    w_rng, d_rng = {
        "bedroom": ((3.4, 5.0), (3.2, 4.5)),
        "living_room": ((4.5, 6.5), (3.8, 5.5)),
        "office": ((3.8, 6.0), (3.4, 5.0)),
        "studio": ((5.0, 7.0), (4.2, 6.0)),
        "apartment": ((6.5, 8.5), (5.5, 7.0)),
    }[room_type]
    w, d = size or (rng.uniform(*w_rng), rng.uniform(*d_rng))
    if room_type != "apartment":
        return [Rect(0, 0, w, d)]
    # L shape: a full-depth wing on the left plus a shallower wing on the right.
    split, d2 = w * rng.uniform(0.45, 0.6), d * rng.uniform(0.5, 0.65)
    return [Rect(0, 0, split, d), Rect(split, 0, w, d2)]


def _outline(rects: list[Rect]) -> list[Wall]:
    """Walls of a rectangle or an L (two rectangles sharing the y = 0 edge), counter-clockwise."""
    if len(rects) == 1:
        r = rects[0]
        pts = [(r.x0, r.y0), (r.x1, r.y0), (r.x1, r.y1), (r.x0, r.y1)]
    else:
        a, b = rects
        pts = [(a.x0, a.y0), (b.x1, b.y0), (b.x1, b.y1), (a.x1, b.y1), (a.x1, a.y1), (a.x0, a.y1)]
    walls = []
    for p, q in zip(pts, pts[1:] + pts[:1]):
        p, q = np.array(p, float), np.array(q, float)
        t = (q - p) / np.linalg.norm(q - p)
        walls.append(Wall(p, q, np.array([-t[1], t[0]])))  # left of a CCW edge is inside
    return walls


def _length(w: Wall) -> float:
    return float(np.linalg.norm(w.b - w.a))


def _along(w: Wall) -> np.ndarray:
    return (w.b - w.a) / _length(w)


def _rect_of(center: np.ndarray, yaw: float, depth: float, width: float) -> Rect:
    """Footprint of a piece at `center` turned by a multiple of 90 degrees."""
    ex, ey = (depth, width) if round(np.cos(yaw)) != 0 else (width, depth)
    return Rect(center[0] - ex / 2, center[1] - ey / 2, center[0] + ex / 2, center[1] + ey / 2)


def _front_zone(center: np.ndarray, yaw: float, depth: float, width: float, reach: float) -> Rect:
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    return _rect_of(center + fwd * (depth + reach) / 2, yaw, reach, width)


def _yaw_of(v: np.ndarray) -> float:
    return float(np.arctan2(v[1], v[0]))


def _fits(lay: Layout, fp: Rect, keep: list[Rect], host: str | None = None) -> bool:
    """Inside the floor, clear of other pieces and of every kept zone but the host's own."""
    if not any(fp.inside(r) for r in lay.floor):
        return False
    zones = [k for owner, k in lay.keepouts if owner != host]
    if any(fp.overlaps(o, gap=0.02) for o in lay.footprints) or any(fp.overlaps(k) for k in zones):
        return False
    for k in keep:
        if not any(k.inside(r) for r in lay.floor) or any(k.overlaps(o) for o in lay.footprints):
            return False
    return True


def _commit(lay: Layout, piece: F.Furniture, xy: np.ndarray, yaw: float, keep: list[Rect]) -> str:
    n = sum(1 for name, *_ in lay.placed if name.startswith(piece.kind + "_"))
    name = f"{piece.kind}_{n + 1:02d}"
    lay.placed.append((name, piece, xy, yaw))
    lay.footprints.append(_rect_of(xy, yaw, piece.depth, piece.width))
    lay.keepouts.extend((name, k) for k in keep)
    return name


def _against_wall(lay: Layout, piece: F.Furniture, rng: np.random.Generator, tries: int = 60) -> tuple | None:
    """Back to a wall, front into the room; returns (xy, yaw) or None if nothing fits."""
    lengths = np.array([_length(w) for w in lay.walls])
    for _ in range(tries):
        w = lay.walls[rng.choice(len(lay.walls), p=lengths / lengths.sum())]
        if _length(w) < piece.width + 0.1:
            continue
        s = rng.uniform(piece.width / 2 + 0.02, _length(w) - piece.width / 2 - 0.02)
        xy = w.a + _along(w) * s + w.normal * (piece.depth / 2 + 0.01)
        yaw = _yaw_of(w.normal)
        keep = [_front_zone(xy, yaw, piece.depth, piece.width, ACCESS)]
        if piece.kind == "bed":  # a bed is used from its long sides
            side = np.array([-np.sin(yaw), np.cos(yaw)])
            keep = [_rect_of(xy + sg * side * (piece.width + ACCESS) / 2, yaw, piece.depth * 0.6, ACCESS)
                    for sg in (-1, 1)]
            keep = [k for k in keep if any(k.inside(r) for r in lay.floor)][:1] or keep
        if _fits(lay, _rect_of(xy, yaw, piece.depth, piece.width), keep):
            return xy, yaw, keep
    return None


def _place_wall(lay: Layout, kind: str, rng: np.random.Generator) -> str | None:
    piece = F.KINDS[kind](rng)
    spot = _against_wall(lay, piece, rng)
    return None if spot is None else _commit(lay, piece, *spot)


def _beside(lay: Layout, anchor: str, kind: str, rng: np.random.Generator) -> str | None:
    """A nightstand or side piece next to an already placed piece, against the same wall."""
    _, host, xy, yaw = next(p for p in lay.placed if p[0] == anchor)
    piece = F.KINDS[kind](rng)
    side = np.array([-np.sin(yaw), np.cos(yaw)])
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    back = xy - fwd * host.depth / 2
    for sg in rng.permutation([-1, 1]):
        pxy = back + fwd * (piece.depth / 2) + side * sg * (host.width / 2 + piece.width / 2 + 0.05)
        keep = [_front_zone(pxy, yaw, piece.depth, piece.width, 0.4)]
        if _fits(lay, _rect_of(pxy, yaw, piece.depth, piece.width), keep):
            return _commit(lay, piece, pxy, yaw, keep)
    return None


def _facing(lay: Layout, host_name: str, kind: str, rng: np.random.Generator, gap: float) -> str | None:
    """A piece in front of the host, facing it (a coffee table before a sofa, a chair at a desk)."""
    _, host, xy, yaw = next(p for p in lay.placed if p[0] == host_name)
    piece = F.KINDS[kind](rng)
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    pxy = xy + fwd * (host.depth / 2 + gap + piece.depth / 2)
    pyaw = yaw + np.pi if kind in ("chair", "armchair", "stool") else yaw
    keep = [_front_zone(pxy, pyaw + np.pi, piece.depth, piece.width, 0.5)] if pyaw != yaw else []
    fp = _rect_of(pxy, pyaw, piece.depth, piece.width)
    # A chair at a desk (a table before a sofa) stands in the host's access zone: that zone exists for it.
    return _commit(lay, piece, pxy, pyaw, keep) if _fits(lay, fp, keep, host=host_name) else None


def _free_table(lay: Layout, rng: np.random.Generator, chairs: int) -> None:
    """A dining table away from the walls with chairs on its long sides, each pulled out a little."""
    for _ in range(60):
        piece = F.table(rng)
        r = lay.floor[rng.integers(len(lay.floor))]
        margin = 0.5 + 0.08  # chair depth and its gap; `_fits` checks the chairs' pull-out room
        yaw = float(rng.choice([0.0, np.pi / 2]))
        ext = _rect_of(np.zeros(2), yaw, piece.depth, piece.width)
        if r.x1 - r.x0 < ext.x1 - ext.x0 + 2 * margin or r.y1 - r.y0 < ext.y1 - ext.y0 + 2 * margin:
            continue
        xy = np.array([rng.uniform(r.x0 + margin - ext.x0, r.x1 - margin - ext.x1),
                       rng.uniform(r.y0 + margin - ext.y0, r.y1 - margin - ext.y1)])
        fp = _rect_of(xy, yaw, piece.depth, piece.width)
        seats = [F.chair(rng) for _ in range(chairs)]
        fwd = np.array([np.cos(yaw), np.sin(yaw)])
        side = np.array([-np.sin(yaw), np.cos(yaw)])
        spots = []
        for i, c in enumerate(seats):
            sg = 1 if i % 2 == 0 else -1
            along = (0.0 if chairs <= 2 else (-0.25 if i < 2 else 0.25) * piece.width)
            cxy = xy + fwd * sg * (piece.depth / 2 + 0.08 + c.depth / 2) + side * along
            spots.append((c, cxy, _yaw_of(-fwd * sg)))
        foot = [fp] + [_rect_of(p, y, c.depth, c.width) for c, p, y in spots]
        keep = [_front_zone(p, y + np.pi, c.depth, c.width, 0.45) for c, p, y in spots]
        if all(_fits(lay, f, []) for f in foot) and not any(
            a.overlaps(b, gap=0.02) for i, a in enumerate(foot) for b in foot[i + 1:] if a is not fp and b is not fp
        ) and all(_fits(lay, k, []) for k in keep):
            _commit(lay, piece, xy, yaw, keep)
            for c, p, y in spots:
                _commit(lay, c, p, y, [])
            return


def _place_doors(lay: Layout, rng: np.random.Generator) -> None:
    n = 1 if lay.room_type in ("bedroom", "office") else 2
    for wi in rng.permutation(len(lay.walls)):
        w = lay.walls[wi]
        if len(lay.doors) == n or _length(w) < DOOR_W + 0.7:
            continue
        s = rng.uniform(0.35 + DOOR_W / 2, _length(w) - 0.35 - DOOR_W / 2)
        lay.doors.append((int(wi), float(s)))
        c = w.a + _along(w) * s
        lay.keepouts.append(("door", _rect_of(c + w.normal * DOOR_ZONE / 2, _yaw_of(w.normal), DOOR_ZONE, DOOR_W + 0.3)))


PLANS: dict[str, list[tuple[str, ...]]] = {
    # (how, kind[, host]) in placement order; big pieces first so they find room.
    "bedroom": [("wall", "bed"), ("beside", "nightstand", "bed_01"), ("beside", "nightstand", "bed_01"),
                ("wall", "cabinet"), ("wall", "desk"), ("facing", "chair", "desk_01"), ("wall", "armchair"),
                ("wall", "stool")],
    "living_room": [("wall", "sofa"), ("facing", "coffee_table", "sofa_01"), ("wall", "armchair"),
                    ("wall", "armchair"), ("wall", "shelf"), ("wall", "cabinet"), ("wall", "stool")],
    "office": [("wall", "desk"), ("facing", "chair", "desk_01"), ("wall", "desk"), ("facing", "chair", "desk_02"),
               ("wall", "shelf"), ("wall", "cabinet"), ("wall", "armchair"), ("wall", "stool")],
    "studio": [("wall", "bed"), ("beside", "nightstand", "bed_01"), ("table", "4"), ("wall", "sofa"),
               ("facing", "coffee_table", "sofa_01"), ("wall", "shelf"), ("wall", "cabinet"), ("wall", "stool")],
    "apartment": [("wall", "bed"), ("beside", "nightstand", "bed_01"), ("table", "4"), ("wall", "sofa"),
                  ("facing", "coffee_table", "sofa_01"), ("wall", "armchair"), ("wall", "desk"),
                  ("facing", "chair", "desk_01"), ("wall", "shelf"), ("wall", "cabinet"), ("wall", "stool")],
}


def plan_layout(room_type: str, rng: np.random.Generator, size: tuple[float, float] | None = None) -> Layout:
    """Footprint, walls, doors and furniture positions for one room (no meshes yet); `size` fixes W x D."""
    floor = _footprint(room_type, rng, size)
    lay = Layout(room_type, floor, _outline(floor), float(rng.uniform(2.5, 2.7)))
    _place_doors(lay, rng)
    for step in PLANS[room_type]:
        how, kind = step[0], step[1]
        if how == "wall":
            _place_wall(lay, kind, rng)
        elif how == "beside" and any(p[0] == step[2] for p in lay.placed):
            _beside(lay, step[2], kind, rng)
        elif how == "facing" and any(p[0] == step[2] for p in lay.placed):
            gap = 0.45 if kind == "coffee_table" else 0.05
            _facing(lay, step[2], kind, rng, gap)
        elif how == "table":
            _free_table(lay, rng, int(kind))
    return lay


# --- meshes -----------------------------------------------------------------------------------


def _box(x0, y0, z0, x1, y1, z1) -> trimesh.Trimesh:
    ext = (x1 - x0, y1 - y0, z1 - z0)
    return trimesh.creation.box(extents=ext).apply_translation(((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2))


def _slab(w: Wall, s0: float, s1: float, z0: float, z1: float) -> trimesh.Trimesh:
    """The piece of wall w between arc positions s0..s1 and heights z0..z1, outside the floor edge."""
    p, q = w.a + _along(w) * s0, w.a + _along(w) * s1
    o = -w.normal * WALL_T
    xs, ys = [p[0], q[0], p[0] + o[0], q[0] + o[0]], [p[1], q[1], p[1] + o[1], q[1] + o[1]]
    return _box(min(xs), min(ys), z0, max(xs), max(ys), z1)


def _wall_shapes(lay: Layout) -> list[tuple[str, int, trimesh.Trimesh]]:
    """Wall boxes outside the floor edges, split around doorways, plus posts at convex corners."""
    out: list[tuple[str, int, trimesh.Trimesh]] = []
    h = lay.height
    for wi, w in enumerate(lay.walls):
        length = _length(w)
        cuts = sorted(s for i, s in lay.doors if i == wi)
        spans, start = [], 0.0
        for s in cuts:
            spans.append((start, s - DOOR_W / 2))
            start = s + DOOR_W / 2
        spans.append((start, length))

        for k, (s0, s1) in enumerate(spans):
            out.append((f"wall_{wi + 1}{'abc'[k] if len(spans) > 1 else ''}", L.WALL, _slab(w, s0, s1, 0.0, h)))
        for k, s in enumerate(cuts):
            d = f"door_{wi + 1}{'abc'[k] if len(cuts) > 1 else ''}"
            jamb = (DOOR_W - 0.9) / 2
            door = [_slab(w, s - DOOR_W / 2, s + DOOR_W / 2, DOOR_H, h),
                    _slab(w, s - DOOR_W / 2, s - DOOR_W / 2 + jamb, 0.0, DOOR_H),
                    _slab(w, s + DOOR_W / 2 - jamb, s + DOOR_W / 2, 0.0, DOOR_H)]
            out.append((d, L.DOOR, trimesh.util.concatenate(door)))
    # Convex corners: the outward quadrant between two walls would otherwise be a notch.
    for w, nxt in zip(lay.walls, lay.walls[1:] + lay.walls[:1]):
        a, b = _along(w), _along(nxt)
        if a[0] * b[1] - a[1] * b[0] > 0:  # a left turn on a counter-clockwise outline
            c, o = w.b, -(w.normal + nxt.normal) * WALL_T
            out.append((f"wall_corner_{len(out)}", L.WALL, _box(min(c[0], c[0] + o[0]), min(c[1], c[1] + o[1]), 0.0,
                                                          max(c[0], c[0] + o[0]), max(c[1], c[1] + o[1]), h)))
    return out


def _placed_mesh(piece: F.Furniture, xy: np.ndarray, yaw: float) -> list[trimesh.Trimesh]:
    m = trimesh.transformations.rotation_matrix(yaw, (0, 0, 1))
    m[:2, 3] = xy
    return [s.copy().apply_transform(m) for s in piece.shapes]


def build_scene(lay: Layout, name: str, source: str) -> tuple[Scene, list[tuple[str, np.ndarray, np.ndarray]]]:
    """Meshes for a layout: the labelled scene and its named parts (one per object, for GLB export)."""
    floor = [_box(r.x0 - WALL_T, r.y0 - WALL_T, -FLOOR_T, r.x1 + WALL_T, r.y1 + WALL_T, 0.0) for r in lay.floor]
    shapes: list[tuple[str, int, list[trimesh.Trimesh]]] = [("floor", L.FLOOR, floor)]
    shapes += [(n, lab, [m]) for n, lab, m in _wall_shapes(lay)]
    objects = []
    for pname, piece, xy, yaw in lay.placed:
        meshes = _placed_mesh(piece, xy, yaw)
        shapes.append((pname, piece.label, meshes))
        bounds = np.stack([np.min([m.bounds[0] for m in meshes], 0), np.max([m.bounds[1] for m in meshes], 0)])
        objects.append(SceneObject(pname, piece.label, bounds.astype(np.float32), float(yaw), piece.seat_height))
    merged = [(pname, lab, trimesh.util.concatenate(meshes)) for pname, lab, meshes in shapes]
    parts = [(pname, np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.int32)) for pname, _, m in merged]
    doors = tuple(Door((lay.walls[i].a + _along(lay.walls[i]) * s).astype(np.float32),
                       lay.walls[i].normal.astype(np.float32), 0.9) for i, s in lay.doors)
    solid = union_parts([m for _, _, ms in shapes for m in ms])
    scene = Scene.from_parts(name, [(lab, m.vertices, m.faces) for _, lab, m in merged], objects=tuple(objects),
                             doors=doors, solid=solid, source=source)
    return scene, parts


MAX_ATTEMPTS = 25


def generate_room(seed: int, room_type: str | None = None, name: str | None = None,
                  size: tuple[float, float] | None = None) -> Scene:
    """One procedural room, identical for the same (seed, room_type, size) on every machine."""
    return generate_room_parts(seed, room_type, name, size)[0]


def generate_room_parts(seed: int, room_type: str | None = None, name: str | None = None,
                        size: tuple[float, float] | None = None):
    """`generate_room` plus the named per-object parts (for writing a GLB with node names).

    Layouts that fail `room_problems` (a seat nobody can reach, doorways cut off) are redrawn from
    the same generator stream, so the result still depends only on the seed.
    """
    from core.scene.checks import room_problems  # checks imports the grid, which imports this package

    rng = np.random.default_rng(seed)
    room_type = room_type or ROOM_TYPES[int(rng.integers(len(ROOM_TYPES)))]
    if room_type not in ROOM_TYPES:
        raise ValueError(f"unknown room type {room_type!r}; choose one of {', '.join(ROOM_TYPES)}")
    for _ in range(MAX_ATTEMPTS):
        scene, parts = build_scene(plan_layout(room_type, rng, size), name or f"{room_type}_{seed}",
                                   f"procedural:{room_type}:{seed}")
        if not room_problems(scene):
            return scene, parts
    raise RuntimeError(f"no valid {room_type} layout for seed {seed} in {MAX_ATTEMPTS} attempts")

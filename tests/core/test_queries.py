"""Signed distance, occupancy and ray hits (core/scene/queries.py) checked against exact answers.

The reference signed distance of a union of axis-aligned boxes is computed exactly (see
`exact_sdf`), so the queries are held to 1 mm everywhere, including at faces where boxes touch:
that is where a display mesh of separate closed parts would break ray parity and `Scene.solid`
must not.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh

from core.scene import labels as L
from core.scene.procedural import generate_room
from core.scene.queries import SceneQueries
from core.scene.scene import Scene
from core.scene.solid import union_parts
from mesh_helpers import quad

TOL = 1e-3  # metres
SIGN_EPS = 1e-4  # closer than this to the surface the sign of the exact answer is not asserted

# ---- the primitive scene: (min corner, max corner, label) -------------------------------------------

FLOOR = ((0.0, 0.0, -0.05), (4.0, 3.0, 0.0), L.FLOOR)
WALL = ((0.5, 2.5, 0.0), (3.5, 2.6, 2.5), L.WALL)  # stands on the floor, touching it
SEAT = ((1.0, 1.9, 0.0), (1.8, 2.5, 0.45), L.SOFA)  # on the floor and against the wall
FLOATING = ((2.6, 0.6, 0.8), (3.2, 1.2, 1.3), L.CABINET)  # touches nothing
BOXES = (FLOOR, WALL, SEAT, FLOATING)


def box_mesh(lo, hi) -> trimesh.Trimesh:
    return trimesh.creation.box(bounds=np.array([lo, hi], float))


def scene_of(boxes, solid: bool = True) -> Scene:
    """A labelled display mesh of separate closed boxes (faces touching faces) plus their union."""
    parts = [box_mesh(lo, hi) for lo, hi, _ in boxes]
    return Scene.from_parts("boxes", [(label, p.vertices, p.faces) for p, (_, _, label) in zip(parts, boxes)],
                            solid=union_parts(parts) if solid else None)


@pytest.fixture(scope="module")
def boxes_q() -> SceneQueries:
    return SceneQueries(scene_of(BOXES))


# ---- exact signed distance of a union of boxes ---------------------------------------------------

def _rect_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance from (N, 3) points to the axis-aligned (possibly flat) box [lo, hi]."""
    gap = np.maximum(lo - points, 0) + np.maximum(points - hi, 0)
    return np.linalg.norm(gap, axis=-1)


def _in_union(points: np.ndarray, boxes) -> np.ndarray:
    """In the closed union (a point on a face two boxes share is inside it, not on its boundary)."""
    return np.any([np.all((points >= lo) & (points <= hi), axis=-1) for lo, hi, _ in boxes], axis=0)


def union_boundary(boxes) -> list[tuple[np.ndarray, np.ndarray]]:
    """The union's boundary as flat axis-aligned rectangles (lo, hi) with lo[k] == hi[k].

    Every boundary point lies on some box face. Each face is cut along every box coordinate of its
    two in-plane axes; within one piece membership of the union cannot change, so a piece is boundary
    iff a point just outside the face at its midpoint is outside the union. A face shared by two
    touching boxes has the other box just outside it and is dropped: it is inside the union.
    """
    coords = [sorted({b[s][k] for b in boxes for s in (0, 1)}) for k in range(3)]
    eps = 1e-6  # far smaller than any feature of the test scenes
    out = []
    for lo, hi, _ in boxes:
        lo, hi = np.array(lo, float), np.array(hi, float)
        for k, side in itertools.product(range(3), (0, 1)):
            c = (lo, hi)[side][k]
            u, v = [a for a in range(3) if a != k]
            cuts_u = [x for x in coords[u] if lo[u] <= x <= hi[u]]
            cuts_v = [x for x in coords[v] if lo[v] <= x <= hi[v]]
            for (u0, u1), (v0, v1) in itertools.product(zip(cuts_u, cuts_u[1:]), zip(cuts_v, cuts_v[1:])):
                probe = np.empty(3)
                probe[k], probe[u], probe[v] = c + (eps if side else -eps), (u0 + u1) / 2, (v0 + v1) / 2
                if not _in_union(probe[None], boxes)[0]:
                    r_lo, r_hi = np.empty(3), np.empty(3)
                    r_lo[k] = r_hi[k] = c
                    r_lo[u], r_hi[u], r_lo[v], r_hi[v] = u0, u1, v0, v1
                    out.append((r_lo, r_hi))
    return out


def exact_sdf(points: np.ndarray, boxes) -> np.ndarray:
    """Exact signed distance to a union of boxes: distance to its boundary, negative inside.

    Outside, the nearest point of a closed set is on its boundary, so this equals the minimum of the
    exterior box distances; inside, it is the distance to the complement, which for touching boxes
    is NOT the largest per-box interior distance (a point 1 cm above the seat/floor contact is deep
    inside the union, not 1 cm from its surface).
    """
    p = np.asarray(points, float).reshape(-1, 3)
    d = np.min([_rect_distance(p, lo, hi) for lo, hi in union_boundary(boxes)], axis=0)
    # A point of the closed union at distance > 0 from the boundary is interior (on the boundary d = 0).
    return np.where(_in_union(p, boxes), -d, d).reshape(np.shape(points)[:-1])


def test_exact_sdf_reference_is_right_on_known_cases():
    # The oracle itself, against the textbook single-box SDF and a hand-worked touching pair.
    rng = np.random.default_rng(0)
    lo, hi = np.array([0.2, -0.3, 0.1]), np.array([1.1, 0.4, 0.9])
    p = rng.uniform(-0.5, 1.5, (2000, 3))
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    qv = np.abs(p - centre) - half
    textbook = np.linalg.norm(np.maximum(qv, 0), axis=1) + np.minimum(qv.max(axis=1), 0)
    assert np.allclose(exact_sdf(p, [(lo, hi, 0)]), textbook, atol=1e-12)
    pair = [((0, 0, 0), (1, 1, 1), 0), ((0, 0, 1), (1, 1, 2), 0)]  # a 1 x 1 x 2 column
    assert exact_sdf(np.array([[0.5, 0.5, 1.01]]), pair)[0] == pytest.approx(-0.5)
    assert exact_sdf(np.array([[0.5, 0.5, 2.25]]), pair)[0] == pytest.approx(0.25)
    assert exact_sdf(np.array([[1.2, 0.5, 1.0]]), pair)[0] == pytest.approx(0.2)


# ---- signed distance on the box scene ------------------------------------------------------------

def _assert_matches_exact(q: SceneQueries, points: np.ndarray, boxes=BOXES) -> None:
    got, want = q.signed_distance(points), exact_sdf(points, boxes)
    err = np.abs(got - want)
    bad = np.flatnonzero(err >= TOL)
    assert not len(bad), f"{len(bad)} points off, e.g. {points[bad[:5]].tolist()} got {got[bad[:5]]} want {want[bad[:5]]}"
    decided = np.abs(want) > SIGN_EPS
    flipped = np.flatnonzero(decided & (np.sign(got) != np.sign(want)))
    assert not len(flipped), f"sign wrong at {points[flipped[:5]].tolist()}"


def test_signed_distance_is_exact_on_random_points(boxes_q):
    rng = np.random.default_rng(1)
    p = rng.uniform((-0.4, -0.4, -0.4), (4.4, 3.4, 2.9), (6000, 3))
    want = exact_sdf(p, BOXES)
    assert (want < 0).sum() > 100 and (want > 0).sum() > 3000  # both sides are exercised
    _assert_matches_exact(boxes_q, p)


def test_signed_distance_is_exact_near_touching_faces(boxes_q):
    # Thin shells around every box, where inner faces of the display mesh sit.
    rng = np.random.default_rng(2)
    pts = []
    for lo, hi, _ in BOXES:
        lo, hi = np.array(lo), np.array(hi)
        p = rng.uniform(lo - 0.03, hi + 0.03, (1500, 3))
        k = rng.integers(3, size=len(p))  # push one coordinate to within 3 cm of a face
        side = rng.integers(2, size=len(p))
        p[np.arange(len(p)), k] = np.where(side, hi[k], lo[k]) + rng.uniform(-0.03, 0.03, len(p))
        pts.append(p)
    _assert_matches_exact(boxes_q, np.concatenate(pts))


def test_signed_distance_on_grid_aligned_points(boxes_q):
    # x, y on multiples of 0.1 like the floor grid: the rays then start level with box edges and the
    # triangles' diagonals, where a parity ray can graze an edge and miscount.
    x, y = np.round(np.arange(-0.2, 4.25, 0.1), 6), np.round(np.arange(-0.2, 3.25, 0.1), 6)
    z = np.array([-0.2, -0.05, -0.025, -0.001, 0.001, 0.025, 0.05, 0.1, 0.2, 0.449, 0.451, 0.5, 0.75, 0.8,
                  1.0, 1.05, 1.3, 1.5, 2.0, 2.5, 2.7])
    p = np.stack(np.meshgrid(x, y, z, indexing="ij"), -1).reshape(-1, 3)
    _assert_matches_exact(boxes_q, p)


def test_points_at_the_contact_faces(boxes_q):
    mm = 1e-3
    points = {  # point: exact signed distance, worked out by hand
        # 1 mm above / below the seat-floor contact (z = 0) under the seat's middle: inside the union,
        # not 1 mm from its surface: the nearest boundary is the slab's bottom, 51 / 49 mm away.
        (1.4, 2.1, mm): -(0.05 + mm),
        (1.4, 2.1, -mm): -(0.05 - mm),
        # 1 mm above the floor just beside the seat: free space 1 mm above the floor.
        (0.95, 2.1, mm): mm,
        # 1 mm either side of the seat-wall contact (y = 2.5), at mid seat height: deep inside, the
        # nearest boundary being the wall's back face (y = 2.6) from both.
        (1.4, 2.5 - mm, 0.225): -(0.1 + mm),
        (1.4, 2.5 + mm, 0.225): -(0.1 - mm),
        # Beside the seat, 1 mm off its free side face (x = 1.8): outside, 1 mm away.
        (1.8 + mm, 2.1, 0.2): mm,
        (1.8 - mm, 2.1, 0.2): -mm,
        # 1 mm above the seat top, and 1 mm under the floating box.
        (1.4, 2.1, 0.45 + mm): mm,
        (2.9, 0.9, 0.8 - mm): mm,
        # The wall's foot: 1 mm above the floor in front of the wall.
        (2.0, 2.5 - mm, mm): mm,
    }
    p = np.array(list(points), float)
    want = np.array(list(points.values()))
    assert np.allclose(exact_sdf(p, BOXES), want, atol=1e-7)  # the hand values agree with the oracle
    got = boxes_q.signed_distance(p)
    assert np.all(np.abs(got - want) < TOL), (got, want)
    assert np.all(np.sign(got) == np.sign(want))


def test_occupancy_and_distance_agree_with_signed_distance(boxes_q):
    rng = np.random.default_rng(3)
    p = rng.uniform((-0.2, -0.2, -0.2), (4.2, 3.2, 2.7), (4000, 3))
    sdf = boxes_q.signed_distance(p)
    assert np.array_equal(boxes_q.occupancy(p), sdf < 0)
    assert np.allclose(boxes_q.distance(p), np.abs(sdf), atol=1e-6)


def test_query_shapes_are_preserved(boxes_q):
    rng = np.random.default_rng(4)
    p = rng.uniform(0, 2, (4, 5, 3))
    for f in (boxes_q.signed_distance, boxes_q.occupancy, boxes_q.distance):
        assert f(p).shape == (4, 5)
        assert f(p.reshape(-1, 3)).shape == (20,)
        assert np.array_equal(f(p).reshape(-1), f(p.reshape(-1, 3)))


# ---- an open surface (a scan): sign from the closest triangle's normal ------------------------------

def test_open_surface_sign_comes_from_the_normal():
    floor = quad((0, 0, 0), (4, 0, 0), (0, 3, 0), (0, 0, 1))
    wall = quad((0, 3, 0), (4, 0, 0), (0, 0, 2.5), (0, -1, 0))  # faces into the room
    mesh = trimesh.util.concatenate([floor, wall])
    scene = Scene("open", np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32),
                  np.array([L.FLOOR] * 4 + [L.WALL] * 4, np.uint8))
    q = SceneQueries(scene)
    assert not q.watertight
    rng = np.random.default_rng(5)
    above = np.column_stack([rng.uniform(0.1, 3.9, 500), rng.uniform(0.1, 2.9, 500), rng.uniform(0.001, 2.0, 500)])
    # Nearest of the floor (height z) and the wall (3 - y); both face the point, so it is outside.
    want = np.minimum(above[:, 2], 3 - above[:, 1])
    got = q.signed_distance(above)
    assert np.all(got > 0) and np.allclose(got, want, atol=TOL)
    # Just below the floor, away from the wall so the floor is the closest triangle: behind it.
    below = np.column_stack([rng.uniform(0.2, 3.8, 500), rng.uniform(0.2, 2.5, 500), rng.uniform(-0.1, -0.001, 500)])
    got = q.signed_distance(below)
    assert np.all(got < 0) and np.allclose(got, below[:, 2], atol=TOL)
    assert np.array_equal(q.occupancy(below), np.ones(len(below), bool))
    assert not q.occupancy(above).any()


# ---- ray casts -----------------------------------------------------------------------------------

def test_cast_reports_distance_label_and_misses(boxes_q):
    down, up = (0, 0, -1), (0, 0, 1)
    origins = np.array([(1.4, 2.1, 2.0), (2.9, 0.9, 2.0), (2.9, 0.9, 0.5), (0.3, 0.3, 1.0),
                        (-1.0, 1.0, 1.0), (1.0, 1.0, 3.0)])
    dirs = np.array([down, down, up, down, down, up], float)
    hits = boxes_q.cast(origins, dirs)
    assert hits.t[:4] == pytest.approx([2.0 - 0.45, 2.0 - 1.3, 0.8 - 0.5, 1.0], abs=1e-5)
    assert hits.label[:4].tolist() == [L.SOFA, L.CABINET, L.CABINET, L.FLOOR]
    assert np.all(hits.face[:4] >= 0)
    # Beside the floor slab, and upwards above everything: no hit.
    assert np.all(np.isinf(hits.t[4:])) and hits.face[4:].tolist() == [-1, -1] and hits.label[4:].tolist() == [0, 0]
    # The face index points into the display mesh, whose labels agree.
    scene = boxes_q.scene
    assert np.array_equal(scene.face_labels[hits.face[:4]], hits.label[:4])


# ---- a real procedural room ----------------------------------------------------------------------

SOLID_KINDS = ("bed", "sofa", "armchair", "cabinet", "nightstand")  # pieces with a solid block under the seat / top


@pytest.fixture(scope="module")
def room():
    scene = generate_room(100_007)
    return scene, SceneQueries(scene)


def _core_points(obj, rng, n=200) -> np.ndarray:
    """Points inside solid material of a piece, from its bounds and how furniture.py builds it."""
    lo, hi = obj.bounds.astype(float)
    kind = obj.name.rsplit("_", 1)[0]
    if kind in ("cabinet", "nightstand"):  # one box filling the bounds
        return rng.uniform(lo + 0.02, hi - 0.02, (n, 3))
    # Bed, sofa, armchair: the bounds' centre column is the mattress / seat block from the floor to
    # seat_height (the headboard, back and arms sit at the edges).
    c = (lo + hi) / 2
    return rng.uniform((c[0] - 0.1, c[1] - 0.1, 0.03), (c[0] + 0.1, c[1] + 0.1, obj.seat_height - 0.03), (n, 3))


def test_procedural_room_solid_material_is_inside(room):
    scene, q = room
    rng = np.random.default_rng(6)
    checked = [o for o in scene.objects if o.name.rsplit("_", 1)[0] in SOLID_KINDS]
    assert len(checked) >= 3, [o.name for o in scene.objects]
    for o in checked:
        sdf = q.signed_distance(_core_points(o, rng))
        assert np.all(sdf < 0), (o.name, sdf.max())
    # The floor slab under the open floor is solid too.
    lo, hi = scene.bounds
    slab = np.column_stack([rng.uniform(lo[0] + 0.3, hi[0] - 0.3, 300), rng.uniform(lo[1] + 0.3, hi[1] - 0.3, 300),
                            np.full(300, -0.025)])
    assert np.all(q.signed_distance(slab) < 0)


def test_procedural_room_above_seats_is_free(room):
    scene, q = room
    seats = scene.seats()
    assert len(seats) >= 1
    p = np.array([[*o.center[:2], o.seat_height + 0.05] for o in seats])
    sdf = q.signed_distance(p)
    assert np.all(sdf > 0), dict(zip([o.name for o in seats], sdf))
    # ... and the seat surface is right there: the sofa/armchair/stool tops are about 5 cm below.
    assert np.all(sdf < 0.05 + TOL)

"""The floor grid, its height map and walkability (core/scene/grid.py), checked against exact answers
on scenes made of boxes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.scene import labels as L
from core.scene.grid import FloorGrid, HumanCylinder, components, height_map, walkable
from core.scene.queries import SceneQueries
from core.scene.scene import Scene
from core.scene.solid import union_parts

BODY = HumanCylinder()


def scene_of(boxes) -> Scene:
    """Separate closed boxes ((min corner), (max corner), label) as a labelled mesh plus their union."""
    parts = [trimesh.creation.box(bounds=np.array([lo, hi], float)) for lo, hi, _ in boxes]
    return Scene.from_parts("boxes", [(label, p.vertices, p.faces) for p, (_, _, label) in zip(parts, boxes)],
                            solid=union_parts(parts))


def table_boxes(x0, y0, x1, y1, top=0.75, th=0.04, leg=0.05):
    legs = [((x, y, 0.0), (x + leg, y + leg, top - th), L.TABLE) for x in (x0, x1 - leg) for y in (y0, y1 - leg)]
    return [((x0, y0, top - th), (x1, y1, top), L.TABLE)] + legs


def rect_distance(xy: np.ndarray, lo, hi) -> np.ndarray:
    """XY distance from (..., 2) points to the rectangle [lo, hi] (0 inside)."""
    gap = np.maximum(np.subtract(lo, xy), 0) + np.maximum(np.subtract(xy, hi), 0)
    return np.linalg.norm(gap, axis=-1)


# Box edges avoid the fine-cell centres (odd multiples of 0.01 m) and the grid-cell centres, so no
# vertical ray grazes an edge and every expected answer is unambiguous.
SLAB = ((0.0, 0.0, -0.05), (6.0, 4.0, 0.0), L.FLOOR)
SEAT = ((1.034, 1.047, 0.0), (1.866, 1.713, 0.45), L.SOFA)  # the obstacle of known footprint
TABLE = table_boxes(3.515, 1.025, 4.485, 1.795)  # top at 0.75 m on 5 cm legs
# Entirely below the cylinder's z_bottom = 0.1 and, at 4 cm, inside walkable()'s 5 cm floor tolerance
# (a 5 cm rug, exactly on the tolerance, has its own test below).
RUG = ((0.8, 2.52, 0.0), (2.4, 3.52, 0.04), L.MISC)
SHELF = ((3.6, 2.7, 1.8), (4.6, 3.1, 1.9), L.SHELVING)  # floating, entirely above z_top = 1.7
BOXES = [SLAB, SEAT, *TABLE, RUG, SHELF]
BLOCKERS = [SEAT[:2], TABLE[0][:2]]  # footprints that reach into the cylinder's band (the top covers the legs)


@pytest.fixture(scope="module")
def room():
    scene = scene_of(BOXES)
    # Reaches 0.5 m past the slab on every side, so some cells have no floor under them.
    grid = FloorGrid(np.array([-0.5, -0.5]), 0.1, (50, 70))
    q = SceneQueries(scene)
    return scene, q, grid, walkable(q, grid, BODY)


# ---- the grid itself ----------------------------------------------------------------------------

def test_cell_of_and_center_of_are_inverse():
    grid = FloorGrid(np.array([-1.3, 0.4]), 0.1, (37, 52))
    rng = np.random.default_rng(0)
    ij = np.column_stack([rng.integers(0, 37, 500), rng.integers(0, 52, 500)])
    assert np.array_equal(grid.cell_of(grid.center_of(ij)), ij)
    xy = rng.uniform(grid.origin, grid.origin + np.array([52, 37]) * 0.1, (500, 2))
    assert np.all(np.abs(grid.center_of(grid.cell_of(xy)) - xy) <= 0.05 + 1e-9)  # within half a cell
    # Points off the grid clip to its border cells.
    assert grid.cell_of(np.array([[-50.0, -50.0], [50.0, 50.0]])).tolist() == [[0, 0], [36, 51]]


def test_centers_shape_and_order():
    grid = FloorGrid(np.array([2.0, -1.0]), 0.25, (3, 5))
    c = grid.centers()
    assert c.shape == (3, 5, 2)
    # (row, col) = (i along y, j along x), matching center_of.
    ij = np.stack(np.meshgrid(np.arange(3), np.arange(5), indexing="ij"), -1)
    assert np.allclose(c, grid.center_of(ij))
    assert np.allclose(c[0, 0], (2.125, -0.875)) and np.allclose(c[2, 4], (3.125, -0.375))


def test_for_scene_covers_the_scene_bounds():
    scene = scene_of([((-1.23, 0.37, -0.05), (3.01, 2.96, 0.0), L.FLOOR), ((0.0, 0.0, 0.0), (0.5, 0.5, 1.0), L.CABINET)])
    grid = FloorGrid.for_scene(scene, 0.1)
    lo, hi = scene.bounds[0, :2], scene.bounds[1, :2]
    assert np.allclose(grid.origin, lo)
    extent = np.array(grid.shape[::-1]) * grid.cell
    assert np.all(grid.origin + extent >= hi - 1e-6)  # nothing of the scene is off the grid
    assert np.all(grid.origin + extent - grid.cell < hi)  # and no spare row or column


# ---- walkability --------------------------------------------------------------------------------

def _exact_clearance(grid: FloorGrid, footprints) -> np.ndarray:
    c = grid.centers()
    return np.min([rect_distance(c, lo[:2], hi[:2]) for lo, hi in footprints], axis=0)


def _on_slab(grid: FloorGrid, slab=SLAB) -> np.ndarray:
    c = grid.centers()
    return np.all((c > slab[0][:2]) & (c < slab[1][:2]), axis=-1)


def test_walkable_matches_the_exact_cylinder_test(room):
    _, _, grid, free = room
    d, floor = _exact_clearance(grid, BLOCKERS), _on_slab(grid)
    # Blocked fine-cell centres all lie inside a footprint, so the rasterised clearance never undercuts
    # the true one; walkable() then subtracts 1.42 fine cells (28 mm) to be conservative. So every cell
    # at least radius + 28 mm clear must be free, and cells in a thin band just beyond the radius may
    # be refused; 3 cm covers the 28 mm plus float rounding.
    must_walk = floor & (d >= BODY.radius + 0.03)
    assert np.array_equal(free[must_walk], np.ones(must_walk.sum(), bool)), np.argwhere(must_walk & ~free)
    # A cylinder centred on a cell nearer than the radius would touch the obstacle.
    must_not = (d < BODY.radius) | ~floor
    assert not free[must_not].any(), np.argwhere(must_not & free)
    band = floor & (d >= BODY.radius) & (d < BODY.radius + 0.03)
    assert band.sum() < 0.1 * must_walk.sum()  # the tolerated band is thin
    assert must_walk.sum() > 2000 and must_not.sum() > 500


def test_low_and_high_obstacles_do_not_block_but_a_table_top_does(room):
    _, _, grid, free = room

    def cells_in(box, margin=0.3):  # cells well inside a footprint, clear of its edges
        c = grid.centers()
        return np.all((c > np.add(box[0][:2], margin)) & (c < np.subtract(box[1][:2], margin)), axis=-1)

    # A 4 cm rug lies below the cylinder's bottom (0.1 m) and counts as floor.
    assert cells_in(RUG).sum() >= 10 and free[cells_in(RUG)].all()
    # A shelf floating at 1.8-1.9 m is above the cylinder's top (1.7 m).
    assert cells_in(SHELF, 0.1).sum() >= 4 and free[cells_in(SHELF, 0.1)].all()
    # No floor under a cell (beyond the slab): not walkable although nothing is in the way.
    assert (~_on_slab(grid)).sum() >= 400 and not free[~_on_slab(grid)].any()
    # A table top at 0.75 m on thin legs: nothing stands under it although the floor is free there.
    assert cells_in(TABLE[0], 0.1).sum() >= 30 and not free[cells_in(TABLE[0], 0.1)].any()


def test_walkable_keeps_the_radius_from_an_obstacle_corner():
    # The corner sits just short of the fine-cell centres (1.03, 1.01): the nearest blocked fine centres
    # are 19.5 mm inside the footprint in both x and y.
    corner = (1.0105, 0.9905)
    scene = scene_of([SLAB, ((*corner, 0.0), (1.8, 1.6, 0.45), L.SOFA)])
    grid = FloorGrid(np.array([0.0, 0.0]), 0.1, (40, 60))
    free = walkable(SceneQueries(scene), grid, BODY)
    i, j = grid.cell_of(np.array([0.85, 0.85]))
    d = rect_distance(grid.center_of((i, j)), corner, (1.8, 1.6))
    assert d < BODY.radius  # 0.2133 m: a person centred here would overlap the box by 7 mm
    assert not free[i, j]


def _rug_room(top: float):
    rug = ((0.8, 2.52, 0.0), (2.4, 3.52, top), L.MISC)
    grid = FloorGrid(np.array([0.0, 0.0]), 0.1, (40, 60))
    free = walkable(SceneQueries(scene_of([SLAB, rug])), grid, BODY)
    c = grid.centers()
    on_rug = np.all((c > (0.8, 2.52)) & (c < (2.4, 3.52)), axis=-1)
    return free, on_rug, rect_distance(c, (0.8, 2.52), (2.4, 3.52))


def test_a_five_cm_rug_is_no_obstacle():
    # Bare floor cells within the radius of the rug's edge stay walkable: the rug, wholly below
    # z_bottom, is not rasterised as an obstacle (one would block everything within 0.22 m of it).
    free, on_rug, d = _rug_room(0.05)
    beside = ~on_rug & (d > 0) & (d < BODY.radius)
    assert beside.sum() >= 20 and free[beside].all()


def test_a_rug_exactly_at_the_floor_tolerance_is_uniformly_walkable():
    free, on_rug, _ = _rug_room(0.05)
    assert free[on_rug].all()


def test_walkable_rejects_even_oversampling(room):
    _, q, grid, _ = room
    with pytest.raises(ValueError):
        walkable(q, grid, oversample=4)


# ---- height map ---------------------------------------------------------------------------------

def test_height_map_reports_the_highest_surface_and_its_label(room):
    _, q, grid, _ = room
    hm = height_map(q, grid, z_max=2.2)
    c = grid.centers()
    # Exact: the top of the highest box whose footprint holds the cell centre (no edge passes a centre).
    want_h, want_l = np.full(grid.shape, np.nan), np.zeros(grid.shape, np.uint8)
    for lo, hi, label in sorted(BOXES, key=lambda b: b[1][2]):  # higher tops overwrite lower ones
        over = np.all((c > lo[:2]) & (c < hi[:2]), axis=-1)
        want_h[over], want_l[over] = hi[2], label
    assert np.array_equal(np.isnan(hm.height), np.isnan(want_h))  # off the slab: no surface
    assert np.allclose(hm.height[~np.isnan(want_h)], want_h[~np.isnan(want_h)], atol=1e-5)
    assert np.array_equal(hm.label, want_l)
    # The cases spelled out: seat top, bare floor, off the slab.
    seat, floor, outside = grid.cell_of(np.array([[1.45, 1.35], [3.0, 0.5], [-0.25, 2.0]]))
    assert hm.height[tuple(seat)] == pytest.approx(0.45, abs=1e-5) and hm.label[tuple(seat)] == L.SOFA
    assert hm.height[tuple(floor)] == pytest.approx(0.0, abs=1e-5) and hm.label[tuple(floor)] == L.FLOOR
    assert np.isnan(hm.height[tuple(outside)]) and hm.label[tuple(outside)] == L.VOID


# ---- components ---------------------------------------------------------------------------------

@pytest.mark.parametrize("doorway, count", [(False, 2), (True, 1)])
def test_a_wall_splits_the_floor_unless_it_has_a_doorway(doorway, count):
    slab = ((0.0, 0.0, -0.05), (4.0, 3.0, 0.0), L.FLOOR)
    if doorway:  # a 1 m gap: 0.56 m of it is clear of the 0.22 m radius on both sides
        walls = [((1.93, 0.0, 0.0), (2.13, 1.0, 2.5), L.WALL), ((1.93, 2.0, 0.0), (2.13, 3.0, 2.5), L.WALL)]
    else:
        walls = [((1.93, 0.0, 0.0), (2.13, 3.0, 2.5), L.WALL)]
    scene = scene_of([slab, *walls])
    grid = FloorGrid.for_scene(scene, 0.1)
    free = walkable(SceneQueries(scene), grid, BODY)
    labels, n = components(free)
    assert n == count
    assert labels.shape == grid.shape and np.array_equal(labels > 0, free)

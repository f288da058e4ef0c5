"""core.planning.planner on a built-in scene: smoothed paths keep the body clear, respect masks, end where asked."""

from __future__ import annotations

import numpy as np
import pytest

from core.data.paths import CYLINDER_TOLERANCE, cylinder_clearance, floorless_queries, main_component
from core.errors import UserError
from core.planning.astar import Unreachable
from core.planning.constraints import Constraint
from core.planning.planner import PlannedPath, PlanningScene, plan_path, plan_paths, snap
from core.scene.builtin import resolve_scene

SPACING = 0.05


@pytest.fixture(scope="module")
def studio():
    ps = PlanningScene.build(resolve_scene("studio"))
    return ps, floorless_queries(ps.scene), np.argwhere(main_component(ps.walkable))


def far_pairs(ps, free, count, seed, min_dist=2.5):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        a, b = free[rng.choice(len(free), 2, replace=False)]
        if np.linalg.norm(a - b) * ps.grid.cell >= min_dist:
            out.append((ps.grid.center_of(a), ps.grid.center_of(b)))
    return out


def cells_of(ps, points):
    return np.floor((points[:, ::-1] - ps.grid.origin[::-1]) / ps.grid.cell).astype(int)


def check_path(ps, floorless, path: PlannedPath, start, goal, spacing=SPACING):
    assert isinstance(path, PlannedPath)
    clear = cylinder_clearance(ps.queries, floorless, path.points, ps.body)
    assert clear.min() >= ps.body.radius - CYLINDER_TOLERANCE, f"the body comes {clear.min():.3f} m from the scene"
    ij = cells_of(ps, path.points)
    assert ps.walkable[ij[:, 0], ij[:, 1]].all()
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert steps.max() <= spacing + 1e-9 and steps.min() >= 0.5 * spacing  # evenly resampled
    assert path.length == pytest.approx(steps.sum())
    assert np.linalg.norm(path.points[0] - start) <= 0.3 and np.linalg.norm(path.points[-1] - goal) <= 0.3
    assert np.allclose(path.points[0], ps.grid.center_of(path.cells[0]))
    assert np.allclose(path.points[-1], ps.grid.center_of(path.cells[-1]))


def test_paths_keep_the_body_clear(studio):
    ps, floorless, free = studio
    rng = np.random.default_rng(0)
    for k, (a, b) in enumerate(far_pairs(ps, free, 8, seed=1)):
        feas = None if k % 2 == 0 else rng.random((*ps.walkable.shape, 8)).astype(np.float32)
        check_path(ps, floorless, plan_path(ps, a, b, feas), a, b)


def test_paths_respect_block_and_avoid_masks(studio):
    ps, floorless, free = studio
    a, b = far_pairs(ps, free, 1, seed=2, min_dist=3.5)[0]
    direct = plan_path(ps, a, b)
    # A disc of 0.4 m radius on the direct route's middle.
    mid = direct.points[len(direct.points) // 2]
    disc = np.linalg.norm(ps.grid.centers() - mid, axis=-1) <= 0.4
    blocked = plan_path(ps, a, b, constraints=[Constraint(disc, "block")])
    check_path(ps, floorless, blocked, a, b)
    assert not disc[blocked.cells[:, 0], blocked.cells[:, 1]].any()
    ij = cells_of(ps, blocked.points)
    assert not disc[ij[:, 0], ij[:, 1]].any(), "the smoothed path cuts through the block mask"
    assert blocked.length > direct.length
    feas = np.random.default_rng(3).random((*ps.walkable.shape, 8)).astype(np.float32)
    avoided = plan_path(ps, a, b, feas, constraints=[Constraint(disc, "avoid")])
    check_path(ps, floorless, avoided, a, b)
    ij = cells_of(ps, avoided.points)
    assert not disc[avoided.cells[:, 0], avoided.cells[:, 1]].any() and not disc[ij[:, 0], ij[:, 1]].any()


def test_plan_paths_shares_the_query(studio):
    ps, floorless, free = studio
    a, b = far_pairs(ps, free, 1, seed=4)[0]
    rng = np.random.default_rng(5)
    maps = [rng.random((*ps.walkable.shape, 8)).astype(np.float32) for _ in range(4)]
    paths = plan_paths(ps, a, b, maps, spacing=0.1)
    assert len(paths) == 4 and len({p.cells.tobytes() for p in paths}) > 1
    for p in paths:
        check_path(ps, floorless, p, a, b, spacing=0.1)
    again = plan_path(ps, a, b, maps[2], spacing=0.1)
    assert np.array_equal(again.points, paths[2].points) and again.cost == paths[2].cost


def test_start_is_goal(studio):
    ps, _, free = studio
    xy = ps.grid.center_of(free[len(free) // 2])
    path = plan_path(ps, xy, xy)
    assert len(path.cells) == 1 and path.length == 0.0 and np.allclose(path.points, xy)


def test_snapping(studio):
    ps, _, free = studio
    c = free[len(free) // 3]
    xy = ps.grid.center_of(c) + 0.03
    assert snap(ps, xy) == tuple(c)  # a point on walkable floor keeps its own cell
    # Just inside a non-walkable cell next to walkable floor: the nearest walkable cell within 0.3 m.
    edge = np.argwhere(~ps.walkable[1:-1, 1:-1] & ps.walkable[1:-1, 2:])[0] + 1
    i, j = snap(ps, ps.grid.center_of(edge), what="goal")
    assert ps.walkable[i, j] and np.linalg.norm(np.array([i, j]) - edge) * ps.grid.cell <= 0.3
    bed = next(o for o in ps.scene.objects if o.label == 11).footprint.mean(axis=0)
    with pytest.raises(UserError, match=r"^start \(\d\.\d\d, \d\.\d\d\) m is inside or against furniture.*0\.3 m"):
        snap(ps, bed)
    with pytest.raises(UserError, match="outside the scene's floor"):
        plan_path(ps, (40.0, 1.0), ps.grid.center_of(c))
    with pytest.raises(UserError, match="finite point"):
        snap(ps, (np.nan, 1.0))


def test_bad_requests_are_one_sentence(studio):
    ps, _, free = studio
    a, b = far_pairs(ps, free, 1, seed=6)[0]
    everything = Constraint(np.ones(ps.walkable.shape, bool), "block")
    with pytest.raises(UserError, match="covers all the walkable floor"):
        plan_path(ps, a, b, constraints=[everything])
    around_start = Constraint(np.linalg.norm(ps.grid.centers() - a, axis=-1) <= 0.2, "block")
    with pytest.raises(UserError, match=r"^start .* lies in a blocked region"):
        plan_path(ps, a, b, constraints=[around_start])
    # A ring round the goal, 0.3-0.6 m out: the goal stays walkable but cannot be reached.
    r = np.linalg.norm(ps.grid.centers() - b, axis=-1)
    ring = Constraint((r >= 0.3) & (r <= 0.6), "block")
    with pytest.raises(Unreachable, match=r"^goal \(.*\) m \(cell .*\) cannot be reached .*block mask cuts it off\.$"):
        plan_path(ps, a, b, constraints=[ring])

"""Stage-2 path queries in a scene: snap the ends, apply constraints, A*, smooth.

`PlanningScene.build` does the per-scene work once (walkability for the human cylinder, the
clearance field the smoothing reads, the scene's distance queries); `plan_path` / `plan_paths` then
answer queries on it. The smoothing is the training data's own (core.data.paths.natural_polyline:
string-pull, then a smoothing spline checked against the walkable cells), so planned paths and the
human-like paths the mapper learns from are made natural the same way; each smoothed path is then
checked against the scene itself for the body cylinder, as the training routes are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from core.data.paths import CYLINDER_TOLERANCE, RouteConfig, RouteContext, cylinder_clearance, distance_field, \
    floorless_queries, in_walkable, natural_polyline, polyline_length, resample
from core.errors import UserError
from core.planning.astar import Unreachable, astar
from core.planning.constraints import Constraint, apply_constraints, avoid_weight, union
from core.scene.grid import FloorGrid, HumanCylinder, walkable
from core.scene.queries import SceneQueries
from core.scene.scene import Scene

# The paper's f = g + h + (1 - m): a fully infeasible move costs one extra cell of walking. Heavier
# weights let the mapper bend paths further from the shortest (more diversity, longer detours);
# lighter ones leave little for it to change. The mapper may tune this against Table 2.
DEFAULT_WEIGHT = 1.0
# The smoothing keeps the A* path's own course: a shortcut may leave it by at most PULL_DEVIATION
# (the middle of the training routes' range, RouteConfig.pull_deviation), so paths the mapper made
# different stay different instead of collapsing onto the taut route, and it never brings the path
# closer to furniture than min(PULL_CLEARANCE, the path's own margin), less the spline's 6 cm slack.
PULL_DEVIATION = 0.15
PULL_CLEARANCE = 0.4
# How far a requested end may lie from walkable floor: about a body radius and a cell, so an anchor
# against furniture (where the cylinder does not quite fit) finds the floor beside it, while a point
# well inside furniture is reported.
SNAP_RADIUS = 0.3


@dataclass(frozen=True)
class PlanningScene:
    """Everything about one scene that every path query shares."""

    scene: Scene
    grid: FloorGrid
    walkable: np.ndarray  # (R, C) bool: the human cylinder fits standing on the cell
    queries: SceneQueries
    body: HumanCylinder
    smoothing: RouteContext  # the walkable mask's clearance field and smoothing settings
    floorless: SceneQueries  # the scene without its floor: what the walking body must keep clear of

    @classmethod
    def build(cls, scene: Scene, cell: float = 0.1, body: HumanCylinder = HumanCylinder()) -> "PlanningScene":
        q = SceneQueries(scene)
        grid = FloorGrid.for_scene(scene, cell)
        mask = walkable(q, grid, body)
        return cls(scene, grid, mask, q, body, RouteContext.build(mask, grid, RouteConfig(), body=body),
                   floorless_queries(scene))


@dataclass(frozen=True)
class PlannedPath:
    cells: np.ndarray  # (N, 2) the A* grid path, start cell first
    points: np.ndarray  # (M, 2) world x, y: smoothed, resampled by arc length, start/goal cell centres at the ends
    cost: float  # the A* cost (cell units)
    length: float  # metres along `points`


def snap(ps: PlanningScene, xy, radius: float = SNAP_RADIUS, what: str = "start", *,
         walkable_mask: np.ndarray | None = None) -> tuple[int, int]:
    """The walkable cell (of `walkable_mask`, default the scene's) whose centre is nearest to world
    point `xy`, within `radius` metres; a UserError when there is none."""
    mask = ps.walkable if walkable_mask is None else walkable_mask
    p = _point(ps, xy, what, radius)
    grid = ps.grid
    reach = int(np.ceil(radius / grid.cell)) + 1
    ci, cj = np.floor((p[::-1] - grid.origin[::-1]) / grid.cell).astype(int)
    i0, j0 = max(ci - reach, 0), max(cj - reach, 0)
    cells = np.argwhere(mask[i0:ci + reach + 1, j0:cj + reach + 1]) + (i0, j0)  # row-major: ties go to the first
    if len(cells):
        d = np.linalg.norm(grid.center_of(cells) - p, axis=1)
        k = int(np.argmin(d))
        if d[k] <= radius:
            return int(cells[k, 0]), int(cells[k, 1])
    raise UserError(f"{what} ({p[0]:.2f}, {p[1]:.2f}) m is inside or against furniture or a wall: "
                    f"no walkable floor within {radius:g} m.")


def _point(ps: PlanningScene, xy, what: str, radius: float) -> np.ndarray:
    """`xy` as a (2,) array, or a UserError when it is not a point on (or within `radius` of) the floor."""
    p = np.asarray(xy, np.float64).reshape(-1)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise UserError(f"{what} must be a finite point (x, y) in metres, got {xy!r}.")
    lo = ps.grid.origin
    hi = lo + np.array(ps.grid.shape[::-1]) * ps.grid.cell
    if np.any(p < lo - radius) or np.any(p > hi + radius):
        raise UserError(f"{what} ({p[0]:.2f}, {p[1]:.2f}) m lies outside the scene's floor "
                        f"(x {lo[0]:.2f} to {hi[0]:.2f}, y {lo[1]:.2f} to {hi[1]:.2f} m).")
    return p


def plan_path(ps: PlanningScene, start_xy, goal_xy, feasibility: np.ndarray | None = None,
              weight: float = DEFAULT_WEIGHT, constraints: Sequence[Constraint] = (),
              spacing: float = 0.05) -> PlannedPath:
    """One path from world point `start_xy` to `goal_xy` (each snapped to walkable floor within
    SNAP_RADIUS) on `feasibility` (R, C, 8) m values (None: standard A*), respecting `constraints`."""
    return plan_paths(ps, start_xy, goal_xy, [feasibility], weight, constraints, spacing)[0]


def plan_paths(ps: PlanningScene, start_xy, goal_xy, feasibilities: Sequence[np.ndarray | None],
               weight: float = DEFAULT_WEIGHT, constraints: Sequence[Constraint] = (),
               spacing: float = 0.05) -> list[PlannedPath]:
    """`plan_path` for each of K feasibility maps (e.g. K mapper samples), sharing the snapping and
    constraint work."""
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    walk, _ = apply_constraints(ps.walkable, None, constraints)
    blocked = union(walk.shape, constraints, "block")
    avoid = union(walk.shape, constraints, "avoid")
    start = _end(ps, walk, blocked, start_xy, "start")
    goal = _end(ps, walk, blocked, goal_xy, "goal")
    out = []
    for feasibility in feasibilities:
        _, feas = apply_constraints(ps.walkable, feasibility, constraints)
        try:
            path = astar(walk, start, goal, feas, weight, avoid=avoid if avoid.any() else None,
                         avoid_weight=avoid_weight(weight))
        except Unreachable:
            raise _unreachable(ps, walk, blocked, start, goal) from None
        points = _smooth(ps, walk, avoid, path.cells, spacing)
        out.append(PlannedPath(path.cells, points, path.cost, polyline_length(points)))
    return out


def _end(ps: PlanningScene, walk: np.ndarray, blocked: np.ndarray, xy, what: str) -> tuple[int, int]:
    """Snap a path end; an end the user painted over with a block mask is their mistake, not snapped off."""
    x, y = _point(ps, xy, what, SNAP_RADIUS)
    i, j = np.floor((np.array([y, x]) - ps.grid.origin[::-1]) / ps.grid.cell).astype(int)
    if 0 <= i < blocked.shape[0] and 0 <= j < blocked.shape[1] and blocked[i, j]:
        raise UserError(f"{what} ({x:.2f}, {y:.2f}) m lies in a blocked region of the constraint mask.")
    return snap(ps, (x, y), what=what, walkable_mask=walk)


def _unreachable(ps: PlanningScene, walk: np.ndarray, blocked: np.ndarray, start, goal) -> Unreachable:
    (sx, sy), (gx, gy) = ps.grid.center_of(np.array(start)), ps.grid.center_of(np.array(goal))
    why = "it lies in a different walkable region"
    if blocked.any():
        try:
            astar(ps.walkable, start, goal)
            why = "the block mask cuts it off"
        except Unreachable:
            pass
    return Unreachable(f"goal ({gx:.2f}, {gy:.2f}) m (cell {tuple(goal)}) cannot be reached from the start "
                       f"({sx:.2f}, {sy:.2f}) m (cell {tuple(start)}): {why}.")


def _smooth(ps: PlanningScene, walk: np.ndarray, avoid: np.ndarray, cells: np.ndarray, spacing: float) -> np.ndarray:
    """The grid path as a natural polyline that stays on the cells the search could use (and off
    avoided cells the path itself kept off) and keeps the body cylinder off the scene."""
    ctx = ps.smoothing
    keep = walk & ~(avoid & ~_on(cells, walk.shape))
    if not np.array_equal(keep, ctx.mask):
        ctx = replace(ctx, mask=keep, clear=distance_field(keep, ps.grid))
    if spacing != ctx.config.spacing:
        ctx = replace(ctx, config=replace(ctx.config, spacing=spacing))
    # The spline may cut clear_tolerance below the path's own margin; on a path squeezed through a
    # one-cell gap (strong noise does that) that can bring the body onto furniture, so the second try
    # keeps the path's margin. natural_polyline's string-pulled fallback is checked every 1/8 cell
    # only, so a point between two checks could also clip a corner. The cell path itself always fits.
    for tolerance in (ctx.config.clear_tolerance, 0.0):
        attempt = replace(ctx, config=replace(ctx.config, clear_tolerance=tolerance))
        points, _ = natural_polyline(attempt, cells, PULL_CLEARANCE, PULL_DEVIATION)
        if in_walkable(keep, ps.grid, points).all() and _body_fits(ps, points):
            return points
    return resample(ps.grid.center_of(cells), spacing)


def _body_fits(ps: PlanningScene, points: np.ndarray) -> bool:
    """The body cylinder keeps off the scene along `points` (the test Table 2 counts collisions by)."""
    return bool(cylinder_clearance(ps.queries, ps.floorless, points, ps.body).min()
                >= ps.body.radius - CYLINDER_TOLERANCE)


def _on(cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    out = np.zeros(shape, bool)
    out[cells[:, 0], cells[:, 1]] = True
    return out

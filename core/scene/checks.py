"""What makes a room usable by the method: no overlapping furniture, doorways joined by walkable
floor, every seat reachable. The generator rejects layouts that fail, and the tests assert it."""

from __future__ import annotations

import numpy as np

from core.scene.grid import FloorGrid, components, walkable
from core.scene.queries import SceneQueries
from core.scene.scene import Scene

REACH = 0.6  # a person standing this close to a seat's footprint can sit on it


def overlapping_objects(scene: Scene, tolerance: float = 1e-3) -> list[tuple[str, str]]:
    """Pairs of objects whose floor footprints overlap by more than `tolerance` metres."""
    fp = np.array([o.footprint for o in scene.objects]).reshape(-1, 2, 2)
    lo = np.maximum(fp[:, None, 0], fp[None, :, 0])
    hi = np.minimum(fp[:, None, 1], fp[None, :, 1])
    both = np.all(hi - lo > tolerance, axis=-1)
    i, j = np.nonzero(np.triu(both, k=1))
    return [(scene.objects[a].name, scene.objects[b].name) for a, b in zip(i, j)]


def _rect_distance(points: np.ndarray, rect: np.ndarray) -> np.ndarray:
    """Distance from (N, 2) points to an axis-aligned (2, 2) rectangle (0 inside)."""
    gap = np.maximum(rect[0] - points, 0) + np.maximum(points - rect[1], 0)
    return np.linalg.norm(gap, axis=-1)


def room_problems(scene: Scene, q: SceneQueries | None = None, cell: float = 0.1) -> list[str]:
    """Human-readable problems; an empty list means the room is fit for anchors and paths."""
    q = q or SceneQueries(scene)
    problems = [f"{a} overlaps {b}" for a, b in overlapping_objects(scene)]
    grid = FloorGrid.for_scene(scene, cell)
    comp, _ = components(walkable(q, grid))
    centers = grid.centers()
    door_comps = []
    for k, door in enumerate(scene.doors):
        i, j = grid.cell_of(door.center + door.normal * 0.35)
        window = comp[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2]
        door_comps.append(int(window.max()))
        if window.max() == 0:
            problems.append(f"door {k + 1} has no walkable floor inside it")
    main = door_comps[0] if door_comps and door_comps[0] else int(np.bincount(comp.ravel())[1:].argmax() + 1)
    if len({c for c in door_comps if c}) > 1:
        problems.append("the doorways are not joined by walkable floor")
    free = centers[comp == main]
    for seat in scene.seats():
        if not len(free) or _rect_distance(free, seat.footprint).min() > REACH:
            problems.append(f"{seat.name} cannot be reached on foot")
    return problems

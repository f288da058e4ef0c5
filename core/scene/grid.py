"""The floor grid every stage shares (anchor cells, path cells), its height map and walkability.

Cells are indexed (row, col) = (i, j) with i along +y and j along +x; cell (0, 0) has its lower
corner at `origin`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from core.scene.queries import SceneQueries
from core.scene.scene import Scene


@dataclass(frozen=True)
class FloorGrid:
    origin: np.ndarray  # (2,) x, y of the grid's lower-left corner
    cell: float  # metres
    shape: tuple[int, int]  # (rows along y, cols along x)

    @classmethod
    def for_scene(cls, scene: Scene, cell: float = 0.1) -> "FloorGrid":
        lo, hi = scene.bounds[0, :2], scene.bounds[1, :2]
        shape = tuple(int(n) for n in np.ceil((hi - lo) / cell).astype(int)[::-1])
        return cls(lo.astype(np.float64), float(cell), shape)

    def centers(self) -> np.ndarray:
        """(rows, cols, 2) x, y of every cell centre."""
        ys = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.cell
        xs = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.cell
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) points -> (..., 2) integer (i, j), clipped to the grid."""
        ij = np.floor((np.asarray(xy)[..., ::-1] - self.origin[::-1]) / self.cell).astype(int)
        return np.clip(ij, 0, np.array(self.shape) - 1)

    def center_of(self, ij: np.ndarray) -> np.ndarray:
        """(..., 2) integer (i, j) -> (..., 2) x, y of those cell centres."""
        return self.origin + (np.asarray(ij)[..., ::-1] + 0.5) * self.cell

    def refined(self, factor: int) -> "FloorGrid":
        return FloorGrid(self.origin, self.cell / factor, (self.shape[0] * factor, self.shape[1] * factor))


@dataclass(frozen=True)
class HumanCylinder:
    """The space a walking person needs (r ~ 0.2-0.25 m, 1.7 m tall, feet clear 0.1 m)."""

    radius: float = 0.22
    z_bottom: float = 0.1
    z_top: float = 1.7


@dataclass(frozen=True)
class HeightMap:
    height: np.ndarray  # (rows, cols) top of the highest surface below `z_max`, NaN where none
    label: np.ndarray  # (rows, cols) mpcat40 class of that surface, 0 where none


def height_map(q: SceneQueries, grid: FloorGrid, z_max: float = 2.2) -> HeightMap:
    """Highest support surface under each cell centre (a downward ray from `z_max`).

    `z_max` sits below typical ceilings so scans with a ceiling still report their furniture.
    """
    xy = grid.centers().reshape(-1, 2)
    origins = np.column_stack([xy, np.full(len(xy), z_max)])
    hits = q.cast(origins, np.tile([0.0, 0.0, -1.0], (len(xy), 1)))
    height = np.where(np.isfinite(hits.t), z_max - hits.t, np.nan).astype(np.float32)
    return HeightMap(height.reshape(grid.shape), hits.label.reshape(grid.shape))


def walkable(q: SceneQueries, grid: FloorGrid, body: HumanCylinder = HumanCylinder(),
             floor_tolerance: float = 0.05, oversample: int = 5) -> np.ndarray:
    """(rows, cols) bool: a standing person centred on the cell touches nothing and has floor underfoot.

    Obstacles between the cylinder's bottom and top are rasterised on a grid `oversample` times finer
    (a vertical ray through the band, plus an inside test at its top for columns inside a solid),
    then the free cells are those farther than the radius from every obstacle (an exact Euclidean
    distance transform), so the test is a true cylinder, not a set of spheres.
    """
    if oversample % 2 == 0:
        raise ValueError("oversample must be odd so a fine cell is centred on each grid cell")
    fine = grid.refined(oversample)
    xy = fine.centers().reshape(-1, 2)
    n = len(xy)
    band = body.z_top - body.z_bottom
    top = np.column_stack([xy, np.full(n, body.z_top)])
    hits = q.cast(top, np.tile([0.0, 0.0, -1.0], (n, 1)))
    blocked = (hits.t < band) | q.occupancy(top)
    # Support: the first surface below the band must be the floor (z ~ 0).
    low = np.column_stack([xy, np.full(n, body.z_bottom)])
    down = q.cast(low, np.tile([0.0, 0.0, -1.0], (n, 1)))
    support = np.abs(body.z_bottom - down.t) <= floor_tolerance + 1e-4  # hit distances are float32
    blocked, support = blocked.reshape(fine.shape), support.reshape(fine.shape)
    clearance = ndimage.distance_transform_edt(~blocked) * fine.cell if blocked.any() else np.full(fine.shape, np.inf)
    centre = (slice(oversample // 2, None, oversample),) * 2  # the fine cell centred on each grid cell
    # Only fine-cell centres are tested, so an obstacle may reach up to one fine cell past the last
    # blocked centre along each axis: a diagonal of 1.42 fine cells at a corner.
    free = clearance[centre] - fine.cell * 1.42 >= body.radius
    return free & support[centre]


def components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components of a cell mask: (labels, count), label 0 = outside the mask."""
    return ndimage.label(mask, structure=np.ones((3, 3), bool))

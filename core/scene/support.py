"""What holds a body up, seen from above: the floor's top surface as a height field, and the scene's
signed distance for everything thick.

A signed distance alone cannot say how deep a point is under a thin surface: 10 cm under a 5 cm floor
slab it reads as outside. Measured from above, the floor counts whatever its thickness: a point under
its top surface is that far under the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch

from core.scene.scene import Scene
from core.scene.sdf_grid import SDFGrid


@dataclass(frozen=True)
class Support:
    """The floor's top surface as a height field (NaN where there is no floor) and the scene's SDF."""

    floor: np.ndarray  # (rows, cols) metres
    origin: np.ndarray  # (2,) world xy of cell (0, 0)'s centre
    cell: float
    sdf: SDFGrid | None = None

    @classmethod
    def flat(cls, height: float = 0.0) -> "Support":
        """An endless floor at `height` and nothing else (the real clips)."""
        return cls(np.full((1, 1), height, np.float32), np.zeros(2), math.inf)

    @classmethod
    def of_scene(cls, scene: Scene, sdf: SDFGrid | None, cell: float = 0.05) -> "Support":
        """The floor's top under every cell, from rays cast down onto the floor's triangles alone (what
        stands on the floor does not hide it), with `sdf` for everything else."""
        import open3d as o3d

        from core.scene import labels as L
        from core.scene.queries import raycaster

        lo, hi = scene.bounds[:, :2]
        shape = np.maximum(np.ceil((hi - lo) / cell).astype(int) + 1, 1)
        xy = np.stack(np.meshgrid(lo[0] + cell * np.arange(shape[0]), lo[1] + cell * np.arange(shape[1]),
                                  indexing="ij"), -1).reshape(-1, 2)
        floor = np.full(len(xy), np.nan, np.float32)
        faces = scene.faces[scene.face_labels == L.FLOOR]
        if len(faces):
            top = float(scene.bounds[1, 2]) + 1.0
            rays = np.column_stack([xy, np.full(len(xy), top), np.zeros((len(xy), 2)), -np.ones(len(xy))])
            t = raycaster(scene.vertices, faces).cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
            floor = np.where(np.isfinite(t), top - t, np.nan).astype(np.float32)
        return cls(floor.reshape(shape), lo.astype(float), cell, sdf)

    def floor_at(self, xy: np.ndarray) -> np.ndarray:
        """(...) floor top under (..., 2) points, NaN where there is none."""
        return self._floor_at(torch.from_numpy(np.asarray(xy, np.float32))).numpy()

    @cached_property
    def _padded(self) -> torch.Tensor:
        """The floor with a rim of NaN cells, so every lookup outside it lands on "no floor"."""
        return torch.nn.functional.pad(torch.from_numpy(self.floor), (1, 1, 1, 1), value=float("nan"))

    def _floor_at(self, xy: torch.Tensor) -> torch.Tensor:
        if not math.isfinite(self.cell):
            return torch.full(xy.shape[:-1], float(self.floor[0, 0]), dtype=xy.dtype)
        rows, cols = self.floor.shape
        f = (xy.detach() - torch.from_numpy(self.origin).to(xy.dtype)) / self.cell + 1.0
        i = f[..., 0].round().clamp(0, rows + 1).long()
        j = f[..., 1].round().clamp(0, cols + 1).long()
        return self._padded.to(xy.dtype)[i, j]

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) world points -> (...) signed distance seen from above, negative inside: the scene's
        SDF, or the height over the floor's top where that is less (under the floor, minus the depth
        whatever the slab's thickness). Differentiable in the points, like SDFGrid."""
        if self.sdf is not None:
            return self._field(points)
        over_floor = points[..., 2] - self._floor_at(points[..., :2])
        return torch.where(torch.isnan(over_floor), torch.full_like(over_floor, float("inf")), over_floor)

    @cached_property
    def _field(self) -> SDFGrid:
        """Both in one volume on the SDF's voxels: the height over the floor is linear in z, so the
        volume's trilinear lookup gives it exactly (to the SDF's depth range), in one lookup."""
        sdf = self.sdf
        nx, ny, nz = sdf.values.shape
        axes = [sdf.origin[i].item() + sdf.voxel * np.arange(n) for i, n in enumerate((nx, ny, nz))]
        xy = np.stack(np.meshgrid(axes[0], axes[1], indexing="ij"), -1)
        floor = self.floor_at(xy)  # (nx, ny)
        over = np.where(np.isnan(floor)[..., None], np.inf, axes[2][None, None, :] - floor[..., None])
        values = torch.minimum(sdf.values, torch.from_numpy(over.astype(np.float32)))
        return SDFGrid(sdf.origin, sdf.voxel, values)

    def height_over(self, points: np.ndarray, reach: float = 1.0, step: float = 0.01) -> np.ndarray:
        """(...) metres each of (..., 3) points is above the first surface straight under it (what could hold
        it up), up to `reach`; 0 inside something. Traced down in steps of the distance to the nearest surface
        (never through one), at least `step`: a point beside a sofa's back is near the back but far above the
        floor it would fall to."""
        with torch.no_grad():
            p = torch.from_numpy(np.asarray(points, np.float32)).clone()
            top = p[..., 2].clone()
            for _ in range(int(np.ceil(reach / step))):
                gap = self(p)
                done = gap <= step / 2
                if bool(done.all()) or bool((top - p[..., 2] >= reach).all()):
                    break
                p[..., 2] -= torch.where(done, torch.zeros_like(gap), gap.clamp(min=step))
            return np.clip((top - p[..., 2]).numpy(), 0.0, reach)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """(...) metres each of (..., 3) points is under what supports it (0 when it is not)."""
        with torch.no_grad():
            return np.maximum(-self(torch.from_numpy(np.asarray(points, np.float32))).numpy(), 0.0)

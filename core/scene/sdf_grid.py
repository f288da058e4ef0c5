"""A dense signed-distance volume of a scene, sampled by trilinear interpolation in torch.

Scoring thousands of candidate placements touches tens of millions of body points; exact queries
(core.scene.queries) cost about a microsecond each, a lookup in this volume a few nanoseconds, and
the lookup is differentiable, which the post-optimisation needs (as POSA precomputes its SDF grids).
Outside the volume the distance is clamped to its border value, i.e. "far from everything".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from core.scene.queries import SceneQueries


@dataclass(frozen=True)
class SDFGrid:
    origin: torch.Tensor  # (3,) world position of voxel (0, 0, 0)'s centre
    voxel: float  # metres
    values: torch.Tensor  # (nx, ny, nz) float32 signed distance at voxel centres

    @classmethod
    def build(cls, q: SceneQueries, voxel: float = 0.04, z_range: tuple[float, float] = (-0.1, 2.2),
              margin: float = 0.2) -> "SDFGrid":
        lo, hi = q.scene.bounds
        lo = np.array([lo[0] - margin, lo[1] - margin, z_range[0]])
        hi = np.array([hi[0] + margin, hi[1] + margin, z_range[1]])
        shape = np.ceil((hi - lo) / voxel).astype(int) + 1
        axes = [lo[i] + voxel * np.arange(shape[i]) for i in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).astype(np.float32)
        values = q.signed_distance(pts).astype(np.float32)
        return cls(torch.tensor(lo, dtype=torch.float32), float(voxel), torch.from_numpy(values))

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) world points -> (...) signed distance, differentiable in the points."""
        size = torch.tensor(self.values.shape, dtype=points.dtype)
        u = ((points - self.origin.to(points)) / self.voxel).clamp(min=torch.zeros(3), max=size - 1)
        i0 = u.floor().long().clamp(max=(size - 2).long())
        f = u - i0
        v = self.values
        out = 0.0
        for dx in (0, 1):
            wx = f[..., 0] if dx else 1 - f[..., 0]
            for dy in (0, 1):
                wy = f[..., 1] if dy else 1 - f[..., 1]
                for dz in (0, 1):
                    wz = f[..., 2] if dz else 1 - f[..., 2]
                    out = out + wx * wy * wz * v[i0[..., 0] + dx, i0[..., 1] + dy, i0[..., 2] + dz]
        return out

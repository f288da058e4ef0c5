"""A dense signed-distance volume of a scene, sampled by trilinear interpolation in torch.

Scoring thousands of candidate placements touches tens of millions of body points; exact queries
(core.scene.queries) cost about a microsecond each, a lookup in this volume under 0.1 µs, and
the lookup is differentiable, which the post-optimisation needs (as POSA precomputes its SDF grids).
Outside the volume the distance is clamped to its border value, i.e. "far from everything".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch
import torch.nn.functional as F

from core.scene.queries import SceneQueries


# What the clean-up and scoring read: (..., 3) world points -> (...) signed distance, differentiable in the
# points (an SDFGrid, or a core.scene.support.Support that adds the floor seen from above).
Field = Callable[[torch.Tensor], torch.Tensor]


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

    @cached_property
    def _volume(self) -> torch.Tensor:
        # grid_sample wants a contiguous (1, 1, D, H, W) input; a permuted view would be copied per call.
        return self.values.permute(2, 1, 0).contiguous()[None, None]

    @cached_property
    def _scale(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Affine map from world points to grid_sample's [-1, 1] coordinates: norm = p * a + b."""
        size = torch.tensor(self.values.shape, dtype=torch.float32)
        a = 2 / (self.voxel * (size - 1))
        return a, -1 - self.origin * a

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) world points -> (...) signed distance, differentiable in the points."""
        a, b = self._scale
        norm = points.reshape(1, 1, 1, -1, 3) * a.to(points) + b.to(points)  # (x, y, z) = (W, H, D)
        out = F.grid_sample(self._volume.to(points.dtype), norm, mode="bilinear", padding_mode="border",
                            align_corners=True)
        return out.reshape(points.shape[:-1])

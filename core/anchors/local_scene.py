"""The scene around a candidate anchor as a small point cloud in the anchor's own frame.

The PlaceRefiner reads the local scene through a PointNet, as the paper does: points sampled on the
scene's surfaces (area-weighted, a fixed seed so features are reproducible), those within `radius`
of the anchor turned into its frame (x forward), each with a flag saying whether its surface is one
the action may rest on. Being relative to the anchor, the feature is the same wherever the room is.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from core.data.actions import ACTION_TABLE
from core.scene import labels as L
from core.scene.scene import Scene

POINT_FEATURES = 4  # x, y, z in the anchor frame, on-an-allowed-surface flag


@dataclass(frozen=True)
class ScenePoints:
    points: np.ndarray  # (P, 3)
    labels: np.ndarray  # (P,) mpcat40 ids

    @classmethod
    def sample(cls, scene: Scene, density: float = 400.0, seed: int = 0) -> "ScenePoints":
        """About `density` points per square metre of surface (walls and ceiling left out)."""
        v, f = scene.vertices.astype(np.float64), scene.faces
        lab = scene.labels[f[:, 0]]
        keep = ~np.isin(lab, [L.WALL, L.CEILING])
        v0, v1, v2 = (v[f[keep, k]] for k in range(3))
        area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
        rng = np.random.default_rng(seed)
        n = max(int(area.sum() * density), 1)
        tri = rng.choice(len(area), size=n, p=area / area.sum())
        a, b = rng.random((2, n, 1))
        flip = (a + b) > 1  # fold the square onto the triangle for uniform barycentric samples
        a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
        pts = v0[tri] + a * (v1[tri] - v0[tri]) + b * (v2[tri] - v0[tri])
        return cls(pts.astype(np.float32), lab[keep][tri])

    @cached_property
    def tree(self) -> cKDTree:
        return cKDTree(self.points[:, :2])


def local_patches(sp: ScenePoints, action: str, xy: np.ndarray, yaw: np.ndarray, n: int = 128,
                  radius: float = 1.0, seed: int = 0) -> np.ndarray:
    """(N, n, POINT_FEATURES) points within `radius` (horizontally) of each anchor, in its frame.

    Fewer than `n` points nearby are repeated; none at all (an anchor in the void) gives zeros."""
    allowed = np.isin(sp.labels, [L.ID[c] for c in ACTION_TABLE[action]["support"]])
    rng = np.random.default_rng(seed)
    out = np.zeros((len(xy), n, POINT_FEATURES), np.float32)
    for k, near in enumerate(sp.tree.query_ball_point(np.asarray(xy), radius)):
        if not near:
            continue
        pick = np.asarray(near)[rng.choice(len(near), size=n, replace=len(near) < n)]
        d = sp.points[pick, :2] - xy[k]
        c, s = np.cos(yaw[k]), np.sin(yaw[k])
        out[k, :, 0] = c * d[:, 0] + s * d[:, 1]
        out[k, :, 1] = -s * d[:, 0] + c * d[:, 1]
        out[k, :, 2] = sp.points[pick, 2]
        out[k, :, 3] = allowed[pick]
    return out

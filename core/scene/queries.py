"""Batched geometric queries on a scene: signed distance, occupancy and labelled ray hits (open3d).

Signed distance is positive outside geometry and negative inside. With a watertight `Scene.solid`
the sign comes from open3d's ray-parity occupancy; on an open surface (a scan) parity means nothing,
so the sign comes from the normal of the closest triangle instead (inside = behind the surface).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from core.scene.scene import Scene

# Inside/outside by ray parity, along fixed generic directions (fixed keeps results bit-reproducible).
# A ray that grazes an edge miscounts, so two rays vote and a third breaks ties. open3d's own
# `nsamples=3` vote was seen to flip whole patches of free space near doorways.
_PARITY_DIRS = np.array([[0.5377, 0.2316, 0.8103], [-0.6623, 0.7071, -0.2477], [0.1299, -0.9342, 0.3322]])
_PARITY_DIRS = (_PARITY_DIRS / np.linalg.norm(_PARITY_DIRS, axis=1, keepdims=True)).astype(np.float32)


@dataclass(frozen=True)
class RayHits:
    t: np.ndarray  # (N,) distance along the unit direction, inf where nothing was hit
    face: np.ndarray  # (N,) triangle index into the scene's display mesh, -1 where nothing was hit
    label: np.ndarray  # (N,) mpcat40 class of the hit triangle, 0 (void) where nothing was hit


def raycaster(vertices: np.ndarray, faces: np.ndarray) -> o3d.t.geometry.RaycastingScene:
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
                     o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    return rc


def _points(points: np.ndarray) -> o3d.core.Tensor:
    p = np.ascontiguousarray(np.asarray(points, np.float32).reshape(-1, 3))
    return o3d.core.Tensor(p)


class SceneQueries:
    """Distance, occupancy and ray queries for one scene; build once, query many times."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self._surface = raycaster(scene.vertices, scene.faces)
        self.watertight = scene.solid is not None
        self._solid = raycaster(*scene.solid) if self.watertight else self._surface
        self._face_labels = scene.face_labels
        v, f = scene.vertices.astype(np.float64), scene.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        self._face_normals = (n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)).astype(np.float32)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (...) metres, negative inside geometry."""
        shape = np.shape(points)[:-1]
        q = _points(points)
        if not self.watertight:
            return self._signed_by_normal(q).reshape(shape)
        d = self._solid.compute_distance(q).numpy()
        return np.where(self._inside(q.numpy()), -d, d).reshape(shape)

    def occupancy(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (...) bool, True inside geometry."""
        shape = np.shape(points)[:-1]
        q = _points(points)
        occ = self._inside(q.numpy()) if self.watertight else self._signed_by_normal(q) < 0
        return occ.reshape(shape)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (...) unsigned distance to the nearest surface."""
        shape = np.shape(points)[:-1]
        return self._solid.compute_distance(_points(points)).numpy().reshape(shape)

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> RayHits:
        """First hits on the labelled display mesh for (N, 3) origins and (N, 3) unit directions."""
        rays = np.concatenate([np.asarray(origins, np.float32).reshape(-1, 3),
                               np.asarray(directions, np.float32).reshape(-1, 3)], axis=1)
        out = self._surface.cast_rays(o3d.core.Tensor(rays))
        t = out["t_hit"].numpy()
        face = out["primitive_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t)
        face = np.where(hit, face, -1)
        label = np.where(hit, self._face_labels[np.maximum(face, 0)], 0).astype(np.uint8)
        return RayHits(t, face, label)

    def _odd_crossings(self, p: np.ndarray, direction: np.ndarray) -> np.ndarray:
        rays = np.empty((len(p), 6), np.float32)
        rays[:, :3], rays[:, 3:] = p, direction
        return self._solid.count_intersections(o3d.core.Tensor(rays)).numpy() % 2 == 1

    def _inside(self, p: np.ndarray) -> np.ndarray:
        first, second = (self._odd_crossings(p, d) for d in _PARITY_DIRS[:2])
        tie = np.flatnonzero(first != second)
        first[tie] = self._odd_crossings(p[tie], _PARITY_DIRS[2])
        return first

    def _signed_by_normal(self, q: o3d.core.Tensor) -> np.ndarray:
        res = self._surface.compute_closest_points(q)
        closest, prim = res["points"].numpy(), res["primitive_ids"].numpy().astype(np.int64)
        offset = q.numpy() - closest
        dist = np.linalg.norm(offset, axis=1)
        side = np.einsum("ij,ij->i", offset, self._face_normals[prim])
        return np.where(side < 0, -dist, dist).astype(np.float32)

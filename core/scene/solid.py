"""A watertight solid for signed-distance queries, made from a mesh built of closed parts.

Ray-parity inside/outside tests break where closed parts overlap or share faces (a chair leg on the
floor, a wall on the floor slab): the shared face is crossed twice. The boolean union of the parts has
no inner faces, so parity is exact again.
"""

from __future__ import annotations

import numpy as np
import trimesh


def make_solid(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Union of the mesh's connected components when every one of them is closed, else None.

    None means the mesh is (partly) an open surface, e.g. a scan; queries then take the sign from
    the surface normal instead.
    """
    # No vertex merging: a chair leg's corner touching the seat's would fuse two closed boxes into one
    # non-manifold part.
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if not mesh.is_watertight:  # an open edge anywhere: some component is open; skip the costly split
        return None
    parts = mesh.split(only_watertight=False)
    if len(parts) == 0 or not all(p.is_watertight and p.is_volume for p in parts):
        return None
    union = parts[0] if len(parts) == 1 else trimesh.boolean.union(list(parts), engine="manifold")
    return np.asarray(union.vertices, np.float32), np.asarray(union.faces, np.int32)


def union_parts(parts: list[trimesh.Trimesh]) -> tuple[np.ndarray, np.ndarray]:
    """Union of closed parts the caller built (procedural rooms), skipping the component split."""
    union = trimesh.boolean.union(parts, engine="manifold")
    return np.asarray(union.vertices, np.float32), np.asarray(union.faces, np.int32)

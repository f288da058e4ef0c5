"""Small meshes the scene tests build in the world frame (Z up, metres)."""

import numpy as np
import trimesh


def quad(corner, u, v, facing) -> trimesh.Trimesh:
    """A rectangle corner + [0, u] x [0, v], wound so its normal points along `facing`."""
    corner, u, v = (np.asarray(a, float) for a in (corner, u, v))
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    if np.dot(np.cross(u, v), facing) < 0:
        faces = faces[:, ::-1]
    return trimesh.Trimesh([corner, corner + u, corner + u + v, corner + v], faces, process=False)

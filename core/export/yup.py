"""A motion in the Y-up world of BVH and glTF, where SMPL's body axes are the world's axes.

The project's Z-up world relates to SMPL's body axes by SMPL_TO_WORLD (C). Taking the Y-up world as
C^T of the Z-up one makes the T-pose's joint frames the identity, so every local joint rotation is
exported unchanged and only the root (position and orientation) is turned.
"""

from __future__ import annotations

import numpy as np
import torch

from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from core.body.skeleton import SMPL_TO_WORLD
from core.data.motion import Motion

YUP_FROM_ZUP: np.ndarray = SMPL_TO_WORLD.T.double().numpy()


def motion_to_yup(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) pelvis positions and (T, 22, 3, 3) rotations (root in the Y-up world), float64."""
    rot = axis_angle_to_matrix(torch.from_numpy(motion.rotations.astype(np.float64))).numpy()
    rot[:, 0] = YUP_FROM_ZUP @ rot[:, 0]
    return motion.trans.astype(np.float64) @ YUP_FROM_ZUP.T, rot


def motion_from_yup(trans: np.ndarray, rotations: np.ndarray, fps: float) -> Motion:
    """The inverse of `motion_to_yup`."""
    rot = np.array(rotations, dtype=np.float64)
    rot[:, 0] = YUP_FROM_ZUP.T @ rot[:, 0]
    aa = matrix_to_axis_angle(torch.from_numpy(rot)).numpy()
    return Motion(np.asarray(trans, np.float64) @ YUP_FROM_ZUP, aa, fps)

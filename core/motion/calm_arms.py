"""Taking the whip out of the network's arms.

The motion CVAE now and then flings a hand through a few frames at 5-7 m/s (a person's wrist swings at
about 2.3x the pelvis speed walking, under 3 m/s), which reads as a pop in any viewer. Where an elbow or
wrist moves faster than a limit, the arm's own rotations (shoulder, elbow, wrist) are eased towards their
average over the neighbouring frames, and only there: the rest of the motion, the trunk and the legs are
left as the network made them. The collar stays too, so the shoulder does not shrug.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from scipy.ndimage import binary_dilation, gaussian_filter1d

from core.body.anny_body import anny_body
from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from core.body.skeleton import INDEX
from core.data.motion import Motion

TURNING = {side: [INDEX[f"{side}_{j}"] for j in ("shoulder", "elbow", "wrist")] for side in ("left", "right")}
MOVING = {side: [INDEX[f"{side}_{j}"] for j in ("elbow", "wrist")] for side in ("left", "right")}
EASE = 4  # frames either side of a fast one that are eased too, so the calming blends in


def _rotations(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the nearest rotations to matrices m (an average of rotations is not one)."""
    u, _, vt = np.linalg.svd(m)
    u[..., :, -1] *= np.sign(np.linalg.det(u @ vt))[..., None]
    return u @ vt


def _fast(joints: np.ndarray, limit: float, fps: float) -> np.ndarray:
    """(T,) frames in which any of the (T, J, 3) joints moves faster than `limit` m/s; never the end frames."""
    speed = np.zeros(len(joints))
    speed[1:] = np.linalg.norm(np.diff(joints, axis=0), axis=-1).max(1) * fps
    fast = speed > limit
    fast[[0, -1]] = False
    return fast


def calm_arms(motion: Motion, limit: float = 4.0, sigma: float = 3.0, passes: int = 3) -> Motion:
    """`motion` with each arm that moves an elbow or wrist faster than `limit` m/s eased, around those
    frames, towards its rotations averaged over `sigma` frames (a Gaussian), a few `passes` while any is
    still too fast. The first and last frames (the anchors) stay as they are."""
    skeleton = anny_body().skeleton(motion.phenotype)
    rot = axis_angle_to_matrix(torch.from_numpy(motion.rotations).double()).numpy()
    trans = torch.from_numpy(motion.trans.astype(np.float64))
    changed = np.zeros(motion.rotations.shape[:2], bool)
    for _ in range(passes):
        joints = skeleton.forward_kinematics(trans, torch.from_numpy(rot))[0].numpy()
        calmed = False
        for side, chain in TURNING.items():
            fast = _fast(joints[:, MOVING[side]], limit, motion.fps)
            if not fast.any():
                continue
            calmed = True
            near = binary_dilation(fast, iterations=EASE).astype(float)
            weight = np.clip(2 * gaussian_filter1d(near, EASE / 2), 0, 1)
            weight[[0, -1]] = 0.0
            eased = weight > 0
            w = weight[eased, None, None]
            for k in chain:
                average = gaussian_filter1d(rot[:, k], sigma, axis=0, mode="nearest")[eased]
                rot[eased, k] = _rotations((1 - w) * rot[eased, k] + w * _rotations(average))
                changed[eased, k] = True
        if not calmed:
            break
    rotations = motion.rotations.copy()  # what was not eased stays exactly as the network made it
    rotations[changed] = matrix_to_axis_angle(torch.from_numpy(rot[changed])).numpy()
    return replace(motion, rotations=rotations)

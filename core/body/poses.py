"""A few hand-written SMPL-22 poses (axis-angle in SMPL body axes: x left, y up, z forward).

They are reference points for pictures and tests, not training data (core.data makes that).
Signs: hip flexion is -x, knee flexion +x, lowering the left arm is -z about the shoulder, left
elbow flexion (forearm forward) is -y; the right side mirrors y and z.
"""

from __future__ import annotations

import math

import torch

from core.body.model import Pose
from core.body.rotations import axis_angle_to_matrix
from core.body.skeleton import INDEX, NUM_JOINTS, standing_root

_D = math.pi / 180.0


def _arms(lower_deg: float, elbow_deg: float) -> dict[str, tuple[float, float, float]]:
    return {
        "left_shoulder": (0.0, 0.0, -lower_deg * _D), "right_shoulder": (0.0, 0.0, lower_deg * _D),
        "left_elbow": (0.0, -elbow_deg * _D, 0.0), "right_elbow": (0.0, elbow_deg * _D, 0.0),
    }


BODY_POSES: dict[str, dict[str, tuple[float, float, float]]] = {
    "tpose": {},
    "stand": {**_arms(75, 10), "left_hip": (0, 0, 0.03), "right_hip": (0, 0, -0.03)},
    "sit": {
        "left_hip": (-90 * _D, 0, 0.05), "right_hip": (-90 * _D, 0, -0.05),
        "left_knee": (90 * _D, 0, 0), "right_knee": (90 * _D, 0, 0),
        "spine1": (5 * _D, 0, 0), "neck": (-5 * _D, 0, 0), **_arms(70, 80),
    },
    "lie": {**_arms(80, 5), "left_knee": (8 * _D, 0, 0), "right_knee": (8 * _D, 0, 0)},
}

# Lying on the back along +x, face up: SMPL's up axis points along +x, forward along +z.
_LIE_ROOT = torch.tensor([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def named_pose(name: str, trans=(0.0, 0.0, 0.0), heading: float = -math.pi / 2) -> Pose:
    """One of BODY_POSES as a batch-of-one Pose; upright ones face `heading`, 'lie' lies along +x."""
    if name not in BODY_POSES:
        raise ValueError(f"unknown pose {name!r}; choose one of {', '.join(BODY_POSES)}")
    aa = torch.zeros(NUM_JOINTS, 3)
    for joint, value in BODY_POSES[name].items():
        aa[INDEX[joint]] = torch.tensor(value, dtype=torch.float32)
    rot = axis_angle_to_matrix(aa)
    rot[0] = _LIE_ROOT if name == "lie" else standing_root(torch.tensor(heading))
    return Pose(torch.tensor([trans], dtype=torch.float32), rot[None])

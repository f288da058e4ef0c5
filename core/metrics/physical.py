"""Physical plausibility of a motion from its SMPL-22 joints: foot skating, floor penetration, an upright trunk."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.body.skeleton import INDEX, Skeleton
from core.data.motion import Motion

FOOT_JOINTS = ("left_ankle", "right_ankle", "left_foot", "right_foot")
CONTACT_TOLERANCE = 0.02  # a foot joint this close to its flat-on-the-floor height is in stance
UPRIGHT_TILT = 35.0  # degrees from the vertical an upright trunk (standing, walking, sitting up) leans at most


@dataclass(frozen=True)
class FootReport:
    skate_mean: float  # m per frame of horizontal foot-joint motion while in stance
    skate_max: float
    stance_share: float  # share of (frame, foot joint) pairs in stance
    lowest_joint: float  # m, the lowest any joint gets (negative = below the floor)


def joints_of(motion: Motion, skeleton: Skeleton) -> np.ndarray:
    """(T, 22, 3) world joint positions."""
    pose = motion.pose()
    j, _ = skeleton.forward_kinematics(pose.trans.double(), pose.rotations.double())
    return j.numpy()


def trunk_upright(joints: np.ndarray) -> np.ndarray:
    """(T,) the trunk (pelvis to neck) of (T, 22, 3) joints within UPRIGHT_TILT degrees of the vertical."""
    trunk = joints[:, INDEX["neck"]] - joints[:, INDEX["pelvis"]]
    return trunk[:, 2] > math.cos(math.radians(UPRIGHT_TILT)) * np.linalg.norm(trunk, axis=1)


def grounded_heights(skeleton: Skeleton, pelvis_height: float) -> np.ndarray:
    """Height of each foot joint when an upright body stands flat with its pelvis at `pelvis_height`."""
    off = skeleton.offsets.double().numpy()
    chain = {"ankle": (1, 4, 7), "foot": (1, 4, 7, 10)}
    return np.array([pelvis_height + off[list(chain[j.split("_")[1]])].sum(0)[1] for j in FOOT_JOINTS])


def low_feet(joints: np.ndarray, grounded: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """(T, 4) whether each of FOOT_JOINTS is within CONTACT_TOLERANCE of its grounded height."""
    return joints[:, [INDEX[j] for j in FOOT_JOINTS], 2] - floor < grounded[None] + CONTACT_TOLERANCE


def foot_report(joints: np.ndarray, grounded: np.ndarray, floor: float = 0.0) -> FootReport:
    """Stance = a foot joint within CONTACT_TOLERANCE of its grounded height in two consecutive frames."""
    feet = joints[:, [INDEX[j] for j in FOOT_JOINTS]]  # (T, 4, 3)
    low = low_feet(joints, grounded, floor)
    stance = low[1:] & low[:-1]
    slide = np.linalg.norm(np.diff(feet[..., :2], axis=0), axis=-1)
    moved = slide[stance]
    return FootReport(float(moved.mean()) if moved.size else 0.0, float(moved.max()) if moved.size else 0.0,
                      float(stance.mean()), float(joints[..., 2].min() - floor))

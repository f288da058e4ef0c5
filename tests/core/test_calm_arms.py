"""Calming the network's arm whips: a hand flung out and back in a few frames comes down under pop speed,
and nothing else of the motion changes."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX, standing_root
from core.data.motion import Motion
from core.metrics.motion_quality import QualityBounds
from core.metrics.physical import joints_of
from core.motion.calm_arms import calm_arms

FRAMES = 60


def _whipped() -> Motion:
    """A body standing still whose right shoulder swings the arm 70 degrees out and back over frames 28-33
    (apartment, lie -> sit -> stand -> walk -> squat, seed 2, frames 744-748: the network's wrist at 7.2 m/s)."""
    rot = np.zeros((FRAMES, 22, 3))
    rot[:, 0] = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy()).as_rotvec()
    rot[28:34, INDEX["right_shoulder"]] = np.array([0.0, 0.0, 1.2])[None] * np.sin(np.linspace(0, np.pi, 6))[:, None]
    trans = np.zeros((FRAMES, 3))
    trans[:, 2] = anny_body().standing_pelvis_height()
    return Motion(trans, rot, 30.0, np.array(["stand"] * FRAMES))


def _wrist_speed(m: Motion) -> np.ndarray:
    j = joints_of(m, anny_body().skeleton())[:, INDEX["right_wrist"]]
    return np.linalg.norm(np.diff(j, axis=0), axis=-1) * m.fps


def test_a_flung_hand_comes_down_under_pop_speed_and_nothing_else_moves():
    whip = _whipped()
    assert _wrist_speed(whip).max() > 6.0
    calm = calm_arms(whip)
    assert _wrist_speed(calm).max() < QualityBounds().pop_speed, f"{_wrist_speed(calm).max():.1f} m/s"
    arm = [INDEX[f"right_{j}"] for j in ("shoulder", "elbow", "wrist")]
    others = [k for k in range(22) if k not in arm]
    assert np.array_equal(calm.rotations[:, others], whip.rotations[:, others])
    assert np.array_equal(calm.trans, whip.trans)
    far = np.r_[0:15, 47:FRAMES]  # the easing reaches a few frames either side of the whip, no further
    assert np.array_equal(calm.rotations[far], whip.rotations[far])


def test_an_arm_that_moves_at_human_speed_is_left_as_it_is():
    m = _whipped()
    m.rotations[:, INDEX["right_shoulder"]] = np.array([0.0, 0.0, 1.2]) * np.sin(np.linspace(0, np.pi, FRAMES))[:, None]
    assert _wrist_speed(m).max() < 2.0
    assert np.array_equal(calm_arms(m).rotations, m.rotations)

"""Feet over furniture stand on its top (core.motion.lift_feet)."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX, standing_root
from core.data.legik import flat_ankle_height
from core.data.motion import Motion
from core.metrics.physical import joints_of
from core.motion.lift_feet import LiftConfig, lift_feet
from core.scene.sdf_grid import SDFGrid

FRAMES = 60
TOP = 0.45  # m, the bed's top
ANKLES = [INDEX["left_ankle"], INDEX["right_ankle"]]


def _bed(lo_x: float) -> SDFGrid:
    """The floor and a bed from x = lo_x on, its top at TOP, 4 cm voxels."""
    lo = np.array([-1.0, -1.2, -0.5])
    shape = (51, 61, 76)
    p = np.stack(np.meshgrid(*(lo[i] + 0.04 * np.arange(shape[i]) for i in range(3)), indexing="ij"), -1)
    a, b = np.array([lo_x, -0.6, -0.5]), np.array([3.0, 0.6, TOP])
    q = np.abs(p - (a + b) / 2) - (b - a) / 2
    box = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)
    return SDFGrid(torch.tensor(lo, dtype=torch.float32), 0.04, torch.from_numpy(np.minimum(p[..., 2], box).astype(np.float32)))


def _standing(height: np.ndarray, x: np.ndarray) -> Motion:
    """The rest pose standing upright, its soles at `height` (T,), its pelvis at `x` (T,)."""
    rot = np.zeros((FRAMES, 22, 3))
    rot[:, 0] = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy()).as_rotvec()
    trans = np.column_stack([x, np.zeros(FRAMES), np.full(FRAMES, anny_body().standing_pelvis_height())])
    with torch.no_grad():
        sole = float(anny_body().forward(Motion(trans[[0]], rot[[0]], 30).pose(), topology="scoring").vertices[..., 2].min())
    trans[:, 2] += height - sole
    return Motion(trans, rot, 30)


def _ankles(m: Motion) -> np.ndarray:
    return joints_of(m, anny_body().skeleton())[:, ANKLES]


def test_feet_sunk_into_a_bed_from_above_stand_on_its_top():
    """A body standing on a bed sinks 20 cm into it and comes back up (the network's legs getting up from a
    bed): its ankles are raised to stand on the top, the end frames keep their legs, and nothing whips."""
    sink = 0.2 * np.sin(np.linspace(0, np.pi, FRAMES)) ** 2
    m = _standing(TOP - sink, np.full(FRAMES, 0.5))
    out = lift_feet(m, _bed(0.0))
    flat = flat_ankle_height(anny_body().skeleton(), anny_body().standing_pelvis_height())
    assert _ankles(out)[..., 2].min() >= TOP + flat - LiftConfig().sink - 0.01
    assert np.allclose(out.rotations[[0, -1]], m.rotations[[0, -1]])
    step = np.linalg.norm(np.diff(joints_of(out, anny_body().skeleton()), axis=0), axis=-1)
    assert step.max() < 0.15, f"a joint moves {step.max() * 100:.0f} cm in a frame"


def test_a_foot_that_went_in_through_a_side_is_left_alone():
    """A body walking on the floor into the side of a bed: its feet went in beside the top, not under it, and
    the way out is back (the bend-out's), not up onto the bed."""
    m = _standing(np.zeros(FRAMES), np.linspace(-0.6, 0.1, FRAMES))
    out = lift_feet(m, _bed(0.0))
    assert np.allclose(out.rotations, m.rotations)


def test_feet_over_the_floor_are_left_to_the_planting():
    m = _standing(np.full(FRAMES, -0.05), np.full(FRAMES, -0.5))
    assert lift_feet(m, _bed(0.0)) is m

"""Post-optimisation against a synthetic scene: a sinking body is pushed out, a floating one (resting or
walking) is lowered onto its support, and both ends still equal the anchors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import standing_root
from core.data.motion import Motion
from core.metrics.physical import joints_of
from core.metrics.scene_fit import scene_fit
from core.motion.encoding import PoseAnchor
from core.motion.postopt import postoptimise
from core.scene.sdf_grid import SDFGrid

FRAMES = 60


@pytest.fixture(scope="module")
def floor() -> SDFGrid:
    """A flat floor at z = 0 (signed distance = height), 4 cm voxels."""
    lo = np.array([-1.0, -1.0, -0.5])
    shape = (51, 51, 76)
    z = lo[2] + 0.04 * np.arange(shape[2])
    values = np.broadcast_to(z[None, None], shape).astype(np.float32).copy()
    return SDFGrid(torch.tensor(lo, dtype=torch.float32), 0.04, torch.from_numpy(values))


def _standing(lift: np.ndarray, action: str) -> tuple[Motion, PoseAnchor, PoseAnchor]:
    """A body standing flat on the floor, walking 0.6 m in x, lifted per frame by `lift` (m)."""
    rot = np.zeros((FRAMES, 22, 3))
    rot[:, 0] = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy()).as_rotvec()
    trans = np.zeros((FRAMES, 3))
    trans[:, 0] = np.linspace(0.0, 0.6, FRAMES)
    trans[:, 2] = anny_body().standing_pelvis_height()
    ground = Motion(trans[[0]], rot[[0]], 30)
    with torch.no_grad():  # stand the rest pose exactly on the floor
        trans[:, 2] -= float(anny_body().forward(ground.pose(), topology="scoring").vertices[..., 2].min())
    start, end = PoseAnchor(action, trans[0].copy(), rot[0]), PoseAnchor(action, trans[-1].copy(), rot[-1])
    trans[:, 2] += lift
    return Motion(trans, rot, 30, np.array([action] * FRAMES)), start, end


def _bump(height: float) -> np.ndarray:
    return height * np.sin(np.linspace(0, np.pi, FRAMES)) ** 2


def _ends_matched(out: Motion, start: PoseAnchor, end: PoseAnchor) -> bool:
    skel = anny_body().skeleton()
    anchors = joints_of(Motion(np.stack([start.trans, end.trans]), np.stack([start.rotations, end.rotations]), 30), skel)
    return bool(np.linalg.norm(joints_of(out, skel)[[0, -1]] - anchors, axis=-1).max() < 0.02)


def test_a_sinking_body_is_pushed_out(floor):
    m, start, end = _standing(_bump(-0.12), "walk")
    before = scene_fit(m, floor, step=1)
    assert before.max_sink > 0.1 and before.worst_non_collision < 0.95
    out = postoptimise(m, floor, start, end)
    after = scene_fit(out, floor, step=1)
    assert after.max_sink < 0.03 and after.worst_non_collision >= 0.95
    assert _ends_matched(out, start, end)
    assert np.abs(np.diff(out.trans, 2, axis=0)).max() < 0.01  # smooth: no jerk in the pelvis


@pytest.mark.parametrize("action", ["stand", "walk"])
def test_a_floating_body_is_lowered_onto_its_support(floor, action):
    m, start, end = _standing(_bump(0.08), action)
    assert scene_fit(m, floor, step=1).max_float > 0.07
    out = postoptimise(m, floor, start, end)
    after = scene_fit(out, floor, step=1)
    assert after.max_float < 0.03 and after.max_sink < 0.03
    assert _ends_matched(out, start, end)

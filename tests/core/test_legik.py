"""Leg IK: the two ways of building a leg reach their targets, and the twist-keeping one gives an unmoved
leg back exactly."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.data.legik import Leg, leg_ik, swing


def _random_legs(n: int = 8, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    rot = np.tile(np.eye(3), (n, 22, 1, 1))
    rot[:, 0] = Rotation.random(n, random_state=seed).as_matrix()
    rot[:, 1:] = Rotation.from_rotvec(rng.normal(scale=0.4, size=(n * 21, 3))).as_matrix().reshape(n, 21, 3, 3)
    trans = rng.normal(size=(n, 3))
    joints, glob = (x.numpy() for x in anny_body().skeleton().forward_kinematics(torch.from_numpy(trans),
                                                                                   torch.from_numpy(rot)))
    return rot, trans, joints, glob


def test_swing_takes_a_onto_b():
    rng = np.random.default_rng(1)
    a, b = (v / np.linalg.norm(v, axis=1, keepdims=True) for v in rng.normal(size=(2, 16, 3)))
    r = swing(a, b)
    assert np.allclose(np.einsum("nij,nj->ni", r, a), b, atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0) and np.allclose(swing(a, a), np.eye(3))


def test_keeping_twist_gives_an_unmoved_leg_back():
    rot, trans, joints, glob = _random_legs()
    leg = Leg.of(anny_body().skeleton(), "left")
    hip, knee, ankle = leg_ik(leg, rot[:, 0], trans, joints[:, leg.ankle], glob[:, leg.ankle],
                              joints[:, leg.knee] - joints[:, leg.hip], keep=(rot[:, leg.hip], rot[:, leg.knee]))
    assert np.allclose(hip, rot[:, leg.hip], atol=1e-9) and np.allclose(knee, rot[:, leg.knee], atol=1e-9)
    assert np.allclose(ankle, rot[:, leg.ankle], atol=1e-9)


def test_both_ways_reach_a_moved_ankle():
    rot, trans, joints, glob = _random_legs(seed=2)
    skel = anny_body().skeleton()
    leg = Leg.of(skel, "right")
    target = joints[:, leg.ankle] + 0.1 * (joints[:, leg.hip] - joints[:, leg.ankle]) + [0.02, -0.02, 0.0]
    for keep in (None, (rot[:, leg.hip], rot[:, leg.knee])):
        out = rot.copy()
        out[:, leg.hip], out[:, leg.knee], out[:, leg.ankle] = leg_ik(
            leg, rot[:, 0], trans, target, glob[:, leg.ankle], joints[:, leg.knee] - joints[:, leg.hip], keep=keep)
        j, g = (x.numpy() for x in skel.forward_kinematics(torch.from_numpy(trans), torch.from_numpy(out)))
        assert np.abs(j[:, leg.ankle] - target).max() < 1e-6
        assert np.allclose(g[:, leg.ankle], glob[:, leg.ankle], atol=1e-9)  # the foot keeps its orientation

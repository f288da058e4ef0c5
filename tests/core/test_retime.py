"""Slowing the network's rushes: a sit that drops like a stone takes the time a person takes, along the
same course, with the same ends; a motion at a person's pace is left exactly as it is; after the clean-up, a
joint it snaps faster than a person moves one is given the time, and nothing else is judged."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import standing_root
from core.data.motion import Motion
from core.metrics.physical import joints_of
from core.motion.retime import LIMB_SPEED, RISE_SPEED, SLIDE_SPEED, retime

FPS = 30.0


def _dropping(frames: int = 60, drop: tuple[int, int] = (30, 34)) -> Motion:
    """A body standing still whose pelvis drops 0.45 m over `drop` frames (a sit that is a 0.1 s dip:
    apartment, lie -> walk -> sit, motion_00 frames 355-365, was a 0.3 s one)."""
    rot = np.zeros((frames, 22, 3))
    rot[:, 0] = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy()).as_rotvec()
    trans = np.zeros((frames, 3))
    stand = anny_body().standing_pelvis_height()
    a, b = drop
    trans[:, 2] = stand - 0.45 * np.clip((np.arange(frames) - a) / (b - a), 0, 1)
    trans[:, 0] = np.linspace(0.0, 0.3, frames)  # drifting a little, so the course is more than a line down
    contacts = np.ones((frames, 4))
    return Motion(trans, rot, FPS, contacts=contacts)


def test_a_drop_like_a_stone_takes_the_time_a_person_takes_along_the_same_course():
    m = _dropping()
    out = retime(m)
    sink = np.abs(np.diff(out.trans[:, 2].astype(np.float64))) * FPS
    assert sink.max() <= RISE_SPEED * 1.05, f"the pelvis still sinks at {sink.max():.2f} m/s"
    assert len(out) > len(m)
    assert np.array_equal(out.trans[[0, -1]], m.trans[[0, -1]])
    assert np.array_equal(out.rotations[[0, -1]], m.rotations[[0, -1]])
    # Every new frame lies on the original course: the pelvis's x says how far along, and z follows.
    z_on_course = np.interp(out.trans[:, 0], m.trans[:, 0], m.trans[:, 2])
    assert np.abs(out.trans[:, 2] - z_on_course).max() < 1e-4
    assert out.contacts is not None and out.contacts.shape == (len(out), 4)


def test_a_motion_at_a_persons_pace_is_left_as_it_is():
    m = _dropping(drop=(10, 40))  # 0.45 m in a second
    out = retime(m)
    assert len(out) == len(m) and np.array_equal(out.trans, m.trans) and np.array_equal(out.rotations, m.rotations)


def _travelling(lean_deg: float, speed: float, frames: int = 60) -> Motion:
    """A body `lean_deg` back from upright (90: lying), carried over the floor at `speed` m/s, still otherwise."""
    rot = np.zeros((frames, 22, 3))
    tipped = Rotation.from_rotvec([np.radians(lean_deg), 0.0, 0.0])
    upright = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy())
    rot[:, 0] = (tipped * upright).as_rotvec()
    trans = np.zeros((frames, 3))
    trans[:, 0] = speed * np.arange(frames) / FPS
    trans[:, 2] = 0.6
    return Motion(trans, rot, FPS, contacts=np.zeros((frames, 4)))


def test_a_body_lying_back_slides_no_faster_than_a_person_shuffles_over_a_bed():
    # Sitting up on a bed, the network slid the body off it at 0.75 m/s (bedroom seed 9: up in 1.1 s).
    m = _travelling(85.0, 0.75)
    out = retime(m)
    slide = np.linalg.norm(np.diff(out.trans[:, :2], axis=0), axis=1) * FPS
    assert slide.max() <= SLIDE_SPEED * 1.1, f"a lying body still slides at {slide.max():.2f} m/s"
    assert len(out) >= len(m) * 0.75 / SLIDE_SPEED * 0.9


def test_an_upright_body_walks_on_at_its_own_pace():
    m = _travelling(5.0, 1.4)
    out = retime(m)
    assert len(out) == len(m) and np.array_equal(out.trans, m.trans)


def test_after_the_clean_up_a_snapped_joint_gets_the_time_and_nothing_else_is_judged():
    m = _dropping()  # the pelvis drops at 3.4 m/s, which only the whole retime judges
    assert len(retime(m, limbs_only=True)) == len(m) and len(retime(m)) > len(m)
    # A leg the clean-up swings through 20 cm in one frame (a foot planted and let go): the knee, and so the
    # foot below it, turned 40 degrees between two frames.
    rot = m.rotations.copy()
    rot[:, 0] = m.rotations[0, 0]
    rot[31:, 4] = Rotation.from_euler("x", 40, degrees=True).as_rotvec()
    snapped = Motion(np.repeat(m.trans[:1], len(m), axis=0), rot, FPS, contacts=m.contacts)
    out = retime(snapped, limbs_only=True)
    skel = anny_body().skeleton()
    step = np.linalg.norm(np.diff(joints_of(out, skel), axis=0), axis=-1).max() * FPS
    assert step <= LIMB_SPEED * 1.1, f"a joint still moves at {step:.1f} m/s"
    assert np.array_equal(out.rotations[[0, -1]], snapped.rotations[[0, -1]])

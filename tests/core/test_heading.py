"""The body's heading after completion: no turn faster than a person's, facing where it walks, ends kept."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from core.body.skeleton import standing_root
from core.data.motion import Motion
from core.motion.heading import FACING, MAX_TURN, face_travel, headings, limit_turn_rate, steady_heading

FPS = 30.0


def _walking(heading: np.ndarray, speed: float = 1.2) -> Motion:
    n = len(heading)
    rot = np.zeros((n, 22, 3))
    rot[:, 0] = Rotation.from_matrix(standing_root(torch.from_numpy(heading)).numpy()).as_rotvec()
    trans = np.zeros((n, 3))
    trans[:, 0] = speed * np.arange(n) / FPS  # walks along +x whatever it faces
    trans[:, 2] = 0.9
    return Motion(trans, rot, FPS)


def test_a_turn_in_the_last_frame_is_spread_out_and_still_ends_there():
    h = np.zeros(90)
    h[-1] = math.radians(167.0)  # an end anchor facing against the arrival, met in one frame
    out = limit_turn_rate(h, FPS)
    assert np.abs(np.diff(out)).max() <= MAX_TURN / FPS + 1e-6
    assert out[0] == pytest.approx(0.0) and out[-1] == pytest.approx(h[-1])


def test_a_body_walking_sideways_is_turned_to_face_its_way():
    h = np.full(120, math.radians(70.0))
    out = face_travel(h, _walking(h).trans, FPS)
    middle = slice(15, -15)
    assert np.abs(out[middle]).max() <= FACING + math.radians(3.0)


def test_steady_heading_keeps_the_pelvis_the_pose_and_both_ends():
    h = np.concatenate([np.zeros(60), np.full(30, math.radians(150.0))])
    h[-1] = math.radians(-170.0)
    m = _walking(h)
    m.rotations[:, 5] = [0.3, 0.0, 0.0]
    out = steady_heading(m)
    assert np.array_equal(out.trans, m.trans) and np.array_equal(out.rotations[:, 1:], m.rotations[:, 1:])
    assert np.allclose(out.rotations[[0, -1], 0], m.rotations[[0, -1], 0], atol=1e-6)
    turn = np.abs(np.diff(headings(out.rotations[:, 0])))
    assert turn.max() <= MAX_TURN / FPS + 1e-3


@pytest.fixture(scope="module")
def seed5():
    """The motion that spun 163 degrees in its last frame: studio, sit -> stand -> walk, seed 5."""
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    pipeline = Pipeline(resolve_scene("studio"))
    return pipeline, pipeline.run(Request.of("sit,stand,walk", seed=5, samples=1)).motion


def test_the_seed_that_spun_at_its_end_turns_no_faster_than_a_person(seed5):
    from core.metrics.motion_quality import motion_quality

    pipeline, motion = seed5
    q = motion_quality(motion, pipeline.motion_scene.support)
    assert q.spins.sum() == 0 and q.root_turn.max() < 10.0
    assert all(s.facing_p95 <= q.bounds.facing_p95 for s in q.stretches)


def test_a_body_that_spins_round_while_it_walks_is_turned_back_not_round_again():
    # The network turned the long way round, 250 degrees, as it set off (office, sit -> stand -> walk -> squat
    # -> sit, seed 2, frames 165-190): the short way to the travel direction flips sides halfway through, and
    # pulling each frame the short way cancelled out.
    h = np.zeros(150)
    h[50:80] = np.linspace(0.0, -2 * np.pi, 30)
    h[80:] = -2 * np.pi
    out = face_travel(h, _walking(h).trans, FPS)
    assert np.abs(out[15:-15]).max() <= FACING + math.radians(3.0), "it still turns round (or faces away)"


def _setting_off(facing: float, turn_frames: int = 25) -> Motion:
    """A body standing 40 frames facing `facing` (rad) away from where it then walks, along +x, speeding up
    to 1.2 m/s over a third of a second and turning to face its way only as it goes (bedroom, lie -> sit ->
    stand -> walk -> squat, seed 3, frames 602-630: still 100 degrees off at 0.4 m/s)."""
    n = 150
    speed = 1.2 * np.clip((np.arange(n) - 40) / 10, 0, 1)
    h = facing * np.clip(1 - (np.arange(n) - 45) / turn_frames, 0, 1)
    m = _walking(h)
    m.trans[:, 0] = np.cumsum(speed) / FPS
    return m


def test_a_body_setting_off_facing_away_turns_on_the_spot_before_it_walks():
    m = _setting_off(math.radians(150.0))
    out = steady_heading(m)
    speed = np.linalg.norm(np.gradient(m.trans[:, :2], axis=0), axis=1) * FPS
    off = np.degrees(np.abs(np.angle(np.exp(1j * headings(out.rotations[:, 0])))))
    walking = speed > 0.5
    p95 = np.percentile(off[walking], 95)
    assert p95 <= math.degrees(FACING), f"{p95:.0f} degrees off travel"
    assert np.array_equal(out.rotations[[0, -1]], m.rotations[[0, -1]])

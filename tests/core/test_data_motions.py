"""Procedural poses, walks, transitions and segments: feet planted, bodies above the floor, variety."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX
from core.data.datasets import motion_dataset, pose_dataset, unpack_motions, write_dataset
from core.data.static_poses import ACTIONS, canonical_pose, sample_poses
from core.data.transitions import TRANSITIONS
from core.data.walk import WalkStyle, walk_motion
from core.metrics.physical import foot_report, grounded_heights, joints_of

SKEL = anny_body().skeleton()
GROUNDED = grounded_heights(SKEL, anny_body().standing_pelvis_height())


def _feet(m):
    return foot_report(joints_of(m, SKEL), GROUNDED)


def test_walk_follows_its_path_with_planted_feet():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [3.0, 1.0], [3.0, 3.0]])
    m = walk_motion(path, WalkStyle.sample(np.random.default_rng(4)), np.random.default_rng(4))
    r = _feet(m)
    assert r.skate_max < 0.02 and r.skate_mean < 0.005 and r.lowest_joint > -0.02
    assert 0.3 < r.stance_share < 0.9
    assert np.linalg.norm(m.trans[0, :2] - path[0]) < 1e-6 and np.linalg.norm(m.trans[-1, :2] - path[-1]) < 1e-6
    speed = np.linalg.norm(np.diff(m.trans[:, :2], axis=0), axis=1) * m.fps
    assert 0.8 <= speed.max() <= 1.65 and speed[0] < 0.1 and speed[-1] < 0.1  # eases in and out


def test_walk_alternates_feet():
    m = walk_motion(np.array([[0.0, 0.0], [5.0, 0.0]]), WalkStyle(speed=1.2, step=0.65))
    j = joints_of(m, SKEL)
    lead = j[:, INDEX["left_ankle"], 0] - j[:, INDEX["right_ankle"], 0]  # left ahead of right, metres
    crossings = np.count_nonzero(np.diff(np.sign(lead[np.abs(lead) > 0.05])) != 0)
    assert crossings >= 5  # one foot passes the other at every step


@pytest.mark.parametrize("name", list(TRANSITIONS))
def test_transitions_keep_feet_planted_and_reach_their_pose(name):
    m = TRANSITIONS[name](np.random.default_rng(7))
    r = _feet(m)
    assert r.skate_max < 0.02 and r.lowest_joint > -0.02
    start, end = name.split("->")
    assert m.actions[0] == start and m.actions[-1] == end
    pelvis_z = m.trans[:, 2]
    stand_h = anny_body().standing_pelvis_height()
    standing_end = 0 if start == "stand" else -1
    assert abs(pelvis_z[standing_end] - stand_h) < 0.05
    assert pelvis_z[-1 - standing_end] < stand_h - 0.2  # sitting, squatting or lying is lower


def test_transitions_are_seeded():
    a, b = TRANSITIONS["stand->sit"](np.random.default_rng(3)), TRANSITIONS["stand->sit"](np.random.default_rng(3))
    assert np.array_equal(a.rotations, b.rotations) and np.array_equal(a.trans, b.trans)


def _apd(joints: np.ndarray) -> float:
    """Average pairwise distance between samples' joint sets (metres, mean over joints)."""
    d = np.linalg.norm(joints[:, None] - joints[None], axis=-1).mean(-1)
    n = len(joints)
    return float(d.sum() / (n * (n - 1)))


@pytest.mark.parametrize("action", ACTIONS)
def test_static_poses_are_plausible_and_varied(action):
    poses = sample_poses(action, 12, np.random.default_rng(11))
    joints = []
    for p in poses:
        pose = canonical_pose(p)
        j, _ = SKEL.forward_kinematics(pose.trans.double(), pose.rotations.double())
        j = j[0].numpy()
        joints.append(j - j[0])
        rests_on = 0.0 if action == "sit" else p.support_height  # a sitter's feet are on the floor
        assert j[:, 2].min() > rests_on - 0.03  # resting on, not sunk into, its support
        assert j[INDEX["pelvis"], 2] > p.support_height
        knees = [Rotation.from_matrix(p.rotations[INDEX[k]]).magnitude() for k in ("left_knee", "right_knee")]
        assert max(knees) < np.radians(165)  # joint limits
        # Hands stay out of the trunk: farther than a torso radius from the pelvis-neck axis.
        a, b = j[INDEX["pelvis"]], j[INDEX["neck"]]
        for w in ("left_wrist", "right_wrist"):
            t = np.clip(np.dot(j[INDEX[w]] - a, b - a) / np.dot(b - a, b - a), 0, 1)
            assert np.linalg.norm(j[INDEX[w]] - (a + t * (b - a))) > 0.09, (action, p.params)
    assert _apd(np.stack(joints)) > 0.04


def test_sit_pose_diversity_apd():
    poses = sample_poses("sit", 100, np.random.default_rng(0))
    joints = []
    for p in poses:
        pose = canonical_pose(p)
        j, _ = SKEL.forward_kinematics(pose.trans.double(), pose.rotations.double())
        joints.append(j[0].numpy() - j[0, 0].numpy())
    assert _apd(np.stack(joints)) > 0.1


def test_pose_dataset_regenerates_identically(tmp_path):
    a, card = pose_dataset(5, 10)
    b, _ = pose_dataset(5, 10)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert card["generator_version"] >= 1 and card["summary"]["per_action"] == {x: 2 for x in ACTIONS}
    c, _ = pose_dataset(5, 10, split="test")
    assert not np.array_equal(a["rotations"], c["rotations"])


def test_motion_dataset_segments_in_rooms(tmp_path):
    path = write_dataset("motions", tmp_path, 2, 3)
    card = json.loads(path.read_text())
    assert card["kind"] == "motions" and card["count"] == 3 and card["room_seeds"]
    with np.load(path.with_suffix(".npz")) as z:
        motions = unpack_motions(dict(z))
    assert len(motions) == 3
    for m in motions:
        r = _feet(m)
        assert r.skate_max < 0.02 and r.lowest_joint > -0.02
        assert m.meta["start"]["action"] == m.actions[0] and m.meta["goal"]["action"] == m.actions[-1]
        assert "walk" in set(m.actions)
    again, _ = motion_dataset(2, 3)
    with np.load(path.with_suffix(".npz")) as z:
        assert np.array_equal(again["trans"], z["trans"]) and np.array_equal(again["rotations"], z["rotations"])


def test_sharp_corners_are_taken_by_turning_on_the_spot():
    from core.data.walk import walk_path

    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.5, 0.5]])  # 90 and 135 degree corners
    m = walk_path(path, WalkStyle(speed=1.2, step=0.65), np.random.default_rng(0))
    assert m.meta["turns_on_the_spot"] == 2
    r = _feet(m)
    assert r.skate_max < 0.02 and r.lowest_joint > -0.02
    # The body stops at each corner: the pelvis speed falls to ~0 there.
    speed = np.linalg.norm(np.diff(m.trans[:, :2], axis=0), axis=1) * m.fps
    for corner in path[1:3]:
        near = np.linalg.norm(m.trans[1:, :2] - corner, axis=1) < 0.05
        assert near.any() and speed[near].min() < 0.05


def test_a_body_facing_away_from_its_path_turns_on_the_spot_before_and_after():
    """Standing with its back to the way it goes (and told to end facing back), a person turns on the
    spot first (last) instead of walking off backwards: facing within 25 degrees of travel (p95)."""
    from core.data.walk import WalkEnds, walk_path
    from core.metrics.motion_quality import motion_quality

    path = np.array([[0.0, 0.0], [3.0, 0.0]])
    m = walk_path(path, WalkStyle(speed=1.2, step=0.65), np.random.default_rng(0),
                  ends=WalkEnds(start_heading=np.radians(160.0), end_heading=np.radians(-150.0)))
    (stretch,) = motion_quality(m).stretches
    assert stretch.facing_p95 <= 25.0
    r = _feet(m)
    assert r.skate_max < 0.03 and r.lowest_joint > -0.02


@pytest.mark.parametrize("speed", [0.8, 1.0, 1.2])
def test_a_walk_always_has_a_foot_on_the_floor(speed):
    """Setting off, striding and stopping: a foot stays planted in every frame but a few (the real clips:
    all of them); the first step was a full one and the closing steps lifted a foot before the other was
    down, which left a planted foot in 81 % of the data's walking frames."""
    from core.metrics.motion_quality import motion_quality

    m = walk_motion(np.array([[0.0, 0.0], [4.0, 0.0]]), WalkStyle(speed=speed, step=0.52 + 0.2 * (speed - 0.8) / 0.6),
                    np.random.default_rng(1))
    (stretch,) = motion_quality(m).stretches
    assert stretch.planted_share >= 0.97, stretch


def _peak_ratios(motions) -> tuple[float, float]:
    """Fastest swinging foot (ankle or ball) and wrist over each walking stretch's median pelvis speed,
    the largest over all stretches."""
    from core.metrics.motion_quality import motion_quality

    feet = [INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("ankle", "foot")]
    wrists = [INDEX["left_wrist"], INDEX["right_wrist"]]
    foot, wrist = 0.0, 0.0
    for m in motions:
        speed = np.linalg.norm(np.diff(joints_of(m, SKEL), axis=0), axis=-1) * m.fps
        pelvis = np.linalg.norm(np.diff(m.trans[:, :2], axis=0), axis=1) * m.fps
        for s in motion_quality(m).stretches:
            cruise = np.median(pelvis[s.start:s.stop - 1])
            foot = max(foot, speed[s.start:s.stop - 1][:, feet].max() / cruise)
            wrist = max(wrist, speed[s.start:s.stop - 1][:, wrists].max() / cruise)
    return foot, wrist


def test_walking_feet_and_arms_swing_as_fast_as_in_the_real_walks_and_no_faster():
    """Set off, stride, stop: the swinging foot peaks at 4.0x the pelvis speed in the real walk clips
    and the wrist at 2.3x; the closing steps, squeezed into an even share of what was left, swung a foot
    at 5.7x, and the arms swung 60 degrees each way (a wrist at 4.4x)."""
    from core.data.deepmimic import reference_clips

    real_foot, real_wrist = _peak_ratios([m for n, m in reference_clips().items() if "walk" in n])
    rng = np.random.default_rng(3)
    walks = [walk_motion(np.array([[0.0, 0.0], [rng.uniform(1.5, 6.0), 0.0]]), WalkStyle.sample(rng), rng)
             for _ in range(12)]
    foot, wrist = _peak_ratios(walks)
    assert foot <= 1.05 * real_foot, (foot, real_foot)
    assert wrist <= 1.2 * real_wrist, (wrist, real_wrist)


def test_lying_down_lifts_the_legs_onto_the_bed_without_a_whip():
    """The legs come up onto the bed in the longer half of the lie-down: in an even split the feet swung
    at 3.5-5.5 m/s."""
    lie = TRANSITIONS["stand->lie"]
    peaks = [np.linalg.norm(np.diff(joints_of(m, SKEL), axis=0), axis=-1).max() * m.fps
             for m in (lie(np.random.default_rng(i)) for i in range(12))]
    assert max(peaks) < 4.0, np.round(peaks, 2)


def test_a_walk_arrives_facing_where_its_last_steps_go_not_its_last_vertex():
    """A planned path's last vertex a few centimetres aside (snapped onto its anchor) gave the body's
    arrival direction, and it walked its last steps 70 degrees off its travel to face it."""
    from core.data.walk import WalkEnds, walk_path
    from core.metrics.motion_quality import motion_quality

    path = np.array([[0.0, 0.0], [0.0, 3.0], [-0.05, 3.0]])
    m = walk_path(path, WalkStyle(speed=1.0, step=0.58), np.random.default_rng(0),
                  ends=WalkEnds(start_heading=np.pi / 2, end_heading=np.pi))
    (stretch,) = motion_quality(m).stretches
    assert stretch.facing_p95 <= 25.0, stretch

"""The motion-quality report: what it sees (pops, spins, teleports, feet under a floor of any thickness,
gliding walks, abrupt transitions), that the real clips pass it, and that an independent reader of the
exported BVH measures the same."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import standing_root
from core.data.deepmimic import reference_clips
from core.data.motion import Motion
from core.export.bvh import bvh_text
from core.metrics.motion_quality import motion_quality
from core.scene import labels as L
from core.scene.scene import Scene
from core.scene.support import Support

FPS = 30.0


def _slab_scene(thickness: float) -> Scene:
    """A 4 m x 4 m floor slab whose top is at z = 0, `thickness` thick."""
    lo, hi = np.array([-2.0, -2.0, -thickness]), np.array([2.0, 2.0, 0.0])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                      [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return Scene("slab", corners.astype(np.float32), faces.astype(np.int32), np.full(8, L.FLOOR, np.uint8))


def _standing(frames: int = 90, speed: float = 0.0) -> Motion:
    rot = np.zeros((frames, 22, 3))
    rot[:, 0] = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy()).as_rotvec()
    trans = np.zeros((frames, 3))
    trans[:, 0] = speed * np.arange(frames) / FPS
    trans[:, 2] = anny_body().standing_pelvis_height()
    return Motion(trans, rot, FPS, np.array(["stand"] * frames))


def test_a_point_under_a_thin_floor_slab_is_under_the_floor():
    support = Support.of_scene(_slab_scene(0.05), None)
    depth = support.depth(np.array([[0.3, 0.2, -0.10], [0.3, 0.2, -0.02], [0.3, 0.2, 0.05]]))
    assert depth == pytest.approx([0.10, 0.02, 0.0], abs=1e-4)


def test_a_standing_body_is_clean_and_a_sunk_one_is_not():
    support = Support.of_scene(_slab_scene(0.05), None)
    still = motion_quality(_standing(), support)
    assert still.pops.sum() == still.spins.sum() == still.teleports.sum() == 0
    assert still.feet_under.max() < 0.01, "Anny's soles rest on the floor at the standing pelvis height"
    sunk = _standing()
    sunk.trans[:, 2] -= 0.10  # 10 cm down: through the 5 cm slab, where a signed distance reads "outside"
    report = motion_quality(sunk, support)
    assert report.feet_under.min() > 0.08
    assert any("under their support" in f for f in report.failures())


def test_pops_spins_and_teleports_are_found_on_their_frames():
    m = _standing()
    m.rotations[40, 0] = (Rotation.from_rotvec([0, 0, np.pi / 2]) * Rotation.from_rotvec(m.rotations[40, 0])).as_rotvec()
    m.trans[60:, 1] += 0.3  # the whole body jumps 30 cm sideways at frame 60
    q = motion_quality(m)
    assert np.flatnonzero(q.spins).tolist() == [40, 41]
    assert np.flatnonzero(q.teleports).tolist() == [60]
    assert {40, 41, 60} <= set(np.flatnonzero(q.pops).tolist())
    assert q.summary()["spins"] == 2


def test_a_brisk_walks_swinging_feet_are_told_from_other_pops():
    """The real walk played 1.5x as fast (1.4 m/s) swings its feet past the pop bound, as people walking
    that fast do: those pops are the swinging feet's, while a jump of the whole body is not."""
    from dataclasses import replace

    walk = reference_clips()["walk"]
    brisk = replace(walk, trans=walk.trans[::3].copy(), rotations=walk.rotations[::3].copy(), fps=20.0,
                    actions=None, contacts=None)  # every third frame at 20 fps: 1.5x the speed
    q = motion_quality(brisk)
    assert q.pops.sum() > 0 and np.array_equal(q.stride_pops, q.pops)
    brisk.trans[40:, 1] += 0.3
    q = motion_quality(brisk)
    assert q.pops[40] and not q.stride_pops[40]


def test_a_point_beside_a_sofas_back_is_as_high_over_what_is_under_it_as_over_the_floor():
    """Its distance to the nearest surface is a centimetre; straight down there is nothing until the floor."""
    from core.scene.sdf_grid import SDFGrid

    lo, voxel, shape = np.array([-1.0, -1.0, -0.2]), 0.04, (51, 51, 41)
    x, y, z = np.meshgrid(*(lo[i] + voxel * np.arange(shape[i]) for i in range(3)), indexing="ij")
    q = np.stack([np.abs(x) - 0.2, np.abs(y) - 0.2, np.abs(z - 0.4) - 0.4], -1)  # a box 0.8 m tall
    box = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)
    sdf = SDFGrid(torch.tensor(lo, dtype=torch.float32), voxel, torch.from_numpy(box.astype(np.float32)))
    support = Support(np.zeros((41, 41), np.float32), np.array([-1.0, -1.0]), 0.05, sdf)
    h = support.height_over(np.array([[0.21, 0.0, 0.6], [0.0, 0.0, 0.9], [0.0, 0.0, 0.5]]))
    assert h == pytest.approx([0.6, 0.1, 0.0], abs=0.015)


def test_a_body_lying_flat_in_the_air_floats_though_a_hand_touches_something():
    """Living room seed 7 got up from the sofa lying flat a metre up, one hand on the sofa's back, and nothing
    in the report saw it. The trunk and legs must rest on something; a hand on the floor does not hold them."""
    support = Support.of_scene(_slab_scene(0.05), None)
    assert motion_quality(_standing(), support).floats.sum() == 0
    lying = _standing(30)
    tipped = Rotation.from_rotvec([np.pi / 2, 0.0, 0.0]) * Rotation.from_rotvec(lying.rotations[0, 0])
    lying.rotations[:, 0] = tipped.as_rotvec()
    lying.rotations[:, 16] = Rotation.from_euler("y", -80, degrees=True).as_rotvec()  # the left arm hangs down
    with torch.no_grad():
        v = anny_body().forward(lying.pose([0]), topology="scoring").vertices[0].numpy()
    lying.trans[:, 2] += 0.01 - v[anny_body().arm_vertices("scoring"), 2].min()  # the hand 1 cm over the floor
    report = motion_quality(lying, support)
    assert report.floats.all() and report.body_over.min() > 0.2, report.body_over.min()
    assert any("held up by nothing" in f for f in report.failures())


def test_the_real_walks_meet_the_walking_bounds():
    clips = reference_clips()
    for name in ("walk", "walker_walk_forward"):
        q = motion_quality(clips[name])
        assert len(q.stretches) == 1, name
        s = q.stretches[0]
        b = q.bounds
        assert b.step_length[0] <= s.step_length <= b.step_length[1], (name, s)
        assert b.cadence[0] <= s.cadence <= b.cadence[1], (name, s)
        assert s.planted_share >= b.planted_share, (name, s)
        assert s.skate / FPS <= b.skate and s.facing_p95 <= b.facing_p95, (name, s)
        assert q.pops.sum() == q.spins.sum() == q.teleports.sum() == q.floats.sum() == 0, name


def test_a_gliding_walk_fails_where_a_real_one_passes():
    glide = _standing(120, speed=1.2)  # the pelvis moves at walking speed, the legs never step
    q = motion_quality(glide)
    assert len(q.stretches) == 1
    s = q.stretches[0]
    assert s.skate / FPS > 0.03 and not s.step_length >= 0.5
    assert any("skate" in f for f in q.failures())


def test_a_get_up_is_timed_from_the_first_movement_to_standing():
    q = motion_quality(reference_clips()["getup_facedown"])
    (t,) = q.transitions
    assert t.kind == "get-up" and t.settled
    assert 1.5 < t.seconds < 3.5 and t.fall_speed < q.bounds.fall_speed
    assert not q.floats.any(), "a person pushing up on the hands is held up by them, low over the floor"


def test_a_sit_down_after_a_walk_lower_than_standing_is_timed_from_the_walk():
    """A body that stands tall at an anchor, walks 7 cm lower for 3 s and then sits down in 1 s sits down
    in 1 s: timed from the highest it stood, it would have been sitting down since it set off."""
    m = _standing(180)
    stand = m.trans[0, 2]
    walk = np.arange(30, 120)
    m.trans[walk, 0] = (walk - 30) / FPS  # 1 m/s
    m.trans[120:, 0] = m.trans[119, 0]
    m.trans[30:120, 2] = stand - 0.07 * np.minimum(1.0, (walk - 29) / 10)
    m.trans[120:150, 2] = np.linspace(stand - 0.07, stand - 0.45, 30)
    m.trans[150:, 2] = stand - 0.45
    m.actions = np.array(["stand"] * 30 + ["walk"] * 90 + ["sit"] * 60)
    q = motion_quality(m)
    (t,) = q.transitions
    assert t.kind == "sit-down" and t.settled
    assert 0.8 <= t.seconds <= 1.3, t
    assert q.stretches[0].height == pytest.approx((stand - 0.07) / stand, abs=0.01)


def test_a_sit_down_from_standing_taller_than_the_walk_is_timed_from_the_top():
    """studio seed 9, frames 262-291: the body walks with its pelvis 7 cm under standing, straightens up
    and sits down from standing height in 1 s. Timed from where it passed its walking height it took
    0.27 s, the first 10 cm of the descent uncounted."""
    m = _standing(180)
    stand = m.trans[0, 2]
    walk = np.arange(0, 110)
    m.trans[walk, 0] = walk / FPS  # 1 m/s
    m.trans[110:, 0] = m.trans[109, 0]
    m.trans[:110, 2] = stand - 0.07
    m.trans[110:120, 2] = np.linspace(stand - 0.07, stand, 10)
    m.trans[120:150, 2] = np.linspace(stand, stand - 0.45, 30)
    m.trans[150:, 2] = stand - 0.45
    m.actions = np.array(["walk"] * 120 + ["sit"] * 60)
    (t,) = motion_quality(m).transitions
    assert t.kind == "sit-down" and t.settled
    assert 0.75 <= t.seconds <= 1.1, t  # the last 5 cm are the body at rest (STILL)


@pytest.mark.parametrize("make", ["sit_down", "stand_up", "squat_down", "rise", "lie_down", "get_up"])
def test_the_data_generator_moves_at_human_speed(make):
    """What the network learns from sits, squats and stands in 0.6-2.5 s and lies down or gets up from a
    bed (on its back or a side, where the pelvis lies as high as it stands) in 2-6 s, timed to the body
    at rest."""
    from core.data import transitions

    bounds = motion_quality(_standing(3)).bounds
    sides = set()
    for seed in range(4):
        m = getattr(transitions, make)(np.random.default_rng(seed))
        sides.add(m.meta.get("side"))
        (t,) = motion_quality(m).transitions
        lo, hi = bounds.getup_seconds if "lie" in make or "get" in make else bounds.sit_seconds
        assert t.settled and lo <= t.seconds <= hi and t.fall_speed < bounds.fall_speed, (seed, t)
    assert "lie" not in make and "get" not in make or len(sides) > 1


def test_a_sit_that_drops_is_a_fall_and_one_cut_off_does_not_settle():
    m = _standing(60)
    stand = m.trans[0, 2]
    m.trans[30:, 2] = stand - 0.45  # onto a seat in one frame
    m.actions = np.array(["stand"] * 30 + ["sit"] * 30)
    (t,) = motion_quality(m).transitions
    assert t.kind == "sit-down" and t.fall_speed > 10
    m.trans[:, 2] = np.concatenate([np.full(30, stand), np.linspace(stand, stand - 0.3, 30)])  # still going down
    (t,) = motion_quality(m).transitions
    assert not t.settled


def test_a_body_that_rests_on_a_seat_then_settles_deeper_to_stand_up_rested():
    """studio seed 0, frames 493-510: a body sits down, rests half a second (the pipeline's hold at the
    anchor), then settles 2 cm deeper as it leans to stand up. Timed against its lowest frame, the rest was
    not at rest and the sit-down read as cut off."""
    m = _standing(120)
    stand = m.trans[0, 2]
    m.trans[20:50, 2] = np.linspace(stand, stand - 0.33, 30)  # 1 s down onto the seat
    m.trans[50:65, 2] = stand - 0.33  # half a second at rest
    m.trans[65:75, 2] = stand - 0.33 - 0.02 * np.sin(np.linspace(0, np.pi, 10))  # deeper, leaning to stand
    m.trans[65:, 0] = 0.12 * np.minimum(1.0, np.arange(55) / 5)  # the lean moves every joint 12 cm
    m.trans[75:105, 2] = np.linspace(stand - 0.33, stand, 30)
    m.trans[105:, 2] = stand
    m.actions = np.array(["stand"] * 20 + ["sit"] * 85 + ["stand"] * 15)
    down, up = motion_quality(m).transitions
    assert down.kind == "sit-down" and down.settled and 0.6 <= down.seconds <= 1.2, down
    assert up.kind == "stand-up" and up.settled


def test_a_shallow_squat_eased_into_is_timed_to_where_it_stops():
    """studio seed 6, frames 1046-1080: a squat whose pelvis lowers 20 cm in a second, easing in at the
    end, read as 0.53 s: its last 5 cm were within STILL of the rest pose, though still moving."""
    m = _standing(90)
    stand = m.trans[0, 2]
    u = np.linspace(0.0, 1.0, 31)
    m.trans[20:51, 2] = stand - 0.2 * (1 - (1 - u) ** 2)  # eased in: fast, then slower to a stop
    m.trans[51:, 2] = stand - 0.2
    m.actions = np.array(["stand"] * 20 + ["squat"] * 70)
    (t,) = motion_quality(m).transitions
    assert t.kind == "squat-down" and t.settled and 0.65 <= t.seconds <= 1.1, t  # the last quarter slower than 0.1 m/s


def test_a_get_up_from_a_bed_where_the_pelvis_lies_higher_than_it_stands_ends_standing():
    """apartment seed 9: lying on a high bed its pelvis was 0.87-0.95 m over the floor, standing 0.84 m, and
    its get-up never ended (read as cut off 37 s later): standing had to be higher than lying."""
    clip = reference_clips()["getup_faceup"]
    (t,) = motion_quality(clip).transitions
    lying = np.arange(len(clip)) <= t.start
    high = replace(clip, trans=clip.trans.copy(), actions=np.where(lying, "lie", "stand"))
    high.trans[lying, 2] = high.trans[-1, 2] + 0.05  # on a bed as high as that
    (h,) = motion_quality(high).transitions
    assert h.kind == "get-up" and h.settled and h.stop < len(high) - 1, h


def _read_bvh(text: str) -> tuple[np.ndarray, float]:
    """An independent BVH reader: its own parse of the hierarchy and its own forward kinematics
    (scipy's intrinsic Euler angles in each joint's channel order). (T, J, 3) joints, frame time."""
    tokens = text.split()
    parents, offsets, channels, stack, ends, i = [], [], [], [], [], 0
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            parents.append(stack[-1] if stack else -1)
            ends.append(False)
            i += 2
        elif t == "End":
            parents.append(stack[-1])
            ends.append(True)
            channels.append([])
            i += 2
        elif t == "{":
            stack.append(len(parents) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            offsets.append([float(v) for v in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            channels.append(tokens[i + 2:i + 2 + n])
            i += 2 + n
        else:
            i += 1
    frames, dt = int(tokens[i + 2]), float(tokens[i + 5])
    values = np.array(tokens[i + 6:], float).reshape(frames, -1)
    joints = np.zeros((frames, len(parents), 3))
    glob = [None] * len(parents)
    col = 0
    for j, (p, off, ch) in enumerate(zip(parents, offsets, channels)):
        pos = np.zeros((frames, 3)) + off
        rot_names = [c[0].lower() for c in ch if c.endswith("rotation")]
        for c in ch:
            if c.endswith("position"):
                pos[:, "XYZ".index(c[0])] = values[:, col]
                col += 1
        angles = values[:, col:col + len(rot_names)]
        col += len(rot_names)
        local = Rotation.from_euler("".join(rot_names).upper(), angles, degrees=True) if rot_names else None
        if p < 0:
            joints[:, j], glob[j] = pos, local
        else:
            joints[:, j] = joints[:, p] + glob[p].apply(np.asarray(off, float) * np.ones((frames, 3)))
            glob[j] = glob[p] * local if local is not None else glob[p]
    return joints[:, ~np.array(ends)], dt


def test_an_independent_bvh_reader_measures_the_same_pops_and_speeds():
    m = reference_clips()["walk"]
    m.rotations[50, 0] = (Rotation.from_rotvec([0, 0, 1.0]) * Rotation.from_rotvec(m.rotations[50, 0])).as_rotvec()
    q = motion_quality(m)
    joints, dt = _read_bvh(bvh_text(m, anny_body().skeleton(), 1.0))
    assert joints.shape[1:] == (22, 3)
    assert dt == pytest.approx(1 / FPS, rel=1e-4)
    # BVH is Y-up: compare per-frame displacement, which no change of axes alters.
    step = np.zeros(len(joints))
    step[1:] = np.linalg.norm(np.diff(joints, axis=0), axis=-1).max(1)
    assert np.abs(step - q.joint_step).max() < 1e-3
    assert np.flatnonzero(q.pops).tolist() == np.flatnonzero(step * FPS > q.bounds.pop_speed).tolist()

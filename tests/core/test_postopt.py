"""Post-optimisation against a synthetic scene: a sinking body is pushed out, a floating one (resting or
walking) is lowered onto its support, and both ends still equal the anchors."""

from __future__ import annotations

from dataclasses import replace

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
from core.motion.postopt import PostOptConfig, postoptimise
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


def test_a_pelvis_that_strays_from_its_path_is_pulled_back(floor):
    from core.motion.postopt import PostOptConfig, keep_to_path
    from core.polyline import nearest_on_polyline

    m, start, end = _standing(np.zeros(FRAMES), "walk")
    m.trans[:, 1] += 0.5 * np.sin(np.linspace(0, np.pi, FRAMES)) ** 2  # swings 50 cm wide of the straight path
    path = np.array([[0.0, 0.0], [0.6, 0.0]])
    cfg = PostOptConfig()
    assert np.array_equal(keep_to_path(m, path, floor, cfg).trans, m.trans)  # far from everything: let it stray
    out = keep_to_path(m, path, None, cfg)  # (no SDF: every frame counts as near the scene)
    stray = np.linalg.norm(out.trans[:, :2] - nearest_on_polyline(out.trans[:, :2].astype(float), path)[0], axis=1)
    # (the ends move a few millimetres with the smoothing; postoptimise matches them to the anchors last)
    assert stray.max() < cfg.corridor + 0.03 and np.abs(out.trans[[0, -1]] - m.trans[[0, -1]]).max() < 5e-3
    assert np.abs(np.diff(out.trans[:, 1], 2)).max() < 0.01  # pulled back smoothly
    assert np.array_equal(out.rotations, m.rotations) and np.allclose(out.trans[:, 2], m.trans[:, 2])


def test_a_limb_past_the_middle_of_a_thin_wall_is_pushed_back_towards_its_body():
    """Beyond a thin wall's middle the SDF's gradient points out of the room, through the wall: for a body on the
    floor it is turned back towards the pelvis; over a bed (a sitter's feet outside its pelvis) it is kept."""
    from core.body.clearance import back_towards_body

    g = torch.tensor([[0.0, 1.0, 0.0], [0.0, -1.0, 0.2], [0.0, 1.0, 0.0]])
    to_pelvis = torch.tensor([[0.0, -0.4], [0.0, 0.4], [0.0, -0.4]])
    out = back_towards_body(g, to_pelvis, torch.tensor([True, True, False]))
    assert np.allclose(out.numpy(), [[0.0, -1.0, 0.0], [0.0, 1.0, 0.2], [0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def wall() -> SDFGrid:
    """The floor and a 20 cm wide, 20 cm thick wall beside a walk along x, where an outstretched left arm
    passes into it."""
    lo = np.array([-1.0, -1.0, -0.5])
    shape = (51, 51, 76)
    x, y, z = np.meshgrid(*(lo[i] + 0.04 * np.arange(shape[i]) for i in range(3)), indexing="ij")
    q = np.stack([np.abs(x - 0.3) - 0.1, np.abs(y - 0.75) - 0.1], -1)  # box distance in the plane
    box = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)
    return SDFGrid(torch.tensor(lo, dtype=torch.float32), 0.04, torch.from_numpy(np.minimum(z, box).astype(np.float32)))


def test_an_arm_in_a_wall_is_bent_out_and_the_body_stays_where_it_walks(wall, floor):
    """Moving the whole body sideways for a hand would drag it off its path: the arm bends instead, and the
    frames the arm never touches are the ones a scene without the wall gives."""
    m, start, end = _standing(np.zeros(FRAMES), "walk")  # the rest pose: arms straight out to the sides
    before = scene_fit(m, wall, step=1)
    assert before.max_sink > 0.05 and before.worst_non_collision < 1.0
    out = postoptimise(m, wall, start, end)
    free = postoptimise(m, floor, start, end)
    after = scene_fit(out, wall, step=1)
    assert after.max_sink < 0.03 and after.worst_non_collision >= 0.95 and after.max_float < 0.03
    assert np.allclose(out.trans, free.trans, atol=1e-3)  # not pushed: only the arm moved
    assert _ends_matched(out, start, end)
    skel = anny_body().skeleton()
    j_out, j_free = joints_of(out, skel), joints_of(free, skel)
    legs = [1, 2, 4, 5, 7, 8, 10, 11]
    assert np.abs(j_out[:, legs] - j_free[:, legs]).max() < 0.01  # the legs walk as they did
    touched = np.flatnonzero(before.clearance < -0.025)
    reach = PostOptConfig().limbs.spread + 2  # the bend eases in and out over `spread` frames either side
    untouched = np.setdiff1d(np.arange(FRAMES), np.arange(touched.min() - reach, touched.max() + reach + 1))
    assert len(untouched) and np.array_equal(out.rotations[untouched], free.rotations[untouched])


def test_an_arm_bent_out_of_a_wall_walked_past_briskly_does_not_whip(wall, floor):
    """At 1.2 m/s the outstretched arm is in the wall for a few frames only: bending it out and back in that
    time swung the wrist at pop speed. The bend may add little to how fast any joint moves."""
    m, start, end = _standing(np.zeros(FRAMES), "walk")
    trans = m.trans.copy()
    trans[:, 0] = np.linspace(-0.9, 1.5, FRAMES)  # 2.4 m in 2 s
    m, start, end = replace(m, trans=trans), replace(start, trans=trans[0]), replace(end, trans=trans[-1])
    assert scene_fit(m, wall, step=1).max_sink > 0.05
    out, free = postoptimise(m, wall, start, end), postoptimise(m, floor, start, end)
    assert scene_fit(out, wall, step=1).max_sink < 0.03
    skel = anny_body().skeleton()
    added = np.linalg.norm(np.diff(joints_of(out, skel) - joints_of(free, skel), axis=0), axis=-1)
    assert added.max() * 30 < 2.0, f"the bend moves a joint {added.max() * 30:.1f} m/s faster than the walk does"


@pytest.mark.parametrize("speed", [1.2, 2.4, 3.6, 4.8])
def test_no_limb_is_bent_out_of_a_wall_faster_than_a_person_moves_one(wall, speed):
    """Walked past at a run, the arm is in the wall for two or three frames: out and back in that time is a
    pop. The bend may leave it in rather than make any limb joint faster than 4 m/s where it was slower."""
    from core.motion.postopt import bend_out

    m, _, _ = _standing(np.zeros(FRAMES), "walk")
    trans = m.trans.copy()
    trans[:, 0] = np.linspace(-0.9, -0.9 + 2 * speed, FRAMES)
    m = replace(m, trans=trans)
    out = bend_out(m, wall, True, True, PostOptConfig())
    skel = anny_body().skeleton()
    before, after = (np.linalg.norm(np.diff(joints_of(x, skel), axis=0), axis=-1) for x in (m, out))
    assert (after <= np.maximum(before, 4.0 / 30) + 2e-3).all(), f"a joint at {after.max() * 30:.1f} m/s"


def test_an_arm_bent_out_of_a_wall_eases_out_without_wobbling(wall):
    """Walked past at 0.6 m/s, the arm is bent out over some 20 frames. Adam's first steps turn every joint by
    its full rate, and a bend kept from them jolted limb joints more than 3 cm/frame^2 on 12 frames (a lying foot
    shaken so was held off its sofa): what the bend moves each joint by changes smoothly from frame to frame."""
    from core.motion.postopt import bend_out

    m, _, _ = _standing(np.zeros(FRAMES), "walk")
    trans = m.trans.copy()
    trans[:, 0] = np.linspace(-0.9, 0.3, FRAMES)
    m = replace(m, trans=trans)
    out = bend_out(m, wall, True, True, PostOptConfig())
    skel = anny_body().skeleton()
    shift = joints_of(out, skel) - joints_of(m, skel)
    assert np.abs(shift).max() > 0.05  # it did bend
    jolt = np.linalg.norm(shift[2:] - 2 * shift[1:-1] + shift[:-2], axis=-1).max(1)
    assert (jolt > 0.03).sum() <= 3, f"the bend jolts a joint more than 3 cm/frame^2 on {(jolt > 0.03).sum()} frames"


def test_a_foot_the_legs_must_move_fast_to_free_is_not_left_in_the_bed():
    """Table 3's second held-out segment (test room 0), seed 1: held to a person's speed, the bend-out left a
    foot of its third sample 23 cm in the bed for 52 frames. A bend under that speed is kept only while it
    leaves no foot more than 3 cm in where the quickest way out does not."""
    from core.motion.complete import complete
    from core.motion.evaluate import quality_reports, test_cases
    from core.motion.training import load_motion_model

    case = test_cases(1, 2, 0)[1]
    raw = complete(case.scene, case.start, case.end, case.path, load_motion_model(), 5, 1)
    out = [postoptimise(m, case.scene.support, case.start, case.end, path=case.path) for m in raw]
    sunk = [int(q.sinks.sum()) for q in quality_reports([out], [case])]
    assert max(sunk) <= 20, f"feet more than 2 cm under their support on {sunk} frames of the samples"


def test_an_arm_in_a_wall_at_a_fixed_anchor_eases_out_of_it(wall):
    """The anchor frame keeps its arm where it is, in the wall: the bend eases out from it rather than take
    the arm out on the next frame (a wrist in a mattress at a get-up's first frame swung 20 cm from it): no
    faster than a person moves an arm briskly."""
    from core.motion.postopt import bend_out

    m, _, _ = _standing(np.zeros(FRAMES), "walk")
    trans = m.trans.copy()
    trans[:, 0] = np.linspace(0.3, 0.9, FRAMES)  # the arm starts in the wall and walks out of it
    m = replace(m, trans=trans)
    assert scene_fit(m, wall, step=1).clearance[0] < -0.05
    out = bend_out(m, wall, True, False, PostOptConfig())
    skel = anny_body().skeleton()
    added = np.linalg.norm(np.diff(joints_of(out, skel) - joints_of(m, skel), axis=0), axis=-1)
    assert np.allclose(out.rotations[0], m.rotations[0])
    assert added[0].max() * 30 < 2.5, f"the bend takes a joint {added[0].max() * 100:.0f} cm from the anchor's frame"


def _boxes(*boxes: tuple[tuple[float, float, float], tuple[float, float, float]]) -> SDFGrid:
    """The floor and axis-aligned boxes (lo, hi corners), 4 cm voxels."""
    lo = np.array([-1.0, -1.2, -0.5])
    shape = (51, 61, 76)
    p = np.stack(np.meshgrid(*(lo[i] + 0.04 * np.arange(shape[i]) for i in range(3)), indexing="ij"), -1)
    out = p[..., 2]
    for a, b in boxes:
        a, b = np.asarray(a), np.asarray(b)
        q = np.abs(p - (a + b) / 2) - (b - a) / 2
        out = np.minimum(out, np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0))
    return SDFGrid(torch.tensor(lo, dtype=torch.float32), 0.04, torch.from_numpy(out.astype(np.float32)))


def test_on_furniture_an_arm_down_on_something_holds_the_body_up():
    """A body standing on a bed 6 cm above it is lowered onto it, unless its hand is down on the shelf beside
    the bed: then the arm props it, and lowering it would drive the hand into the shelf."""
    from core.motion.postopt import PostOptConfig, push_out

    bed_top = 0.45
    m, _, _ = _standing(np.full(FRAMES, bed_top + 0.06), "stand")
    with torch.no_grad():  # the rest pose's arms stretch out sideways: the left hand is the highest-y vertex
        v = anny_body().forward(m.pose(slice(0, 1)), topology="scoring").vertices[0].numpy()
    hand = v[v[:, 1].argmax()]
    bed = ((-1.0, -0.4, -0.5), (1.0, 0.4, bed_top))
    shelf = ((-1.0, hand[1] - 0.2, -0.5), (1.0, hand[1] + 0.2, hand[2] - 0.01))  # the hand 1 cm into it
    lowered = push_out(m, _boxes(bed), PostOptConfig())
    assert scene_fit(lowered, _boxes(bed), step=1).clearance[8:-8].max() < 0.02  # the ends are fixed: it eases
    propped = push_out(m, _boxes(bed, shelf), PostOptConfig())
    assert np.allclose(propped.trans, m.trans, atol=0.005)


def test_the_legs_of_the_anchor_frames_are_left_as_the_anchors_have_them(floor):
    from core.motion.postopt import PostOptConfig, plant_feet

    m, _, _ = _standing(np.zeros(FRAMES), "walk")
    m.rotations[:, 4] = [0.3, 0.0, 0.0]  # knees bent: the IK's hinge convention need not give them back
    m.rotations[:, 5] = [0.3, 0.0, 0.0]
    out = plant_feet(m, PostOptConfig())
    assert np.allclose(out.rotations[[0, -1]], m.rotations[[0, -1]], atol=1e-6)


def test_settling_lowers_what_still_floats_without_putting_anything_in(floor):
    from core.motion.postopt import PostOptConfig, settle

    m, start, end = _standing(_bump(0.06), "walk")
    out = settle(m, floor, PostOptConfig())
    after = scene_fit(out, floor, step=1)
    assert after.max_float < 0.02 and after.max_sink < 0.005
    assert np.array_equal(out.trans[[0, -1]], m.trans[[0, -1]]) and np.array_equal(out.rotations, m.rotations)
    assert np.abs(np.diff(out.trans[:, 2], 2)).max() < 0.01  # lowered smoothly


def test_settling_a_body_that_floats_for_a_few_frames_does_not_drop_it_in_one(floor):
    """A body lifted 12 cm off the floor for ten frames: what settling lowers it by changed by 10 cm from one
    frame to the next (a teleport where the motion had none). It changes at settle_speed at most, and
    puts nothing into the floor."""
    from core.motion.postopt import settle

    lift = np.zeros(FRAMES)
    lift[25:35] = 0.12
    m, _, _ = _standing(lift, "stand")
    cfg = PostOptConfig()
    out = settle(m, floor, cfg)
    assert np.abs(np.diff(m.trans[:, 2] - out.trans[:, 2])).max() <= cfg.settle_speed / m.fps + 1e-6
    assert (m.trans[29:31, 2] - out.trans[29:31, 2]).min() > 0.06  # it does come down
    assert scene_fit(out, floor, step=1).max_sink < 0.01


def test_the_seed_whose_toes_went_under_the_floor_slab_keeps_them_above_it():
    """studio, sit -> stand -> walk, seed 5: standing up, its toes had gone 10.6 cm under the 5 cm floor
    slab, where the signed distance reads "outside"; the clean-up now reads the floor from above."""
    from core.metrics.motion_quality import motion_quality
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    pipeline = Pipeline(resolve_scene("studio"))
    motion = pipeline.run(Request.of("sit,stand,walk", seed=5, samples=1, optimise_motion=True)).motion
    q = motion_quality(motion, pipeline.motion_scene.support)
    assert q.feet_under.max() <= q.bounds.feet_under_max, f"{q.feet_under.max():.3f} m at frame {q.feet_under.argmax()}"
    assert q.sinks.mean() <= 0.005


def test_a_gliding_walk_steps_where_the_network_says_its_feet_are_down():
    """The network's legs glide along with the pelvis, but its predicted contacts alternate: the clean-up
    pins each stance and swings the foot from one pin to the next, so the body takes real steps, its feet
    on the floor and not in it. Both ends are anchors gliding 5 cm deep in the floor (as the network's legs
    are), and the last stance, which holds the end, is pinned where the end anchor has the foot, 0.47 m on
    from where it lands and out of the leg's reach for five frames, where the foot hovers: of the 60 frames,
    9 have no foot planted, all of them there. Out of reach, the foot once pointed its toes 4 cm into the
    floor, which the report read as planted."""
    from core.metrics.motion_quality import motion_quality
    from core.motion.postopt import plant_feet

    glide, _, _ = _standing(np.zeros(FRAMES), "walk")
    glide.trans[:, 0] = np.arange(FRAMES) * 1.0 / 30  # 1 m/s over 2 s, legs still
    glide.trans[:, 2] -= 0.05  # a walking pelvis rides lower than a standing one: the knees bend to reach
    phase = np.arange(FRAMES) % 30  # a step every 15 frames (2 steps/s), 3 frames of double support
    left, right = phase < 18, (phase >= 15) | (phase < 3)
    glide.contacts = np.stack([left, right, left, right], 1).astype(float)
    before = motion_quality(glide).stretches[0]
    report = motion_quality(plant_feet(glide, PostOptConfig()))
    after = report.stretches[0]
    assert before.planted_share < 0.5 and before.skate / 30 > 0.02
    assert after.planted_share >= 0.85 and after.skate / 30 < 0.016, after
    assert report.planted[6:44].any(1).all(), np.flatnonzero(~report.planted.any(1))
    assert report.feet_under[6:-6].max() < 0.015  # the end frames are the anchors', 5 cm in the floor here
    # 0.5 m steps, the first from the start anchor's foot (0.77 m: that foot stood back, at the start's pin)
    assert 0.4 <= after.step_length <= 0.8 and 1.7 <= after.cadence <= 2.3, after


def test_the_clean_up_does_not_jolt_a_walking_pelvis():
    """studio, lie -> sit -> stand -> walk -> squat, seed 0: the clean-up took the walks' pelvis jerk from
    96 to 173 m/s^3 (the real clips: 75) by following the gait's clearance frame by frame when it lowered
    what floats and by pushing feet out of the floor step by step. Held to 1.5x the real clips."""
    from core.data.deepmimic import reference_clips
    from core.metrics.motion_quality import motion_quality
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    pipeline = Pipeline(resolve_scene("studio"))
    motion = pipeline.run(Request.of("lie,sit,stand,walk,squat", seed=0, samples=1)).motion
    walks = motion_quality(motion, pipeline.motion_scene.support).stretches
    real = [s.jerk for m in reference_clips().values() for s in motion_quality(m).stretches]
    assert walks and np.median([s.jerk for s in walks]) <= 1.5 * np.median(real), [round(s.jerk) for s in walks]


def test_a_foot_planted_afresh_steps_to_its_new_pin_and_its_knee_follows():
    """bedroom, lie -> sit -> stand -> walk -> squat, seed 1: the network glided a foot it said was down, the
    clean-up planted it afresh each contact_drift (0.6 m) and the foot jumped 21 cm in a frame to the new pin;
    a knee a centimetre off its hip-ankle line bent along that centimetre, and jumped. Here both feet glide
    "down" at 1 m/s: they step to each new pin, no knee or foot joint popping (8.8 m/s before)."""
    from core.body.skeleton import INDEX
    from core.metrics.motion_quality import QualityBounds
    from core.motion.postopt import plant_feet

    glide, _, _ = _standing(np.zeros(FRAMES), "walk")
    glide.trans[:, 0] = np.arange(FRAMES) * 1.0 / 30  # 1 m/s over 2 s, legs still, both feet "down"
    glide.trans[:, 2] -= 0.05
    glide.contacts = np.ones((FRAMES, 4))
    joints = [INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("knee", "ankle", "foot")]
    out = joints_of(plant_feet(glide, PostOptConfig()), anny_body().skeleton())[:, joints]
    speed = np.linalg.norm(np.diff(out, axis=0), axis=-1) * 30
    worst = np.unravel_index(speed.argmax(), speed.shape)
    assert speed.max() < QualityBounds().pop_speed, f"{speed.max():.1f} m/s at frame {worst[0]}, joint {worst[1]}"


def test_a_body_gliding_on_both_feet_is_never_let_go_of_both():
    """bedroom, lie -> sit -> stand -> walk -> squat, seed 1: the network glided off at up to 1.8 m/s saying
    both feet were down; heel and toe were planted afresh each on its own, so one always held the foot, which
    never stepped, and both feet dragged 3-15 cm up for 35 frames. Here a 1.2 m/s glide on both feet: a foot
    lets go as a whole and never while the other one is let go (a planted foot in 55 % of frames before)."""
    from core.metrics.motion_quality import motion_quality
    from core.motion.postopt import plant_feet

    glide, _, _ = _standing(np.zeros(FRAMES), "walk")
    glide.trans[:, 0] = np.arange(FRAMES) * 1.2 / 30
    glide.trans[:, 2] -= 0.05
    glide.contacts = np.ones((FRAMES, 4))
    (walk,) = motion_quality(plant_feet(glide, PostOptConfig())).stretches
    assert walk.planted_share >= 0.65 and walk.step_length > 0.1, walk


def test_feet_the_network_swings_through_a_bed_stand_on_it_and_step_off_its_edge():
    """bedroom, lie -> sit -> stand -> walk -> squat, seed 9: getting up, the network swings both legs down
    through the mattress, the ankles 25-28 cm inside it, and reaches the floor past its edge a quarter of a
    second later. Bent out of it afterwards, the legs found another way out from frame to frame and whipped a
    foot 1.2 m in one frame; a foot over the bed now stands on its top, and steps off the edge."""
    from core.body.skeleton import JOINTS
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    pipeline = Pipeline(resolve_scene("bedroom"))
    runs = [pipeline.run(Request.of("lie,sit,stand,walk,squat", seed=9, samples=1, optimise_anchors=True,
                                    optimise_motion=clean)) for clean in (False, True)]
    support = pipeline.motion_scene.support
    feet = anny_body().foot_vertices()

    def deepest(m: Motion) -> float:
        with torch.no_grad():
            v = anny_body().forward(m.pose(), m.phenotype, topology="scoring").vertices[:, feet]
        return float(support.depth(v.numpy()).max())

    raw, out = (r.segments[0][0] for r in runs)
    assert deepest(raw) > 0.2, "the network's get-up no longer puts its feet in the bed: rebuild this test"
    assert deepest(out) <= 0.03, f"a foot {deepest(out) * 100:.1f} cm under its support"
    step = np.linalg.norm(np.diff(joints_of(out, anny_body().skeleton(out.phenotype)), axis=0), axis=-1)
    t, j = np.unravel_index(np.argmax(step), step.shape)
    assert step.max() <= 0.15, f"the {JOINTS[j]} moves {step.max() * 100:.0f} cm from frame {t} to {t + 1}"


def test_a_foot_the_body_walks_away_from_is_never_held_with_a_straight_leg():
    """apartment, lie -> sit -> stand -> walk -> squat, seed 2, frames 179-184: the network said a foot was down
    while the body walked on; held there, the leg straightened (the IK's reach) and its knee snapped back at
    6 m/s as the foot let go. Here a body walks 1.4 m/s on with its left foot "down" for a second: the pin
    slides after it, the leg stays bent, the knee moves at human speed."""
    from core.body.skeleton import INDEX
    from core.data.legik import Leg
    from core.metrics.motion_quality import QualityBounds
    from core.motion.postopt import plant_feet

    glide, _, _ = _standing(np.zeros(FRAMES), "walk")
    glide.trans[:, 0] = np.arange(FRAMES) * 1.4 / 30
    glide.trans[:, 2] -= 0.05
    glide.contacts = np.zeros((FRAMES, 4))
    glide.contacts[10:40, [0, 2]] = 1.0  # the left ankle and ball
    skeleton = anny_body().skeleton()
    held = PostOptConfig(contact_drift=5.0)  # one pin for the whole stance, as where the network's foot stands
    j = joints_of(plant_feet(glide, held), skeleton)
    leg = Leg.of(skeleton, "left")
    stretch = np.linalg.norm(j[:, leg.ankle] - j[:, leg.hip], axis=1) / (np.linalg.norm(leg.thigh) + np.linalg.norm(leg.shin))
    knee = np.linalg.norm(np.diff(j[:, INDEX["left_knee"]], axis=0), axis=1) * 30
    inner = stretch[8:-8]  # the end frames are the anchors' (straight legs here), held as they are
    assert inner.max() < 0.98, f"the leg reaches {inner.max():.3f} of its length"
    assert knee.max() < QualityBounds().pop_speed, f"the knee at {knee.max():.1f} m/s"


def test_the_push_out_never_throws_the_pelvis(floor):
    """bedroom, lie -> sit -> stand -> walk -> squat, seed 9: a network leg 28 cm inside the bed as it gets up had
    the push-out's offset follow the depth frame by frame, 11 frames over 3 m/s (every teleport of the quality
    sweep, 62, was the push-out's; the networks' own motions had none). Here a body dips 20 cm into the floor
    for three frames: its offset changes no faster than push_speed."""
    from core.motion.postopt import push_out

    dip = np.zeros(FRAMES)
    dip[29:32] = -0.2
    m, _, _ = _standing(dip, "walk")
    cfg = PostOptConfig()
    out = push_out(m, floor, cfg)
    step = np.linalg.norm(np.diff(out.trans - m.trans, axis=0), axis=1) * 30
    assert step.max() <= cfg.push_speed + 1e-3, f"{step.max():.2f} m/s"
    assert np.abs(out.trans - m.trans).max() > 0.05  # it still pushes
    free = push_out(m, floor, replace(cfg, push_speed=1e3))  # unlimited, the offset follows the dip faster
    assert np.linalg.norm(np.diff(free.trans - m.trans, axis=0), axis=1).max() * 30 > 2 * cfg.push_speed


def _grounded() -> dict[str, float]:
    """Each foot joint's height standing flat on the floor (the default body)."""
    from core.metrics.physical import FOOT_JOINTS, grounded_heights

    return dict(zip(FOOT_JOINTS, grounded_heights(anny_body().skeleton(), anny_body().standing_pelvis_height())))


def _walking_over_the_left_foot() -> Motion:
    """A body gliding on at 1 m/s, legs still, its left foot "down" for frames 10-29, then its right."""
    glide, _, _ = _standing(np.zeros(FRAMES), "walk")
    glide.trans[:, 0] = np.arange(FRAMES) * 1.0 / 30
    glide.trans[:, 2] -= 0.05
    glide.contacts = np.zeros((FRAMES, 4))
    glide.contacts[10:30, [0, 2]] = 1.0  # the left ankle and ball...
    glide.contacts[30:, [1, 3]] = 1.0  # ...then the right foot
    return glide


def test_a_foot_the_hip_walks_on_from_rolls_onto_its_ball():
    """Of the walking frames without a planted foot (seeds 0-3), 85 % wanted a stance leg longer than the leg:
    the foot, held flat, slid after the hip. Here a body walks on at 1 m/s with its left foot down for two
    thirds of a second: the heel lifts and the ball stays where it stood, on the floor."""
    from core.data.legik import Leg
    from core.motion.postopt import plant_feet

    glide = _walking_over_the_left_foot()
    skeleton, grounded = anny_body().skeleton(), _grounded()
    # The pelvis not let sink: what a sinking pelvis leaves out of reach rolls the same way
    j = joints_of(plant_feet(glide, PostOptConfig(contact_drift=5.0, drop_max=0.0)), skeleton)
    leg = Leg.of(skeleton, "left")
    ball, ankle = j[11:30, leg.foot], j[11:30, leg.ankle]  # the pin eases in over the stance's first frame
    assert np.linalg.norm(ball[:, :2] - ball[0, :2], axis=1).max() < 0.01, "the ball slid"
    assert np.abs(ball[:, 2] - grounded["left_foot"]).max() < 0.01, "the ball left the floor"
    assert ankle[-1, 2] - grounded["left_ankle"] > 0.025, "the heel stayed down"


def test_between_steps_the_pelvis_sinks_so_the_standing_foot_reaches_the_floor():
    """office seed 0, frames 150-155: held at the leg's reach, the landing foot hovered 5-7 cm up while the
    trailing one rolled off its ball, and the body was in the air. Here the foot a body walks over at 1 m/s
    lands flat and stays flat; the pelvis sinks smoothly, never more than drop_max, the ends as they were."""
    from core.data.legik import Leg
    from core.motion.postopt import plant_feet

    glide = _walking_over_the_left_foot()
    skeleton, grounded = anny_body().skeleton(), _grounded()
    leg = Leg.of(skeleton, "left")
    cfg = PostOptConfig(contact_drift=5.0)
    held = joints_of(plant_feet(glide, replace(cfg, drop_max=0.0)), skeleton)
    assert held[10:30, leg.ankle, 2].max() - grounded["left_ankle"] > 0.03  # the heel lands and leaves in the air
    out = plant_feet(glide, cfg)
    ankle = joints_of(out, skeleton)[10:30, leg.ankle, 2] - grounded["left_ankle"]
    assert np.abs(ankle).max() < 0.01, f"the heel {100 * np.abs(ankle).max():.1f} cm off the floor"
    drop = glide.trans[:, 2] - out.trans[:, 2]
    assert drop.max() <= cfg.drop_max + 1e-6 and drop.min() >= -1e-6 and drop[0] == drop[-1] == 0
    assert np.abs(np.diff(drop)).max() * 30 < 0.5  # m/s: it sinks and rises at a walk's pace


def test_a_foot_the_network_points_toes_down_stands_on_the_floor_not_in_it():
    """The network points a foot it stands on toes down as often as not: with its ankle on the floor, the ball
    went 3-6 cm into it (the push-out and bend-out then took the foot off its pin). The foot pitches up."""
    from core.data.legik import Leg
    from core.motion.postopt import plant_feet

    m, _, _ = _standing(np.zeros(FRAMES), "walk")
    m.trans[:, 0] = 0.0
    leg = Leg.of(anny_body().skeleton(), "left")
    m.rotations[:, leg.ankle] = [0.5, 0.0, 0.0]  # 29 degrees about the ankle's x axis: toes down
    m.contacts = np.ones((FRAMES, 4))
    skeleton, grounded = anny_body().skeleton(), _grounded()
    assert joints_of(m, skeleton)[:, leg.foot, 2].min() < grounded["left_foot"] - 0.02  # the ball under the floor
    out = plant_feet(m, PostOptConfig())
    with torch.no_grad():
        v = anny_body().forward(out.pose(), topology="scoring").vertices.numpy()
    feet = anny_body().foot_vertices("scoring")
    inner = slice(5, -5)  # the end frames are the anchors', left as they are
    assert joints_of(out, skeleton)[inner, leg.foot, 2].min() > grounded["left_foot"] - 0.005
    assert v[inner][:, feet, 2].min() > -0.01, f"a foot {100 * -v[inner][:, feet, 2].min():.1f} cm in the floor"



def test_a_standing_foot_the_network_tips_onto_its_edge_stands_on_its_sole():
    """The network tips a foot it stands on onto an edge (7 degrees at the 75th percentile of the sweep's walking
    stances, 30 at the 95th), the edge 1-4 cm in the floor, and the push-out lifted the whole body off the other
    foot. Here a foot rolled 20 degrees stands flat: level from side to side, no part of it in the floor."""
    from core.data.legik import Leg
    from core.motion.postopt import plant_feet

    m, _, _ = _standing(np.zeros(FRAMES), "walk")
    m.trans[:, 0] = 0.0
    skeleton = anny_body().skeleton()
    leg = Leg.of(skeleton, "left")
    m.rotations[:, leg.ankle] = [0.0, 0.0, np.radians(20)]  # about the foot's long axis
    m.contacts = np.ones((FRAMES, 4))
    out = plant_feet(m, PostOptConfig())
    _, glob = skeleton.forward_kinematics(torch.from_numpy(out.trans.astype(np.float64)), out.pose().rotations.double())
    inner = slice(5, -5)  # the end frames are the anchors', left as they are
    tilt = np.degrees(np.arcsin(np.abs(glob.numpy()[inner, leg.ankle, 2, 0])))
    assert tilt.max() < 3.0, f"the foot still tipped {tilt.max():.1f} degrees"
    with torch.no_grad():
        v = anny_body().forward(out.pose(), topology="scoring").vertices.numpy()
    left = anny_body().foot_vertices("scoring") & (v[0, :, 0] > 0)
    assert v[inner][:, left, 2].min() > -0.01, f"the foot {100 * -v[inner][:, left, 2].min():.1f} cm in the floor"

"""The DeepMimic clips retargeted to SMPL-22 (core.data.deepmimic) and shipped in assets/motions.

All but the last tests read the shipped npz files, so they run without pybullet.
"""

import importlib.util
import json
import math

import numpy as np
import pytest

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX, heading_of
from core.data import deepmimic as dm
from core.data.motion import load_motion
from core.errors import UserError

TRAIN = ("walk", "run", "getup_faceup", "getup_facedown", "crawl", "walker_walk_forward")
EVAL = ("eval_turn_left0", "eval_turn_left1", "eval_turn_right0", "eval_turn_right1")
HAS_PYBULLET = importlib.util.find_spec("pybullet") is not None


@pytest.fixture(scope="module")
def clips():
    return {name: load_motion(dm.MOTIONS_DIR / f"{name}.npz") for name in TRAIN + EVAL}


@pytest.fixture(scope="module")
def joints(clips):
    """World SMPL-22 joint positions (T, 22, 3) of every clip on the default Anny skeleton."""
    skeleton = anny_body().skeleton()
    out = {}
    for name, m in clips.items():
        pose = m.pose()
        out[name] = skeleton.forward_kinematics(pose.trans, pose.rotations)[0].numpy()
    return out


def _up(m):
    """(T,) world-z component of the body's up axis (SMPL y): 1 upright, 0 lying."""
    return m.pose().rotations[:, 0, 2, 1].numpy()


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --- files and metadata -------------------------------------------------------------------------------

def test_every_clip_is_shipped_at_30_fps_with_finite_rotations(clips):
    for name, m in clips.items():
        assert m.fps == 30.0, name
        assert len(m) >= 20, name
        assert np.isfinite(m.rotations).all() and np.isfinite(m.trans).all(), name
        assert m.meta["source"].startswith("pybullet_data/data/motions/"), name
        assert "zlib" in m.meta["licence"] and m.meta["fps"] == 30.0, name
        assert m.meta["retarget"]["translation_scale"] == pytest.approx(0.95, abs=0.05), name


def test_turn_clips_are_marked_for_evaluation_only(clips):
    for name, m in clips.items():
        reserved = name in EVAL
        assert m.meta["reserved_for_evaluation"] is reserved, name
        assert (m.meta["split"] == "evaluation") is reserved, name
        assert name.startswith("eval_") is reserved
        if reserved:
            assert m.meta["source"].split("/")[-1].startswith("turn_")
            assert "never train" in m.meta["note"]
    assert {p.stem for p in dm.training_clips()} == set(TRAIN)


# --- the walk -----------------------------------------------------------------------------------------

def test_walk_keeps_its_forward_speed_and_faces_where_it_walks(clips):
    for name in ("walk", "walker_walk_forward"):
        m = clips[name]
        step = m.trans[-1, :2] - m.trans[0, :2]
        speed = np.linalg.norm(step) / ((len(m) - 1) / m.fps)
        assert 0.8 < speed < 1.3, (name, speed)  # the source clip walks at ~0.98 m/s, scaled by ~0.95
        heading = heading_of(m.pose().rotations[:, 0]).numpy()
        walking = math.atan2(step[1], step[0])
        off = np.angle(np.exp(1j * (heading - walking)))
        assert np.abs(off).max() < math.radians(20), (name, np.degrees(off))  # the pelvis sways, never turns away
        assert _up(m).min() > 0.9


def test_walk_feet_alternate(clips, joints):
    m, j = clips["walk"], joints["walk"]
    forward = _unit(m.trans[-1, :2] - m.trans[0, :2])
    left, right = j[:, INDEX["left_ankle"]], j[:, INDEX["right_ankle"]]
    for foot in (left, right):
        assert np.ptp(foot[:, 2]) > 0.1  # each foot lifts clearly in its swing
    assert np.corrcoef(left[:, 2], right[:, 2])[0, 1] < -0.3  # one swings while the other stands
    ahead_l, ahead_r = (left[:, :2] - m.trans[:, :2]) @ forward, (right[:, :2] - m.trans[:, :2]) @ forward
    assert np.corrcoef(ahead_l, ahead_r)[0, 1] < -0.7  # left ahead when right behind, and back
    assert (ahead_l - ahead_r).max() > 0.3 and (ahead_r - ahead_l).max() > 0.3  # real strides both ways


def test_walk_stance_feet_do_not_skate(joints):
    """Stance (per joint, per frame pair): the joint is within 5 cm of its lowest height over the clip, lower
    than the same joint of the other foot, and moves less than 1 cm vertically between the two frames (a foot
    landing or lifting off is not planted). Both the ankle and the toe joint (SMPL '*_foot') are checked."""
    j = joints["walk"]
    for part in ("ankle", "foot"):
        for side, other in (("left", "right"), ("right", "left")):
            a, b = j[:, INDEX[f"{side}_{part}"]], j[:, INDEX[f"{other}_{part}"]]
            low = (a[:, 2] < a[:, 2].min() + 0.05) & (a[:, 2] <= b[:, 2])
            stance = low[1:] & low[:-1] & (np.abs(np.diff(a[:, 2])) < 0.01)
            assert stance.sum() >= 10, (side, part)  # about half the cycle
            slide = np.linalg.norm(np.diff(a[:, :2], axis=0), axis=1)[stance]
            assert slide.max() < 0.02, (side, part, slide.max())  # metres per frame at 30 fps


# --- floor and pose sanity ------------------------------------------------------------------------------

def test_no_joint_goes_below_the_floor(joints):
    for name, j in joints.items():
        assert j[..., 2].min() > -0.02, name


def test_clips_touch_the_floor(clips, joints):
    # Walking, crawling and getting up all keep something on the ground most of the time.
    for name in ("walk", "crawl", "getup_faceup", "getup_facedown"):
        lowest = joints[name][..., 2].min(1)
        assert np.median(lowest) < 0.12, name
    for name, m in clips.items():
        lo, hi = m.meta["retarget"]["lowest_vertex_m"]
        assert lo > -0.01, name  # no mesh vertex deeper than 1 cm on any frame


def test_knees_bend_forward(clips, joints):
    """The shin turns backwards about the thigh's hinge axis (SMPL x, the body's left), never forwards."""
    for name, m in clips.items():
        glob = anny_body().skeleton().forward_kinematics(m.pose().trans, m.pose().rotations)[1].numpy()
        j = joints[name]
        for side in ("left", "right"):
            hip, knee, ankle = (INDEX[f"{side}_{k}"] for k in ("hip", "knee", "ankle"))
            thigh, shin = _unit(j[:, knee] - j[:, hip]), _unit(j[:, ankle] - j[:, knee])
            bend = np.einsum("ti,ti->t", np.cross(thigh, shin), glob[:, hip, :, 0])  # sin(knee angle)
            assert bend.min() > -0.02, (name, side, bend.min())
            assert bend.max() > 0.3, (name, side)  # and every clip bends them clearly


def test_getup_clips_start_lying_and_end_standing(clips):
    standing = anny_body().standing_pelvis_height()
    for name in ("getup_faceup", "getup_facedown"):
        m, up = clips[name], _up(clips[name])
        assert m.trans[:5, 2].max() < 0.3, name  # pelvis near the floor
        assert np.abs(up[:5]).max() < 0.5, name  # body horizontal
        assert abs(m.trans[-1, 2] - standing) < 0.05, (name, m.trans[-1, 2], standing)
        assert up[-5:].min() > 0.9, name
    # Face up: the body's forward axis (SMPL z) points at the sky; face down, at the floor.
    fwd_z = {n: clips[n].pose().rotations[0, 0, 2, 2].item() for n in ("getup_faceup", "getup_facedown")}
    assert fwd_z["getup_faceup"] > 0.7 and fwd_z["getup_facedown"] < -0.7


def test_turn_clips_turn_the_way_they_are_named(clips):
    for name in EVAL:
        heading = heading_of(clips[name].pose().rotations[[0, -1], 0]).numpy()
        turn = math.degrees(np.angle(np.exp(1j * (heading[1] - heading[0]))))
        assert (turn > 20) if "left" in name else (turn < -20), (name, turn)


# --- parsing and floor logic (no pybullet needed) ----------------------------------------------------------

def _frame(duration=1 / 30):
    q = [1.0, 0.0, 0.0, 0.0]
    return [duration, 0.0, 0.85, 0.0, *q, *q, *q, *q, -0.3, *q, *q, 0.2, *q, -0.3, *q, *q, 0.2]


def test_parse_and_resample_a_small_clip(tmp_path):
    frames = [_frame(1 / 60) for _ in range(7)]
    for k, f in enumerate(frames):
        f[1] = 0.1 * k  # root moves 6 m/s along +x
    path = tmp_path / "tiny.txt"
    path.write_text(json.dumps({"Loop": "none", "Frames": frames}))
    clip = dm.parse_clip(path)
    assert clip.duration == pytest.approx(0.1) and clip.joints["left_knee"][0] == pytest.approx(-0.3)
    assert clip.root_quat[0] == pytest.approx([0, 0, 0, 1])  # stored w x y z, held x y z w
    out = dm.resample(clip, 30.0)
    assert len(out.times) == 4 and out.root_pos[:, 0] == pytest.approx([0.0, 0.2, 0.4, 0.6])


def test_bad_files_get_one_clear_error(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("{not json")
    with pytest.raises(UserError, match="not a DeepMimic motion file"):
        dm.parse_clip(bad)
    bad.write_text(json.dumps({"Loop": "wrap", "Frames": [[0.1] * 20, [0.1] * 20]}))
    with pytest.raises(UserError, match="44 numbers"):
        dm.parse_clip(bad)
    with pytest.raises(UserError, match="does not exist"):
        dm.parse_clip(tmp_path / "missing.txt")


def test_floor_lift_rests_contacts_on_the_floor_and_keeps_flight():
    lowest = np.array([-0.05] * 10 + [0.10] * 5 + [-0.05] * 10)  # before the lift
    contact = np.array([True] * 10 + [False] * 5 + [True] * 10)
    lift = dm.floor_lift(lowest, contact)
    after = lowest + lift
    assert after.min() > -dm.FLOOR_TOLERANCE - 1e-9
    assert np.abs(after[:6]).max() < 0.005 and np.abs(after[-6:]).max() < 0.005
    assert after[12] > 0.1  # the flight phase stays in the air


# --- re-import from pybullet_data ----------------------------------------------------------------------

@pytest.mark.skipif(not HAS_PYBULLET, reason="pybullet is not installed (pip install 'scenemotion[mocap]')")
def test_reimport_matches_the_shipped_clips_and_pybullet_kinematics(clips, tmp_path):
    import pybullet
    import pybullet_data

    src = dm.pybullet_motions_dir()
    paths = dm.import_all(tmp_path, names=["walk", "getup_faceup"])
    for path in paths:
        fresh, shipped = load_motion(path), clips[path.stem]
        assert len(fresh) == len(shipped)
        assert np.allclose(fresh.trans, shipped.trans, atol=1e-4), path.stem
        assert np.allclose(fresh.pose().rotations, shipped.pose().rotations, atol=1e-4), path.stem
        assert fresh.meta["source"] == shipped.meta["source"]

    # The parser and the humanoid's kinematics agree with pybullet's own, and every limb of the
    # retargeted skeleton points where the humanoid's does.
    clip = dm.resample(dm.parse_clip(src / dm.CLIPS["getup_faceup"].source))
    ours = dm.humanoid_joint_positions(clip, clamp=False)  # pybullet does not clamp a reset
    client = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
        body = pybullet.loadURDF("humanoid/humanoid.urdf", globalScaling=dm.URDF_SCALE, useFixedBase=True,
                                 flags=pybullet.URDF_MAINTAIN_LINK_ORDER, physicsClientId=client)
        index = {pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode(): i
                 for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
        for k in range(0, len(clip.times), 9):
            pybullet.resetBasePositionAndOrientation(body, clip.root_pos[k].tolist(), clip.root_quat[k].tolist(),
                                                     physicsClientId=client)
            for name, value in clip.joints.items():
                target = value[k].tolist() if value.ndim == 2 else [float(value[k])]
                pybullet.resetJointStateMultiDof(body, index[name], target, physicsClientId=client)
            for name in (*clip.joints, "left_wrist", "right_wrist"):
                frame = pybullet.getLinkState(body, index[name], computeForwardKinematics=True,
                                              physicsClientId=client)[4]
                assert np.allclose(frame, ours[name][k], atol=1e-5), (k, name)
    finally:
        pybullet.disconnect(client)

    m = clips["getup_faceup"]
    pose = m.pose()
    j = anny_body().skeleton().forward_kinematics(pose.trans, pose.rotations)[0].numpy()
    world = {name: p @ dm.W.T for name, p in dm.humanoid_joint_positions(clip).items()}
    for side in ("left", "right"):
        for a, b in (("hip", "knee"), ("knee", "ankle"), ("shoulder", "elbow"), ("elbow", "wrist")):
            d_src = world[f"{side}_{b}"] - world[f"{side}_{a}"]
            d_out = j[:, INDEX[f"{side}_{b}"]] - j[:, INDEX[f"{side}_{a}"]]
            cos = np.sum(d_src * d_out, 1) / np.linalg.norm(d_src, axis=1) / np.linalg.norm(d_out, axis=1)
            assert cos.min() > math.cos(math.radians(0.5)), (side, a, b)

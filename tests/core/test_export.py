"""Round trips of the export formats (issue 7, deliverable 3): npz, BVH and GLB against FK and Anny."""

import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from core.body.anny_body import anny_body
from core.body.model import Phenotype
from core.body.rotations import axis_angle_to_matrix
from core.body.skeleton import NUM_JOINTS, PARENTS, Skeleton
from core.data.motion import Motion, load_motion
from core.errors import UserError
from core.export.amass import NUM_POSE_VALUES, amass_arrays, amass_npz_bytes, load_amass
from core.export.bvh import bvh_text, load_bvh
from core.export.gltf import MESH_NODE, glb_bytes
from core.export.writer import export_motion
from core.export.yup import YUP_FROM_ZUP

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = ROOT / "tools" / "gltf-validator"
MM = 1e-3


@pytest.fixture(scope="module")
def skeleton() -> Skeleton:
    return anny_body().skeleton()


@pytest.fixture(scope="module")
def walk() -> Motion:
    return load_motion(ROOT / "assets" / "motions" / "walk.npz")


@pytest.fixture(scope="module")
def wild() -> Motion:
    """Large rotations on every joint (angles up to 3 rad), a wandering root."""
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(12, NUM_JOINTS, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angles = rng.uniform(0.0, 3.0, size=(12, NUM_JOINTS, 1))
    return Motion(rng.uniform(-2, 2, size=(12, 3)), axes * angles, fps=24.0)


@pytest.fixture(scope="module")
def walk_glb(walk) -> bytes:
    return glb_bytes(walk)


def _fk(skeleton: Skeleton, motion: Motion) -> np.ndarray:
    rot = axis_angle_to_matrix(torch.from_numpy(motion.rotations.astype(np.float64)))
    joints, _ = skeleton.forward_kinematics(torch.from_numpy(motion.trans.astype(np.float64)), rot)
    return joints.numpy()


def _max_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b, axis=-1).max())


# --- npz -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("clip", ["walk", "wild"])
def test_npz_round_trip_reproduces_joints(clip, request, skeleton, tmp_path):
    motion = request.getfixturevalue(clip)
    path = tmp_path / "m.npz"
    path.write_bytes(amass_npz_bytes(motion, Phenotype()))
    back = load_amass(path)
    assert back.fps == motion.fps and len(back) == len(motion)
    assert _max_error(_fk(skeleton, back), _fk(skeleton, motion)) < MM
    assert load_motion(path).rotations.shape == motion.rotations.shape  # the project's own reader agrees


def test_npz_has_the_smplx_layout(walk):
    a = amass_arrays(walk, Phenotype())
    n = len(walk)
    assert a["poses"].shape == (n, NUM_POSE_VALUES) and a["pose_body"].shape == (n, 63)
    np.testing.assert_array_equal(a["poses"][:, :3], a["root_orient"])
    np.testing.assert_array_equal(a["poses"][:, 3:66], a["pose_body"])
    assert not a["poses"][:, 66:].any()  # jaw, eyes, hands: SMPL-22 has none
    assert a["pose_hand"].shape == (n, 90) and a["pose_eye"].shape == (n, 6)
    assert a["mocap_frame_rate"] == a["mocap_framerate"] == walk.fps
    assert str(a["gender"]) == "neutral" and a["betas"].shape == (16,)
    assert json.loads(str(a["meta"]))["body"]["phenotype"]["age"] == 0.5


def test_npz_reader_takes_smplh_poses_only(walk, tmp_path):
    poses = np.zeros((len(walk), 156), np.float32)
    poses[:, :66] = walk.rotations.reshape(len(walk), 66)
    np.savez(tmp_path / "h.npz", trans=walk.trans, poses=poses, mocap_framerate=np.float64(60.0))
    back = load_amass(tmp_path / "h.npz")
    np.testing.assert_array_equal(back.rotations, walk.rotations)
    assert back.fps == 60.0


def test_npz_reader_refuses_other_files(tmp_path):
    np.savez(tmp_path / "x.npz", something=np.zeros(3))
    with pytest.raises(UserError, match="x.npz"):
        load_amass(tmp_path / "x.npz")


# --- BVH -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("clip, scale", [("walk", 1.0), ("wild", 100.0)])
def test_bvh_round_trip_reproduces_joints(clip, scale, request, skeleton, tmp_path):
    motion = request.getfixturevalue(clip)
    path = tmp_path / "m.bvh"
    path.write_text(bvh_text(motion, skeleton, scale))
    back = load_bvh(path, scale)
    assert len(back.motion) == len(motion) and back.motion.fps == pytest.approx(motion.fps)
    torch.testing.assert_close(back.skeleton.offsets, skeleton.offsets, atol=1e-6, rtol=0)
    assert _max_error(_fk(back.skeleton, back.motion), _fk(skeleton, motion)) < MM


def test_bvh_header_declares_zxy_and_the_scale(walk, skeleton):
    text = bvh_text(walk, skeleton, 100.0)
    assert "ROOT pelvis" in text and text.count("JOINT ") == NUM_JOINTS - 1 and text.count("End Site") == 5
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" in text
    left_hip = text.split("JOINT left_hip")[1].split("OFFSET")[1].split()[:3]
    np.testing.assert_allclose([float(v) for v in left_hip], skeleton.offsets[1].numpy() * 100, atol=1e-4)


def test_bvh_reader_refuses_another_skeleton(tmp_path):
    (tmp_path / "o.bvh").write_text("HIERARCHY ROOT hips { OFFSET 0 0 0 CHANNELS 3 Zrotation Xrotation Yrotation "
                                    "End Site { OFFSET 0 1 0 } } MOTION Frames: 1 Frame Time: 0.04 0 0 0")
    with pytest.raises(UserError, match="SMPL-22"):
        load_bvh(tmp_path / "o.bvh")


# --- GLB -----------------------------------------------------------------------------------------


def _read_glb(data: bytes) -> tuple[dict, bytes]:
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    json_len, _ = struct.unpack_from("<I4s", data, 12)
    doc = json.loads(data[20:20 + json_len])
    bin_len, kind = struct.unpack_from("<I4s", data, 20 + json_len)
    assert kind == b"BIN\0"
    return doc, data[28 + json_len:28 + json_len + bin_len]


def _accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    flat = np.frombuffer(blob, dtype, acc["count"] * width, view["byteOffset"] + acc.get("byteOffset", 0))
    return flat.reshape(acc["count"], width).astype(np.float64)


def _trs(translation: np.ndarray, quat: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(quat).as_matrix()
    m[:3, 3] = translation
    return m


def _animated_globals(doc: dict, blob: bytes) -> np.ndarray:
    """(T, 22, 4, 4) joint world transforms (Y-up) from the nodes' TRS with the animation applied."""
    anim = doc["animations"][0]
    frames = doc["accessors"][anim["samplers"][0]["input"]]["count"]
    trans = {j: np.tile(doc["nodes"][j]["translation"], (frames, 1)) for j in range(NUM_JOINTS)}
    rot = {j: np.tile(doc["nodes"][j]["rotation"], (frames, 1)) for j in range(NUM_JOINTS)}
    for channel in anim["channels"]:
        out = _accessor(doc, blob, anim["samplers"][channel["sampler"]]["output"])
        {"translation": trans, "rotation": rot}[channel["target"]["path"]][channel["target"]["node"]] = out
    glob = np.zeros((frames, NUM_JOINTS, 4, 4))
    for t in range(frames):
        for j in range(NUM_JOINTS):
            local = _trs(trans[j][t], rot[j][t])
            glob[t, j] = local if j == 0 else glob[t, PARENTS[j]] @ local
    return glob


def test_glb_animation_reproduces_joints(walk_glb, walk, skeleton):
    doc, blob = _read_glb(walk_glb)
    joints_yup = _animated_globals(doc, blob)[..., :3, 3]
    assert _max_error(joints_yup @ YUP_FROM_ZUP, _fk(skeleton, walk)) < MM  # Y-up back to Z-up


def test_glb_wild_rotations_reproduce_joints(wild, skeleton):
    doc, blob = _read_glb(glb_bytes(wild))
    assert _max_error(_animated_globals(doc, blob)[..., :3, 3] @ YUP_FROM_ZUP, _fk(skeleton, wild)) < MM


def test_glb_bind_pose_matches_inverse_bind_matrices(walk_glb):
    doc, blob = _read_glb(walk_glb)
    rest = {j: _trs(np.array(doc["nodes"][j]["translation"]), np.array(doc["nodes"][j]["rotation"]))
            for j in range(NUM_JOINTS)}
    glob = {}
    for j in range(NUM_JOINTS):
        glob[j] = rest[j] if j == 0 else glob[PARENTS[j]] @ rest[j]
    ibm = _accessor(doc, blob, doc["skins"][0]["inverseBindMatrices"]).reshape(NUM_JOINTS, 4, 4).transpose(0, 2, 1)
    np.testing.assert_allclose(np.stack([glob[j] for j in range(NUM_JOINTS)]) @ ibm,
                               np.tile(np.eye(4), (NUM_JOINTS, 1, 1)), atol=1e-5)


def test_glb_skinning_lands_on_annys_mesh(walk_glb, walk):
    doc, blob = _read_glb(walk_glb)
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    verts, joints, weights = (_accessor(doc, blob, attrs[k]) for k in ("POSITION", "JOINTS_0", "WEIGHTS_0"))
    np.testing.assert_allclose(weights.sum(1), 1.0, atol=1e-6)
    assert weights.shape[1] == 4 and doc["nodes"][MESH_NODE]["skin"] == 0
    ibm = _accessor(doc, blob, doc["skins"][0]["inverseBindMatrices"]).reshape(NUM_JOINTS, 4, 4).transpose(0, 2, 1)
    skin = _animated_globals(doc, blob)[0] @ ibm  # frame 0
    homog = np.concatenate([verts, np.ones((len(verts), 1))], axis=1)
    per_joint = np.einsum("vkij,vj->vki", skin[joints.astype(int)], homog)[..., :3]
    skinned = (per_joint * weights[..., None]).sum(1) @ YUP_FROM_ZUP
    with torch.no_grad():
        anny = anny_body().forward(walk.pose(slice(0, 1))).vertices[0].double().numpy()
    error = np.linalg.norm(skinned - anny, axis=1)
    # Re-skinning Anny's 104-bone weights over 22 joints, 4 per vertex: millimetres on a walk.
    assert error.max() < 0.02 and error.mean() < 0.002, (error.max(), error.mean())


@pytest.mark.skipif(shutil.which("node") is None, reason="Node.js is not installed: cannot run the glTF validator")
@pytest.mark.skipif(not (VALIDATOR / "node_modules" / "gltf-validator").is_dir(),
                    reason="gltf-validator is not installed: run `npm ci --prefix tools/gltf-validator`")
def test_glb_passes_the_khronos_validator(walk_glb, tmp_path):
    path = tmp_path / "walk.glb"
    path.write_bytes(walk_glb)
    run = subprocess.run(["node", str(VALIDATOR / "validate.mjs"), str(path)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode in (0, 1), run.stderr
    issues = json.loads(run.stdout)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


# --- writer --------------------------------------------------------------------------------------


def test_export_writes_every_format_and_nothing_else(walk, tmp_path):
    result = export_motion(walk, tmp_path / "out", "walk", bvh_scale=100.0)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["walk.bvh", "walk.glb", "walk.npz"]
    assert result.files["glb"].read_bytes()[:4] == b"glTF"
    assert len(load_bvh(result.files["bvh"], 100.0).motion) == len(load_amass(result.files["npz"])) == len(walk)


def test_export_one_format_as_a_string(walk, tmp_path):
    assert list(export_motion(walk, tmp_path, "w", formats="npz").files) == ["npz"]


@pytest.mark.parametrize("formats", [("fbx",), (), ("npz", "obj")])
def test_export_refuses_unknown_formats(walk, tmp_path, formats):
    with pytest.raises(UserError, match="export formats"):
        export_motion(walk, tmp_path, "w", formats=formats)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("stem", ["", "a/b", ".hidden"])
def test_export_refuses_bad_names(walk, tmp_path, stem):
    with pytest.raises(UserError, match="export name"):
        export_motion(walk, tmp_path, stem, formats=("npz",))


def test_export_into_a_file_is_a_user_error(walk, tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(UserError, match="cannot write exports"):
        export_motion(walk, tmp_path / "file" / "sub", "w", formats=("npz",))


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_export_into_a_read_only_folder_is_a_user_error(walk, tmp_path):
    tmp_path.chmod(0o500)
    try:
        with pytest.raises(UserError, match="cannot write exports"):
            export_motion(walk, tmp_path, "w", formats=("npz", "bvh"))
        assert not any(tmp_path.iterdir())
    finally:
        tmp_path.chmod(0o700)


def test_a_failing_rename_is_a_user_error_and_leaves_no_file(walk, tmp_path, monkeypatch):
    def refuse(*_args):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("core.fileio.os.replace", refuse)  # as root, chmod cannot make a folder unwritable
    with pytest.raises(UserError, match="cannot write exports"):
        export_motion(walk, tmp_path, "w", formats=("npz", "bvh"))
    assert not any(tmp_path.iterdir())  # the temporary files are gone too


def test_a_failing_format_leaves_no_file(walk, tmp_path, monkeypatch):
    def broken(*_args, **_kw):
        raise RuntimeError("encoder failed")

    monkeypatch.setattr("core.export.writer.glb_bytes", broken)
    with pytest.raises(RuntimeError):
        export_motion(walk, tmp_path, "w")
    assert not any(tmp_path.iterdir())  # the npz and BVH were never written either


def test_bad_bvh_scale_is_a_user_error(walk, tmp_path):
    with pytest.raises(UserError, match="scale"):
        export_motion(walk, tmp_path, "w", formats=("bvh",), bvh_scale=0.0)

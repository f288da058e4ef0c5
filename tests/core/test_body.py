import math

import numpy as np
import pytest
import torch

from core.body.anny_body import BONE_MAP, _anny_model, anny_body
from core.body.model import Phenotype, Pose
from core.body.poses import BODY_POSES, named_pose
from core.body.support import lift_onto
from core.body.skeleton import INDEX, JOINTS, NUM_JOINTS, SMPL_TO_WORLD, heading_of, standing_root
from core.scene.queries import SceneQueries
from core.scene.scene import Scene
from core.scene.solid import union_parts


@pytest.fixture(scope="module")
def body():
    return anny_body()


def _joints(body, name, **kw):
    with torch.no_grad():
        return body.forward(named_pose(name, **kw)).joints[0].numpy()


def test_fk_matches_anny_bone_heads(body):
    pose = named_pose("sit", trans=(0.3, -0.2, 0.5))
    with torch.no_grad():
        fk = body.forward(pose).joints[0]
        bones = _anny_model("anny")(body.anny_pose(pose), phenotype_kwargs=Phenotype().as_dict())["bone_poses"][0]
    heads = torch.stack([bones[[body._bone_index[b] for b in BONE_MAP[j]], :3, 3].mean(0) for j in JOINTS])
    assert torch.allclose(fk, heads, atol=1e-5)


def test_zero_body_pose_is_a_t_pose(body):
    j = _joints(body, "tpose")
    for side in ("left", "right"):
        arm = j[INDEX[f"{side}_wrist"]] - j[INDEX[f"{side}_shoulder"]]
        assert abs(arm[2]) < 0.02 and abs(arm[1]) < 0.02  # horizontal, in the body's side plane
        assert np.sign(arm[0]) == (1 if side == "left" else -1)  # +x is the body's left
    assert j[INDEX["head"], 2] > j[INDEX["neck"], 2] > j[INDEX["pelvis"], 2] > j[INDEX["left_knee"], 2]


def test_standing_body_faces_its_heading_and_feet_rest_on_floor(body):
    h = body.standing_pelvis_height()
    assert 0.75 < h < 1.0
    pose = named_pose("tpose", trans=(0, 0, h), heading=0.3)
    with torch.no_grad():
        out = body.forward(pose)
    assert abs(out.vertices[0, :, 2].min().item()) < 1e-4
    assert math.isclose(heading_of(pose.rotations[:, 0]).item(), 0.3, abs_tol=1e-5)
    toes = out.joints[0, INDEX["left_foot"], :2] - out.joints[0, INDEX["left_ankle"], :2]
    assert torch.dot(toes / toes.norm(), torch.tensor([math.cos(0.3), math.sin(0.3)])) > 0.9


def test_scoring_topology_is_the_same_body_at_low_resolution(body):
    pose = named_pose("sit")
    with torch.no_grad():
        hi, lo = body.forward(pose), body.forward(pose, topology="scoring")
    assert lo.vertices.shape[1] < hi.vertices.shape[1] / 8
    assert torch.allclose(hi.joints, lo.joints)
    assert torch.allclose(hi.vertices[0].min(0).values, lo.vertices[0].min(0).values, atol=0.03)


def test_batches_and_phenotypes(body):
    rot = torch.eye(3).repeat(5, NUM_JOINTS, 1, 1)
    rot[:, 0] = standing_root(torch.linspace(0, 3, 5))
    with torch.no_grad():
        out = body.forward(Pose(torch.zeros(5, 3), rot), topology="scoring")
    assert out.vertices.shape == (5, 1229, 3) and out.joints.shape == (5, 22, 3)
    tall, short = Phenotype(height=0.9), Phenotype(height=0.1, age=0.3)
    assert body.standing_pelvis_height(tall) > body.standing_pelvis_height(short) + 0.1
    with pytest.raises(ValueError):
        Phenotype(age=1.5)


def test_sit_pose_rests_on_a_chair_height_box(body):
    with torch.no_grad():
        out = body.forward(named_pose("sit"))
    v, j = out.vertices[0].numpy(), out.joints[0].numpy()
    # A 0.45 m seat whose front edge is just behind the knees, so the shins hang in front of it.
    shins = v[v[:, 2] < j[INDEX["left_knee"], 2] - 0.15]
    front = shins[:, 1].max() + 0.02
    seat = np.array([[-0.3, front, 0.0], [0.3, front + 0.45, 0.45]])
    over = (v[:, 0] > seat[0, 0]) & (v[:, 0] < seat[1, 0]) & (v[:, 1] > seat[0, 1]) & (v[:, 1] < seat[1, 1])
    v = v + np.array([0.0, 0.0, lift_onto(v, seat[:, :2], 0.45)])  # sit down onto the seat
    import trimesh

    box = trimesh.creation.box(bounds=seat)
    floor = trimesh.creation.box(bounds=[[-2, -2, -0.05], [2, 2, 0.0]])
    solid = union_parts([box, floor])
    scene = Scene("seat", solid[0], solid[1], np.zeros(len(solid[0]), np.uint8), solid=solid)
    sdf = SceneQueries(scene).signed_distance(v)
    lowest = v[over, 2].min()
    assert abs(lowest - 0.45) < 0.02
    assert sdf.min() > -0.02  # nothing sinks deeper than 2 cm into the seat or the floor
    # Buttocks, not feet, carry the body: the lowest vertices over the seat are near the pelvis.
    assert np.linalg.norm(v[over][np.argmin(v[over, 2]), :2] - j[INDEX["pelvis"], :2]) < 0.25


def test_named_poses_are_valid_rotations():
    for name in BODY_POSES:
        r = named_pose(name).rotations[0]
        assert torch.allclose(r @ r.transpose(-1, -2), torch.eye(3).expand(22, 3, 3), atol=1e-5)
    with pytest.raises(ValueError):
        named_pose("cartwheel")


def test_smpl_axes_change_is_a_rotation():
    assert torch.isclose(torch.det(SMPL_TO_WORLD), torch.tensor(1.0))


def test_smplx_backend_fails_with_one_clear_sentence(tmp_path, monkeypatch):
    import builtins

    from core.body.backends import load_body
    from core.errors import UserError

    with pytest.raises(UserError, match="--body-model-dir"):
        load_body("smplx")
    real_import = builtins.__import__

    def no_smplx(name, *a, **kw):
        if name == "smplx":
            raise ImportError(name)
        return real_import(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_smplx)
    with pytest.raises(UserError, match=r"scenemotion\[smplx\]"):
        load_body("smplx", str(tmp_path))
    monkeypatch.setattr(builtins, "__import__", real_import)
    # With the package present (a stand-in: its licence keeps it out of our dependencies), the missing
    # model file is named, and a file that is not a model is reported as such.
    import sys
    import types

    def create(path, **kw):
        raise ValueError("not an SMPL-X archive")

    monkeypatch.setitem(sys.modules, "smplx", types.SimpleNamespace(create=create))
    with pytest.raises(UserError, match="SMPLX_NEUTRAL"):
        load_body("smplx", str(tmp_path))
    (tmp_path / "SMPLX_NEUTRAL.npz").write_bytes(b"junk")
    with pytest.raises(UserError, match="could not be read"):
        load_body("smplx", str(tmp_path))


def test_unknown_body_backend():
    from core.body.backends import load_body
    from core.errors import UserError

    with pytest.raises(UserError, match="anny"):
        load_body("mannequin")


@pytest.mark.parametrize("phenotype", [Phenotype(), Phenotype(height=0.8, weight=0.3)])
def test_fast_forward_equals_annys_own_model_and_gradients(body, phenotype):
    from core.body.anny_body import TOPOLOGIES
    from core.body.rotations import axis_angle_to_matrix

    g = torch.Generator().manual_seed(1)
    rot = axis_angle_to_matrix(0.6 * torch.randn(6, NUM_JOINTS, 3, generator=g))
    rot[:, 0] = standing_root(torch.linspace(0, 3, 6)) @ rot[:, 0]
    trans = torch.randn(6, 3, generator=g)
    for topology in ("scoring", "display"):
        r = rot.clone().requires_grad_(True)
        fast = body.forward(Pose(trans, r), phenotype, topology)
        # Anny's own model on the same retargeted deltas: its vertices and bone heads are the ground truth.
        own = _anny_model(TOPOLOGIES[topology])(body.anny_pose(Pose(trans, r), phenotype),
                                                phenotype_kwargs=phenotype.as_dict())
        heads = torch.stack([own["bone_poses"][:, [body._bone_index[b] for b in BONE_MAP[j]], :3, 3].mean(1)
                             for j in JOINTS], 1)
        assert (fast.vertices - own["vertices"]).abs().max() < 1e-5
        assert (fast.joints - heads).abs().max() < 1e-5
        assert torch.equal(fast.faces, body.faces(topology))
        w = torch.randn(fast.vertices.shape, generator=g)
        (g_fast,) = torch.autograd.grad((fast.vertices * w).sum(), r)
        (g_own,) = torch.autograd.grad((own["vertices"] * w).sum(), r)
        assert torch.isfinite(g_fast).all() and g_fast.abs().max() > 0
        assert (g_fast - g_own).norm() / g_own.norm() < 1e-4

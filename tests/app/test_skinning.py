"""GPU linear blend skinning (shaders/skinned.vert) against the numpy math and Anny's own CPU mesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from app.render.camera import Camera
from app.render.gl import create_offscreen_context
from app.render.offscreen import render
from app.render.renderables import MeshRenderable, SkinnedBody, SkinnedMesh
from app.render.views import BODY_COLOR, skinned_mesh
from core.body.anny_body import anny_body
from core.data.motion import load_motion
from core.export.skin import anny_skin_binding, linear_blend_skinning, placed_skin, skinning_matrices

ROOT = Path(__file__).resolve().parents[2]
FRAMES = np.array([0, 13, 30])


@pytest.fixture(scope="module")
def ctx():
    context = create_offscreen_context()
    yield context
    context.release()


@pytest.fixture(scope="module")
def walk():
    """Skinning matrices and Anny's CPU-posed display mesh for a few frames of the walk clip."""
    binding = anny_skin_binding()
    pose = load_motion(ROOT / "assets" / "motions" / "walk.npz").pose(FRAMES)
    skin = skinning_matrices(binding, pose.trans.numpy(), pose.rotations.numpy(), anny_body().skeleton())
    with torch.no_grad():
        anny = anny_body().forward(pose).vertices.double().numpy()
    return binding, skin, anny


def test_bind_pose_is_unchanged_until_posed(ctx):
    binding = anny_skin_binding()
    mesh = skinned_mesh(ctx, binding)
    np.testing.assert_allclose(SkinnedBody(mesh).skinned_vertices(), binding.vertices, atol=1e-6)
    mesh.release()


def test_gpu_skinning_matches_numpy_and_annys_mesh(ctx, walk):
    binding, skin, anny = walk
    mesh = skinned_mesh(ctx, binding)
    body = SkinnedBody(mesh, color=BODY_COLOR)
    for t in range(len(FRAMES)):
        body.pose(skin[t])
        gpu = body.skinned_vertices()
        np.testing.assert_allclose(gpu, linear_blend_skinning(binding, skin[t]), atol=1e-4)  # float32 vs float64
        error = np.linalg.norm(gpu - anny[t], axis=1)
        # 22 joints x 4 influences instead of Anny's 104 bones: millimetres on a walk (as the GLB's test).
        assert error.max() < 0.02 and error.mean() < 0.002, (t, error.max(), error.mean())
        assert np.linalg.norm(body.center - anny[t].mean(0)) < 0.3  # the centre follows the body
    mesh.release()


def test_gpu_skinned_picture_matches_the_cpu_posed_mesh(ctx, walk):
    binding, skin, anny = walk
    mesh = skinned_mesh(ctx, binding)
    gpu = SkinnedBody(mesh, skin[1], BODY_COLOR)
    cpu = MeshRenderable(ctx, anny[1], binding.faces, np.asarray(BODY_COLOR, np.float32))
    lo, hi = anny[1].min(0), anny[1].max(0)
    cam = Camera.framing(np.array([lo, hi]), "front", aspect=1.0)
    a, b = render([gpu], cam, 160, 160), render([cpu], cam, 160, 160)
    body_a, body_b = (np.abs(img.astype(int) - 255).sum(-1) > 30 for img in (a, b))
    assert body_a.sum() > 0.1 * body_a.size  # the body fills the frame
    assert (body_a != body_b).mean() < 0.01  # the silhouettes agree to edge pixels
    assert np.abs(a.astype(int) - b.astype(int))[body_a & body_b].mean() < 3  # and so does the shading
    for r in (mesh, cpu):
        r.release()


def test_bodies_of_one_mesh_are_independent_instances(ctx, walk):
    """Anchors and ghosts are SkinnedBody instances of one uploaded mesh: each keeps its own pose, placement
    and colour, and releasing one leaves the mesh drawable for the others."""
    binding, skin, anny = walk
    mesh = skinned_mesh(ctx, binding)
    moved = placed_skin(skin[1], (2.0, -1.0), np.pi / 2, 0.3)
    a, b = SkinnedBody(mesh, skin[1], BODY_COLOR), SkinnedBody(mesh, moved, (0.2, 0.4, 0.9, 0.35))
    turned = (anny[1] @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])) + (2.0, -1.0, 0.3)
    np.testing.assert_allclose(b.skinned_vertices(), turned, atol=0.02)  # placed_skin = the rigid placement
    np.testing.assert_allclose(a.skinned_vertices(), linear_blend_skinning(binding, skin[1]), atol=1e-4)
    assert b.translucent and not a.translucent and b.draw_order > a.draw_order
    a.release()
    lo, hi = turned.min(0), turned.max(0)
    image = render([b], Camera.framing(np.array([lo, hi]), "front", aspect=1.0), 96, 96)
    drawn = np.abs(image.astype(int) - 255).sum(-1) > 30
    assert drawn.mean() > 0.05  # the ghost is drawn (blended) after its sibling was released
    mesh.release()


def test_skinned_mesh_refuses_bad_influences(ctx):
    v, f = np.zeros((3, 3)), np.array([[0, 1, 2]])
    with pytest.raises(ValueError, match="joint indices"):
        SkinnedMesh(ctx, v, f, np.full((3, 1), 5), np.ones((3, 1)), num_joints=2)
    with pytest.raises(ValueError, match="must be"):
        SkinnedMesh(ctx, v, f, np.zeros((3, 5), int), np.ones((3, 5)) / 5, num_joints=2)
    mesh = SkinnedMesh(ctx, v, f, np.zeros((3, 1), int), np.ones((3, 1)), num_joints=2)
    with pytest.raises(ValueError, match="pose needs"):
        SkinnedBody(mesh).pose(np.zeros((3, 4, 4)))
    mesh.release()

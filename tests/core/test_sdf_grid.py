import numpy as np
import torch

from core.scene.builtin import resolve_scene
from core.scene.queries import SceneQueries
from core.scene.sdf_grid import SDFGrid


def test_volume_matches_exact_queries_and_is_differentiable():
    scene = resolve_scene("studio")
    q = SceneQueries(scene)
    grid = SDFGrid.build(q, voxel=0.04)
    lo, hi = scene.bounds
    pts = np.random.default_rng(0).uniform([lo[0], lo[1], 0.05], [hi[0], hi[1], 2.0], (20_000, 3)).astype(np.float32)
    exact = q.signed_distance(pts)
    approx = grid(torch.from_numpy(pts)).numpy()
    err = np.abs(approx - exact)
    # Trilinear interpolation of a distance field is off by at most about half a voxel diagonal, and
    # much less away from edges and corners.
    assert err.max() < 0.04 * np.sqrt(3) / 2 + 1e-3 and np.median(err) < 0.005
    sign_ok = np.sign(approx) == np.sign(exact)
    assert sign_ok[np.abs(exact) > 0.04].all()
    p = torch.from_numpy(pts[:100]).requires_grad_(True)
    grid(p).sum().backward()
    assert torch.isfinite(p.grad).all() and (p.grad.norm(dim=1) > 0.5).float().mean() > 0.9  # |grad SDF| ~ 1


def test_points_outside_the_volume_read_its_border():
    scene = resolve_scene("bedroom")
    grid = SDFGrid.build(SceneQueries(scene), voxel=0.08)
    far = torch.tensor([[100.0, 100.0, 1.0], [-50.0, 3.0, 40.0]])
    assert torch.isfinite(grid(far)).all()

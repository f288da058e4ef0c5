"""`scenemotion bench`: the hot paths timed against baselines measured in the same run.

Budgets come from the issues; a ratio against a baseline on the same machine in the same run says
more than an absolute time on a shared CPU.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch

if TYPE_CHECKING:
    from core.body.model import Pose


@dataclass
class BenchResult:
    name: str
    ms: float
    budget_ms: float | None
    baselines: dict[str, float] = field(default_factory=dict)
    parts: dict[str, float] = field(default_factory=dict)  # ms of the pieces inside `ms` (not baselines)


def _ms(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of `repeat` calls after one warm-up call."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e3)


def bench_sdf(repeat: int) -> BenchResult:
    import open3d as o3d

    from core.scene.builtin import DEFAULT_SCENE, resolve_scene
    from core.scene.queries import SceneQueries

    scene = resolve_scene(DEFAULT_SCENE)
    q = SceneQueries(scene)
    pts = np.random.default_rng(0).uniform(scene.bounds[0], scene.bounds[1], (200_000, 3)).astype(np.float32)
    raw = o3d.t.geometry.RaycastingScene()
    raw.add_triangles(o3d.core.Tensor(scene.solid[0]), o3d.core.Tensor(scene.solid[1].astype(np.uint32)))
    t = o3d.core.Tensor(pts)
    return BenchResult("sdf_200k_points", _ms(lambda: q.signed_distance(pts), repeat), 150.0, {
        "open3d_signed_distance_1ray": _ms(lambda: raw.compute_signed_distance(t), repeat),
        "open3d_signed_distance_3rays": _ms(lambda: raw.compute_signed_distance(t, nsamples=3), repeat),
    })


def bench_walkability(repeat: int) -> BenchResult:
    from core.scene.grid import FloorGrid, HumanCylinder, walkable
    from core.scene.procedural import generate_room
    from core.scene.queries import SceneQueries

    scene = generate_room(0, "living_room", size=(6.0, 5.0))
    q, grid, body = SceneQueries(scene), FloorGrid.for_scene(scene, 0.1), HumanCylinder()

    def sphere_stack() -> np.ndarray:
        # The obvious alternative: clearance >= r at points stacked up the cylinder's axis.
        xy = grid.centers().reshape(-1, 1, 2)
        zs = np.arange(body.z_bottom, body.z_top + 1e-6, 0.1)
        pts = np.concatenate([np.broadcast_to(xy, (len(xy), len(zs), 2)),
                              np.broadcast_to(zs[None, :, None], (len(xy), len(zs), 1))], axis=-1)
        return (q.signed_distance(pts) >= body.radius).all(axis=1)

    return BenchResult("walkability_6x5m_0.1m", _ms(lambda: walkable(q, grid, body), repeat), 200.0,
                       {"sdf_sphere_stack": _ms(sphere_stack, repeat)})


def _anny_pose(batch: int) -> Pose:
    """A batch of upright T-poses turning on the spot."""
    from core.body.model import Pose
    from core.body.skeleton import NUM_JOINTS, standing_root

    rot = torch.eye(3).repeat(batch, NUM_JOINTS, 1, 1)
    rot[:, 0] = standing_root(torch.linspace(0, 6, batch))
    return Pose(torch.zeros(batch, 3), rot)


def bench_anny(repeat: int) -> BenchResult:
    from core.body.anny_body import anny_body

    body, pose = anny_body(), _anny_pose(64)

    def run(forward: Callable, topology: str) -> Callable[[], object]:
        def call():
            with torch.no_grad():
                return forward(pose, topology=topology)
        return call

    return BenchResult("anny_scoring_forward_batch64", _ms(run(body.forward, "scoring"), repeat), None, {
        "anny_display_forward_batch64": _ms(run(body.forward, "display"), repeat),
        "anny_own_scoring_forward_batch64": _ms(run(body.forward_anny, "scoring"), repeat),
    })


def bench_anny_backward(repeat: int) -> BenchResult:
    """What the motion clean-up pays per step: a 60-frame scoring batch and its gradient w.r.t. the rotations,
    through AnnyBody's precomputed linear rig against Anny's own model (blend shapes and 104-bone chain per call)."""
    from dataclasses import replace

    from core.body.anny_body import anny_body

    body, pose = anny_body(), _anny_pose(60)

    def run(forward: Callable) -> Callable[[], object]:
        def call():
            rot = pose.rotations.clone().requires_grad_(True)
            forward(replace(pose, rotations=rot), topology="scoring").vertices.square().sum().backward()
            return rot.grad
        return call

    return BenchResult("anny_scoring_fwd_bwd_batch60", _ms(run(body.forward), repeat), None,
                       {"anny_own_scoring_fwd_bwd_batch60": _ms(run(body.forward_anny), repeat)})


BENCHMARKS = (bench_sdf, bench_walkability, bench_anny, bench_anny_backward)
# Each stage keeps its benchmarks beside the others in a module of its own exposing BENCHMARKS.
STAGE_MODULES = ("app.bench_anchors", "app.bench_paths", "app.bench_mapper", "app.bench_motion", "app.bench_pipeline",
                 "app.bench_studio")


def all_benchmarks() -> list[Callable[[int], BenchResult]]:
    import importlib

    return [*BENCHMARKS, *(b for m in STAGE_MODULES for b in importlib.import_module(m).BENCHMARKS)]


def run_benchmarks(repeat: int = 5, only: str | None = None) -> dict:
    """Run every benchmark (or those whose function name contains `only`)."""
    torch.set_num_threads(os.cpu_count() or 1)
    results = [asdict(b(repeat)) for b in all_benchmarks() if only is None or only in b.__name__]
    machine = {"cpus": os.cpu_count(), "torch_threads": torch.get_num_threads(), "python": platform.python_version(),
               "processor": platform.processor() or platform.machine(), "torch": torch.__version__}
    return {"results": results, "machine": machine}

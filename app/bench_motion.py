"""Stage-3 benchmarks: one ~4 s segment completed, ten samples in one batch, and its post-optimisation."""

from __future__ import annotations

import functools

import numpy as np

from app.bench import BenchResult, _ms

FRAMES = 120  # ~4 s at 30 fps


@functools.lru_cache(maxsize=1)
def _segment():
    """The studio's default scene, a stand -> sit segment of ~3 m, and the shipped model."""
    from core.body.anny_body import anny_body
    from core.body.skeleton import standing_root
    from core.data.static_poses import sample_poses
    from core.motion.complete import MotionScene
    from core.motion.encoding import PoseAnchor
    from core.motion.training import load_motion_model
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene
    from scipy.spatial.transform import Rotation
    import torch

    root = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy()).as_rotvec()
    rest = np.zeros((22, 3))
    rest[0] = root
    start = PoseAnchor("stand", np.array([1.0, 1.0, anny_body().standing_pelvis_height()]), rest)
    sit = sample_poses("sit", 1, np.random.default_rng(0))[0]
    rot = Rotation.from_matrix(sit.rotations).as_rotvec()
    end = PoseAnchor("sit", np.array([3.5, 2.0, sit.support_height + sit.pelvis_height]), rot)
    path = np.array([[1.0, 1.0], [2.0, 1.2], [3.0, 1.8], [3.5, 2.0]])
    return MotionScene(resolve_scene(DEFAULT_SCENE)), start, end, path, load_motion_model()


def bench_motion_segment(repeat: int) -> BenchResult:
    from core.motion.complete import complete

    ms, start, end, path, model = _segment()
    return BenchResult(f"motion_one_segment_{FRAMES}_frames", _ms(
        lambda: complete(ms, start, end, path, model, samples=1, frames=FRAMES), repeat), 60.0)


def bench_motion_batch(repeat: int) -> BenchResult:
    from core.motion.complete import complete

    ms, start, end, path, model = _segment()
    one = _ms(lambda: complete(ms, start, end, path, model, samples=1, frames=FRAMES), repeat)
    return BenchResult(f"motion_ten_samples_{FRAMES}_frames", _ms(
        lambda: complete(ms, start, end, path, model, samples=10, frames=FRAMES), repeat), 200.0,
        {"ten_single_calls": 10 * one})


def bench_motion_postopt(repeat: int) -> BenchResult:
    from core.motion.complete import complete
    from core.motion.postopt import postoptimise

    ms, start, end, path, model = _segment()
    motion = complete(ms, start, end, path, model, samples=1, frames=FRAMES)[0]
    sdf = ms.support
    return BenchResult(f"motion_postopt_{FRAMES}_frames", _ms(lambda: postoptimise(motion, sdf, start, end),
                                                              repeat), None)


BENCHMARKS = (bench_motion_segment, bench_motion_batch, bench_motion_postopt)

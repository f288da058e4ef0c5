"""Diversity of the generated data, as issue figures are quoted: `python -m core.data.report`.

APD (core.metrics.diversity) of 100 sampled sit poses (joint positions relative to the pelvis) and of
100 walks between one start and goal in the studio scene (routes from the path generator, a fresh
walking style each, joints resampled to 60 frames).
"""

from __future__ import annotations

import numpy as np

from core.body.anny_body import anny_body
from core.data.paths import sample_routes, sample_start_goal
from core.data.static_poses import canonical_pose, sample_poses
from core.data.walk import WalkStyle, walk_path
from core.metrics.diversity import apd, resample_frames
from core.metrics.physical import joints_of
from core.scene.builtin import resolve_scene
from core.scene.grid import FloorGrid, walkable
from core.scene.queries import SceneQueries


def sit_pose_apd(count: int = 100, seed: int = 0) -> float:
    skel = anny_body().skeleton()
    joints = []
    for p in sample_poses("sit", count, np.random.default_rng(seed)):
        pose = canonical_pose(p)
        j, _ = skel.forward_kinematics(pose.trans.double(), pose.rotations.double())
        joints.append(j[0].numpy() - j[0, 0].numpy())
    return apd(np.stack(joints))


def walk_apd(count: int = 100, seed: int = 0, frames: int = 60) -> float:
    skel = anny_body().skeleton()
    scene = resolve_scene("studio")
    grid = FloorGrid.for_scene(scene)
    mask = walkable(SceneQueries(scene), grid)
    start, goal = sample_start_goal(mask, grid, np.random.default_rng(1), min_dist=3.0)
    rng = np.random.default_rng(seed)
    walks = []
    for _ in range(count):
        routes = sample_routes(grid, mask, start, goal, rng, k=5)
        route = routes[rng.integers(len(routes))]
        m = walk_path(route.points, WalkStyle.sample(rng), rng)
        walks.append(resample_frames(joints_of(m, skel), frames))
    return apd(np.stack(walks))


if __name__ == "__main__":
    sit = sit_pose_apd()
    walk = walk_apd()
    print(f"APD, 100 sit poses: {sit:.3f} m over 22 joints ({sit / np.sqrt(22):.3f} m RMS per joint)")
    print(f"APD, 100 walks, one start/goal: {walk:.2f} m over 60 frames x 22 joints "
          f"({walk / np.sqrt(60 * 22):.3f} m RMS per joint and frame)")

"""Finished offscreen pictures for `scenemotion render`: renderables + camera + legend + caption."""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from app.render import legend
from app.render.camera import Camera
from app.render.gl import create_offscreen_context
from app.render.offscreen import render
from app.render.palette import viridis
from app.render.views import (BLOCKED_RGBA, WALKABLE_RGBA, body_mesh, heatmap_overlay, mask_overlay, scene_legend,
                              scene_mesh)
from app.render.renderables import MeshRenderable
from core.body.model import BodyModel
from core.body.poses import BODY_POSES, named_pose
from core.body.support import lift_onto
from core.errors import UserError
from core.scene.grid import FloorGrid, HumanCylinder, walkable
from core.scene.queries import SceneQueries
from core.scene.scene import Scene

CUT_HEIGHT = 1.2  # walls are cut here in views from above so the room's inside shows
PROP_COLOR = (0.62, 0.55, 0.48)
FLOOR_COLOR = (0.86, 0.84, 0.80)


def _rgb(rgba) -> tuple[float, float, float]:
    return tuple(c / 255 for c in rgba[:3])


def scene_picture(scene: Scene, show: str, size: tuple[int, int], view: str | None = None) -> np.ndarray:
    """The scene in semantic colours (`show="scene"`), or with its walkable cells (`show="grid"`)."""
    w, h = size
    view = view or ("top" if show == "grid" else "three_quarter")
    ctx = create_offscreen_context()
    try:
        items = [scene_mesh(ctx, scene)]
        grid = FloorGrid.for_scene(scene)
        body = HumanCylinder()
        if show == "grid":
            free = walkable(SceneQueries(scene), grid, body)
            items.append(mask_overlay(ctx, grid, free))
        camera = Camera.framing(scene.bounds, view, aspect=w / h)
        image = render(items, camera, w, h, cut_height=CUT_HEIGHT if view != "side" else float("inf"))
    finally:
        ctx.release()
    size_xy = scene.bounds[1] - scene.bounds[0]
    caption = f"{scene.name}  |  {size_xy[0]:.1f} x {size_xy[1]:.1f} m  |  {len(scene.objects)} objects"
    if show == "grid":
        share = free.sum() * grid.cell ** 2
        image = legend.draw_legend(image, [("walkable", _rgb(WALKABLE_RGBA)), ("blocked", _rgb(BLOCKED_RGBA))],
                                   f"person r={body.radius} m", corner="top_left")
        caption += f"  |  {grid.cell} m cells, {share:.1f} m2 walkable"
    image = legend.draw_legend(image, scene_legend(scene), "semantic class")
    return legend.draw_caption(image, caption)


def _prop(pose_name: str, vertices: np.ndarray, joints: np.ndarray) -> tuple[trimesh.Trimesh | None, float]:
    """A seat or bed under the body for 'sit'/'lie' (shaped from the pose itself), and its top height."""
    if pose_name == "sit":
        shins = vertices[vertices[:, 2] < joints[4, 2] - 0.15]  # lower legs and feet hang in front of the seat
        front = shins[:, 1].max() + 0.02
        return trimesh.creation.box(bounds=[[-0.3, front, 0.0], [0.3, front + 0.45, 0.45]]), 0.45
    if pose_name == "lie":
        lo, hi = vertices[:, :2].min(0), vertices[:, :2].max(0)
        return trimesh.creation.box(bounds=[[lo[0] - 0.1, lo[1] - 0.2, 0.0], [hi[0] + 0.1, hi[1] + 0.2, 0.5]]), 0.5
    return None, 0.0


def body_picture(model: BodyModel, pose_name: str, size: tuple[int, int], view: str = "front") -> np.ndarray:
    """A body in a hand-written SMPL-22 pose, resting on the floor, a seat or a bed."""
    if pose_name not in BODY_POSES:
        raise UserError(f"--pose {pose_name!r} is not one of {', '.join(BODY_POSES)}.")
    with torch.no_grad():
        out = model.forward(named_pose(pose_name))
    v, j = out.vertices[0].numpy(), out.joints[0].numpy()
    prop, top = _prop(pose_name, v, j)
    if prop is None:
        dz, what = model.standing_pelvis_height(), "feet on the floor"
    else:
        dz = lift_onto(v, prop.bounds[:, :2], top)
        what = f"resting on a {top:.2f} m {'seat' if pose_name == 'sit' else 'bed'}"
    v = v + np.array([0.0, 0.0, dz], np.float32)
    lo, hi = v.min(0) - 0.6, v.max(0) + 0.6
    floor = trimesh.creation.box(bounds=[[lo[0], lo[1], -0.03], [hi[0], hi[1], 0.0]])
    w, h = size
    ctx = create_offscreen_context()
    try:
        items = [MeshRenderable(ctx, floor.vertices, floor.faces, np.array(FLOOR_COLOR), flat=True),
                 body_mesh(ctx, v, out.faces.numpy())]
        if prop is not None:
            items.append(MeshRenderable(ctx, prop.vertices, prop.faces, np.array(PROP_COLOR), flat=True))
        pts = v if prop is None else np.concatenate([v, prop.vertices])
        bounds = np.stack([pts.min(0), pts.max(0)])
        image = render(items, Camera.framing(bounds, view, aspect=w / h), w, h)
    finally:
        ctx.release()
    return legend.draw_caption(image, f"{model.name}, SMPL-22 '{pose_name}' pose  |  pelvis at z={dz:.3f} m, {what}")


def heatmap_picture(scene: Scene, values: np.ndarray, grid: FloorGrid, title: str, size: tuple[int, int],
                    caption: str = "") -> np.ndarray:
    """A top view of the scene with a per-cell score floating just above the wall cut, legend and bar.

    Cells with no possible placement are left clear so the furniture under them shows.
    """
    w, h = size
    finite = values[np.isfinite(values)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    ctx = create_offscreen_context()
    try:
        items = [scene_mesh(ctx, scene),
                 heatmap_overlay(ctx, grid, values, vmin, vmax, z=CUT_HEIGHT + 0.05, impossible=(0, 0, 0, 0))]
        image = render(items, Camera.framing(scene.bounds, "top", aspect=w / h), w, h, cut_height=CUT_HEIGHT)
    finally:
        ctx.release()
    image = legend.draw_colorbar(image, viridis(np.linspace(0, 1, 64)), vmin, vmax, title, "score")
    image = legend.draw_legend(image, scene_legend(scene), "semantic class")
    return legend.draw_caption(image, caption or f"{scene.name}  |  {np.isfinite(values).sum()} valid cells")


ACTION_COLORS = {"sit": (0.93, 0.55, 0.35), "lie": (0.45, 0.62, 0.93), "stand": (0.45, 0.8, 0.5),
                 "walk": (0.85, 0.75, 0.35), "squat": (0.8, 0.5, 0.85)}


GHOST_ALPHA = 0.28


def anchors_picture(scene: Scene, bodies: list[tuple[str, np.ndarray, np.ndarray]], size: tuple[int, int],
                    caption: str, ghosts: list[tuple[str, np.ndarray, np.ndarray]] = ()) -> np.ndarray:
    """Placed anchor bodies (action, vertices, faces) in the scene, coloured by action, with the
    runner-up candidates as translucent ghosts."""
    w, h = size
    ctx = create_offscreen_context()
    try:
        items = [scene_mesh(ctx, scene)] + [body_mesh(ctx, v, f, ACTION_COLORS[a]) for a, v, f in bodies] + \
            [body_mesh(ctx, v, f, (*ACTION_COLORS[a][:3], GHOST_ALPHA)) for a, v, f in ghosts]
        image = render(items, Camera.framing(scene.bounds, "three_quarter", aspect=w / h), w, h, cut_height=CUT_HEIGHT)
    finally:
        ctx.release()
    actions = sorted({a for a, _, _ in bodies})
    image = legend.draw_legend(image, [(a, ACTION_COLORS[a]) for a in actions], "anchors")
    return legend.draw_caption(image, caption)

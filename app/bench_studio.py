"""Studio benchmarks for `scenemotion bench` (issue 8, Performance): the viewport's frame time.

Offscreen (EGL standalone context, no window, no ImGui frame): the studio's own `Viewport.render`
draws the issue's load at 1280x720 without anti-aliasing: the default scene (walls cut away), the
validity heatmap, one chosen anchor, 5 translucent candidate ghosts, 10 paths (one chosen) with their
direction arrows and 3 animated full-resolution Anny bodies, each on the next frame of the walk clip
every frame. As in the studio, every body is an instance of a GPU-skinned mesh (22 matrices uploaded
per body per frame), bodies cull their back faces and ghosts use Anny's coarse mesh, and what is opaque
and still is copied from the viewport's cached layer instead of drawn. Baselines in the same run: the
camera orbiting (every frame drawn whole), the previous studio (CPU-posed vertices and their CPU normals
uploaded per body per frame, no culling, display-resolution ghosts), display-resolution ghosts alone,
static bodies, ghosts hidden.
A second benchmark times what the UI thread does when a run arrives: registering its bodies, against
making a mesh per body from CPU-posed vertices as the studio did before.
`ctx.finish()` ends every frame, so the time includes the rasteriser's work (Mesa llvmpipe when there
is no GPU). Synthetic layout (no pipeline run): the geometry load is the same as a real run's.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app.bench import BenchResult, _ms

WIDTH, HEIGHT = 1280, 720
BODIES, GHOSTS, PATHS = 3, 5, 10
BUDGET_MS = 1000.0 / 30  # >= 30 FPS


def _walk():
    from core.data.motion import load_motion
    from core.paths import ASSETS

    return load_motion(ASSETS / "motions" / "walk.npz")


def _layout(scene) -> tuple[np.ndarray, list[np.ndarray]]:
    """Floor spots for the bodies and ghosts, and PATHS wandering polylines, inside the scene's bounds."""
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(scene.bounds, float)[:, :2]
    lo, hi = lo + 0.15 * (hi - lo), hi - 0.15 * (hi - lo)
    spots = rng.uniform(lo, hi, (BODIES + GHOSTS + 1, 2))
    paths = []
    for _ in range(PATHS):
        a, b = rng.uniform(lo, hi, (2, 2))
        t = np.linspace(0, 1, 120)[:, None]
        wiggle = np.sin(t * np.pi * rng.uniform(1, 3)) * rng.normal(0, 0.4, 2)
        paths.append(np.clip(a + t * (b - a) + wiggle, lo, hi))
    return spots, paths


def _translation(xy, z: float = 0.0) -> np.ndarray:
    m = np.eye(4)
    m[:2, 3], m[2, 3] = xy, z
    return m


def pose_of_rest():
    import torch

    from core.body.model import Pose
    from core.body.skeleton import NUM_JOINTS, standing_root

    rot = torch.eye(3).repeat(1, NUM_JOINTS, 1, 1)
    rot[:, 0] = standing_root(torch.zeros(1))
    return Pose(torch.zeros(1, 3), rot)


def _rest_skins(binding) -> np.ndarray:
    """(22, 4, 4) skinning matrices of the standing rest pose, feet on the floor at x = y = 0."""
    from core.body.anny_body import anny_body
    from core.export.skin import linear_blend_skinning, skinning_matrices

    pose = pose_of_rest()
    skin = skinning_matrices(binding, pose.trans.numpy(), pose.rotations.numpy(), anny_body().skeleton())[0]
    v = linear_blend_skinning(binding, skin)
    return _translation(-v[:, :2].mean(0), -v[:, 2].min()) @ skin


def _studio_scene(ctx):
    """A Viewport holding the issue's load, a minimal state for it, and the three bodies' animations."""
    import torch

    from app.render.path_pictures import ARROW_EVERY, arrowheads, path_colors
    from app.render.pictures import ACTION_COLORS, GHOST_ALPHA
    from app.render.renderables import LineRenderable, MeshRenderable, SkinnedBody
    from app.render.views import BODY_COLOR, body_mesh, heatmap_overlay
    from app.studio.viewport import (ARROW_SIZE, CHOSEN_PATH_WIDTH, HEATMAP_ABOVE_CUT, PATH_WIDTH, PATH_Z,
                                      Viewport)
    from app.studio.worker import GHOST_TOPOLOGY
    from core.body.anny_body import anny_body
    from core.export.skin import anny_skin_binding, skinning_matrices
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene
    from core.scene.grid import FloorGrid

    scene = resolve_scene(DEFAULT_SCENE)
    state = SimpleNamespace(scene=scene, cut_height=1.2, cut_walls=True, plain_scene=False, show_anchors=True,
                            show_ghosts=True, show_paths=True, show_body=True, show_heatmap=True, heatmap_action="sit",
                            heatmap=SimpleNamespace(action="sit"), hidden=set(),
                            timeline=SimpleNamespace(trail=False))
    vp = Viewport(ctx, state)
    spots, paths = _layout(scene)
    grid = FloorGrid.for_scene(scene, 0.1)
    values = np.random.default_rng(1).uniform(0, 1, grid.shape)
    values[values < 0.3] = np.nan
    vp.register("heatmap", "heatmap", heatmap_overlay(ctx, grid, values, 0.0, 1.0,
                                                      z=state.cut_height + HEATMAP_ABOVE_CUT, impossible=(0, 0, 0, 0)))
    binding, coarse = anny_skin_binding(), anny_skin_binding(topology=GHOST_TOPOLOGY)
    meshes = {"display": vp.mesh_of(binding), "coarse": vp.mesh_of(coarse)}
    rest = _rest_skins(binding)
    color = ACTION_COLORS["sit"]
    vp.register("anchor/0", "anchors", SkinnedBody(meshes["display"], _translation(spots[0]) @ rest, color))
    tint = (*color, GHOST_ALPHA)
    spots3 = [spots[1 + k] for k in range(GHOSTS)]
    ghosts = {kind: [SkinnedBody(mesh, _translation(p) @ rest, tint) for p in spots3] for kind, mesh in meshes.items()}
    colors = path_colors(PATHS)
    for k, p in enumerate(paths):
        z = PATH_Z + (0.01 if k == 0 else 0.002 * k)
        rgba, width = np.array([*colors[k], 1.0 if k == 0 else 0.6]), CHOSEN_PATH_WIDTH if k == 0 else PATH_WIDTH
        vp.register(f"path/0/{k}", "paths", LineRenderable(ctx, np.column_stack([p, np.full(len(p), z)]), rgba, width))
        verts, tris = arrowheads(p, z + 0.001, ARROW_SIZE * width, ARROW_EVERY)
        vp.register(f"arrows/0/{k}", "paths", MeshRenderable(ctx, verts, tris, rgba, flat=True))
    walk = _walk()
    pose = walk.pose()
    skin = skinning_matrices(binding, pose.trans.numpy(), pose.rotations.numpy(), anny_body().skeleton())
    start = walk.trans[0, :2].astype(float)
    placed = [_translation(spots[1 + GHOSTS + b] - start) @ skin for b in range(BODIES)]  # (T, 22, 4, 4) each
    with torch.no_grad():
        posed = anny_body().forward(pose, topology="display").vertices.double().numpy()
    cpu_frames = [posed + np.append(spots[1 + GHOSTS + b] - start, 0.0) for b in range(BODIES)]
    gpu = [SkinnedBody(meshes["display"], color=BODY_COLOR) for _ in range(BODIES)]
    cpu = [body_mesh(ctx, frames[0], binding.faces, BODY_COLOR) for frames in cpu_frames]
    bodies = {"gpu": gpu, "cpu": cpu}
    return vp, state, bodies, ghosts, placed, cpu_frames


def _swap(vp, group: str, renderables: list) -> None:
    """Show these renderables as `group` (the previous ones stay alive: remove_group would release them)."""
    for name in [k for k, g in vp.groups.items() if g == group]:
        del vp.items[name], vp.groups[name]
    for i, r in enumerate(renderables):
        vp.items[f"{group}/{i}"], vp.groups[f"{group}/{i}"] = r, group


def bench_studio_viewport(repeat: int) -> BenchResult:
    """Median ms of one viewport frame; baselines: the same frame with CPU-posed body uploads, and static."""
    from app.render.gl import create_offscreen_context

    ctx = create_offscreen_context()
    vp, state, bodies, ghosts, placed, cpu_frames = _studio_scene(ctx)
    gpu, cpu = bodies["gpu"], bodies["cpu"]
    frames = len(placed[0])
    counter = [0]

    def frame(step) -> None:
        f = counter[0] = (counter[0] + 1) % frames
        for b in range(BODIES):
            step(b, (f + 7 * b) % frames)
        vp.render(state, WIDTH, HEIGHT)
        ctx.finish()

    def gpu_step(b, f) -> None:
        gpu[b].pose(placed[b][f])

    n = max(repeat, 5) * 4  # frame times are short and noisy: more samples than the other benchmarks
    try:
        _swap(vp, "ghosts", ghosts["coarse"])
        _swap(vp, "body", gpu)
        gpu_ms = _ms(lambda: frame(gpu_step), n)
        orbit_ms = _ms(lambda: (vp.orbit.orbit(2.0, 0.0), frame(gpu_step)), n)
        static_ms = _ms(lambda: frame(lambda b, f: None), n)
        state.show_ghosts = False
        no_ghosts_ms = _ms(lambda: frame(gpu_step), n)
        state.show_ghosts = True
        _swap(vp, "ghosts", ghosts["display"])
        fine_ghosts_ms = _ms(lambda: frame(gpu_step), n)
        _swap(vp, "body", cpu)
        for r in cpu:
            r.closed = False  # nor did it cull back faces
        # It drew the whole frame every frame: the orbit keeps the cached layer from counting.
        old_ms = _ms(lambda: (vp.orbit.orbit(2.0, 0.0), frame(lambda b, f: cpu[b].update(vertices=cpu_frames[b][f]))),
                     n)
        upload_ms = _ms(lambda: [cpu[b].update(vertices=cpu_frames[b][counter[0]]) for b in range(BODIES)], n)
        pose_ms = _ms(lambda: [gpu[b].pose(placed[b][counter[0]]) for b in range(BODIES)], n)
    finally:
        _swap(vp, "ghosts", [])
        _swap(vp, "body", [])
        for r in cpu:
            r.release()
        vp.release()  # and the skinned meshes every other body is an instance of
        ctx.release()
    return BenchResult(f"studio_viewport_frame_{WIDTH}x{HEIGHT}_{BODIES}_gpu_skinned_bodies", gpu_ms, BUDGET_MS, {
        "camera_orbiting_whole_frame": orbit_ms,
        # The previous studio: CPU-posed bodies uploaded every frame and ghosts at display resolution.
        "previous_cpu_posed_upload_display_ghosts": old_ms,
        "display_resolution_ghosts": fine_ghosts_ms,
        "static_bodies_no_update": static_ms,
        "ghosts_hidden": no_ghosts_ms,  # what the 5 translucent ghosts (2 passes each) cost
    }, {"pose_3_bodies_gpu_matrices": pose_ms, "baseline_upload_3_bodies_cpu_vertices": upload_ms})


def bench_studio_body_preparation(repeat: int) -> BenchResult:
    """Worker-side cost of a delivered motion: skinning matrices (now) against posing every frame in Anny (before)."""
    import torch

    from core.body.anny_body import anny_body
    from core.export.skin import anny_skin_binding, skinning_matrices

    binding, pose, body = anny_skin_binding(), _walk().pose(), anny_body()
    skeleton = body.skeleton()

    def anny() -> None:
        with torch.no_grad():
            for start in range(0, len(pose.trans), 32):  # the worker's former chunking
                sel = slice(start, start + 32)
                body.forward(type(pose)(pose.trans[sel], pose.rotations[sel]), topology="display")

    return BenchResult(f"studio_body_skinning_matrices_walk_{len(pose.trans)}_frames",
                       _ms(lambda: skinning_matrices(binding, pose.trans.numpy(), pose.rotations.numpy(), skeleton),
                           repeat), None, {"anny_display_posing_every_frame": _ms(anny, max(1, repeat // 2))})


def bench_studio_delivery(repeat: int) -> BenchResult:
    """UI-thread ms to take in a run's bodies (3 anchors, 15 ghosts, the animated body) against the previous
    studio's way: a mesh per body from CPU-posed vertices with CPU normals, uploaded when the run arrives."""
    from app.render.gl import create_offscreen_context
    from app.render.renderables import SkinnedBody
    from app.render.views import body_mesh, skinned_mesh
    from app.studio.worker import GHOST_TOPOLOGY
    from core.export.skin import anny_skin_binding, linear_blend_skinning

    ctx = create_offscreen_context()
    binding, coarse = anny_skin_binding(), anny_skin_binding(topology=GHOST_TOPOLOGY)
    spots = np.random.default_rng(0).uniform(-2, 2, (19, 2))
    skins = {"display": _rest_skins(binding), "coarse": _rest_skins(coarse)}
    kinds = ["display"] * 4 + ["coarse"] * 15
    vertices = {k: linear_blend_skinning(b, skins[k]) for k, b in (("display", binding), ("coarse", coarse))}
    meshes = {"display": skinned_mesh(ctx, binding), "coarse": skinned_mesh(ctx, coarse)}
    faces = {"display": binding.faces, "coarse": coarse.faces}

    def instances() -> None:
        for k, xy in zip(kinds, spots):
            SkinnedBody(meshes[k], _translation(xy) @ skins[k], (0.5, 0.5, 0.5, 0.3)).release()

    def meshes_per_body() -> None:
        for k, xy in zip(kinds, spots):
            body_mesh(ctx, vertices[k] + np.append(xy, 0.0), faces[k], (0.5, 0.5, 0.5, 0.3)).release()
        ctx.finish()

    try:
        now, before = _ms(instances, repeat), _ms(meshes_per_body, max(1, repeat // 2))
    finally:
        for m in meshes.values():
            m.release()
        ctx.release()
    return BenchResult("studio_run_arrival_19_bodies", now, None, {"previous_mesh_per_body_upload": before})


BENCHMARKS = (bench_studio_viewport, bench_studio_delivery, bench_studio_body_preparation)

"""The 3D viewport: ModernGL renders the structures into an FBO that ImGui shows as an image.

Structures are `app.render` renderables registered by name (polyscope style): registering a name
again releases the old GPU data, and what is shown is decided by the state's toggles, so a resample
replaces data without touching the user's view settings. Bodies (anchors, ghosts, the dragged anchor,
the animated body) are instances of one GPU-skinned mesh per topology, uploaded once: a new run brings
their matrices only. The camera is a Z-up turntable that zooms to the cursor and frames the selection
(F). The left button orbits unless the Editor (app.studio.editing) takes the press: a drag of an anchor
or a paint stroke.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import moderngl
import numpy as np
from imgui_bundle import imgui, imguizmo

from app.render.cached_layer import CachedLayer
from app.render.camera import Camera
from app.render.motion_pictures import trail_alphas
from app.render.offscreen import draw_sequence
from app.render.palette import viridis
from app.render.path_pictures import ARROW_EVERY, arrowheads, path_colors
from app.render.pictures import ACTION_COLORS, GHOST_ALPHA
from app.render.renderables import OPAQUE, GridOverlay, LineRenderable, MeshRenderable, SkinnedBody, SkinnedMesh
from app.render.views import BODY_COLOR, heatmap_overlay, scene_colors, scene_mesh, skinned_mesh
from app.studio.editing import DRAG_HINT, MASK_RGBA, Editor, floor_point, masks_of
from app.studio.state import StudioState
from core.data.motion import FPS

BACKGROUND = (0.93, 0.94, 0.96)
PRESETS = ("three_quarter", "top", "front", "side")
TOP_PITCH = math.radians(89.9)  # exactly 90 degrees has no "up" on screen
PATH_Z = 0.03  # paths float just above the floor, below any seat
PATH_WIDTH, CHOSEN_PATH_WIDTH = 0.045, 0.1
ARROW_SIZE = 2.0  # direction arrowheads, in path widths
OTHER_PATH_ALPHA = 0.6
INVALID_COLOR = (0.85, 0.15, 0.15)  # an anchor an edit put where its pose does not fit
HEATMAP_ABOVE_CUT = 0.05  # the heatmap floats above the wall cut so no furniture hides a seat's cells
MASK_Z = 0.02  # painted masks lie between the floor and the paths
HOVER_RADIUS = 0.2  # m: how near a path the mouse must be for its tooltip
VIEW_CUBE_PX = 100  # ImGuizmo's view cube, in the image's top-right corner
HALF_TURN = np.diag([-1.0, -1.0, 1.0, 1.0])  # about the view axis
TRAIL_BODIES, TRAIL_EVERY = 6, 8  # the Timeline's trail: a ghost every 8 frames over the last 1.6 s
# Groups that change every frame while the timeline plays or an anchor is dragged. Everything else opaque
# is kept drawn in a CachedLayer, so such a frame draws only these and what is translucent.
LIVE_GROUPS = frozenset({"body", "trail", "drag"})


@dataclass
class OrbitCamera:
    """Turntable orbit around `target`: yaw about +Z, pitch above the floor, distance in metres."""

    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = -3 * math.pi / 4
    pitch: float = math.radians(50)
    distance: float = 8.0
    ortho: bool = False
    ortho_height: float = 6.0
    fov_deg: float = 45.0

    def direction(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return np.array([cp * math.cos(self.yaw), cp * math.sin(self.yaw), math.sin(self.pitch)])

    def camera(self) -> Camera:
        eye = self.target + self.distance * self.direction()
        return Camera(eye=tuple(float(v) for v in eye), target=tuple(float(v) for v in self.target),
                      fov_deg=self.fov_deg, ortho=self.ortho, ortho_height=self.ortho_height,
                      near=max(0.02, self.distance * 0.01), far=self.distance * 4 + 20.0)

    def preset(self, name: str, bounds: np.ndarray, aspect: float) -> None:
        """Frame the (2, 3) box from a named view (top is orthographic, as in `scenemotion render`)."""
        framed = Camera.framing(bounds, name, aspect=aspect, fov_deg=self.fov_deg)
        self.target = np.asarray(framed.target, float)
        offset = np.asarray(framed.eye, float) - self.target
        self.distance = float(np.linalg.norm(offset))
        self.ortho, self.ortho_height = framed.ortho, framed.ortho_height
        if name == "top":
            self.yaw, self.pitch = -math.pi / 2, TOP_PITCH
        else:
            d = offset / self.distance
            self.yaw, self.pitch = math.atan2(d[1], d[0]), math.asin(float(np.clip(d[2], -1, 1)))

    def orbit(self, dx: float, dy: float) -> None:
        self.yaw -= dx * 0.008
        self.pitch = float(np.clip(self.pitch + dy * 0.008, math.radians(-5), TOP_PITCH))

    def pan(self, dx: float, dy: float, height_px: float) -> None:
        right, up, _ = self.camera().basis()
        span = self.ortho_height if self.ortho else 2 * self.distance * math.tan(math.radians(self.fov_deg) / 2)
        metres = span / max(height_px, 1.0)
        self.target = self.target - right * dx * metres + up * dy * metres

    def zoom(self, wheel: float, toward: np.ndarray | None = None) -> None:
        """Dolly by the wheel; with `toward` (the world point under the cursor) the target moves with the
        same factor, so that point stays under the cursor (zoom to cursor)."""
        factor = float(np.clip(self.distance * 0.88 ** wheel, 0.3, 80.0)) / self.distance
        self.distance *= factor
        self.ortho_height = float(np.clip(self.ortho_height * factor, 0.3, 80.0))
        if toward is not None:
            self.target = self.target + (1.0 - factor) * (np.asarray(toward, float) - self.target)

    def look_from(self, back: np.ndarray) -> None:
        """Orbit to where the camera sees the target from direction `back` (target -> eye), the floor
        staying level (Z up)."""
        back = np.asarray(back, float) / max(float(np.linalg.norm(back)), 1e-9)
        self.pitch = float(np.clip(math.asin(float(np.clip(back[2], -1.0, 1.0))), math.radians(-5), TOP_PITCH))
        if math.hypot(back[0], back[1]) > 1e-6:  # looking straight down keeps the heading it had
            self.yaw = math.atan2(back[1], back[0])

    def focus(self, lo: np.ndarray, hi: np.ndarray, aspect: float) -> None:
        """Look at the box lo..hi from the current direction, filling about two thirds of the view."""
        self.target = (np.asarray(lo, float) + np.asarray(hi, float)) / 2
        radius = max(float(np.linalg.norm(np.asarray(hi, float) - lo)) / 2, 0.3)
        half = math.radians(self.fov_deg) / 2
        self.distance = float(np.clip(1.5 * radius / math.sin(half) / min(aspect, 1.0), 0.5, 80.0))
        self.ortho_height = 3.0 * radius


def _polyline_distance(points: np.ndarray, xy: np.ndarray) -> tuple[float, int]:
    """Distance from `xy` to an (N, 2) polyline, and the index of the point nearest to the closest spot."""
    a, b = points[:-1], points[1:]
    d = b - a
    t = np.clip(np.sum((xy - a) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-12), 0.0, 1.0)
    dist = np.linalg.norm(a + t[:, None] * d - xy, axis=1)
    k = int(np.argmin(dist))
    return float(dist[k]), k + int(t[k] > 0.5)


def hover_lines(state: StudioState, cam: Camera, px: float, py: float, w: int, h: int,
                heatmap_z: float | None) -> list[str]:
    """What the tooltip says about the spot under the mouse: the heatmap cell's score (when the heatmap is
    shown, floating at `heatmap_z`), the nearest path's length and cost, and the motion frame at which
    the body passes there."""
    lines = []
    if heatmap_z is not None:
        heat = state.heatmap
        xy = floor_point(cam, px, py, w, h, z=heatmap_z)
        if xy is not None:
            j, i = (int(v) for v in np.floor((xy - np.asarray(heat.grid.origin)) / heat.grid.cell))
            if 0 <= i < heat.values.shape[0] and 0 <= j < heat.values.shape[1]:
                v = heat.values[i, j]
                lines.append(f"{heat.action} validity at cell ({i}, {j}): "
                             + (f"{v:.3g}" if np.isfinite(v) else "nothing fits"))
    run = state.run
    xy = floor_point(cam, px, py, w, h, z=PATH_Z) if run is not None and state.show_paths else None
    if xy is not None:
        near = []
        for i, alternatives in enumerate(run.result.paths):
            if ("path", i) in state.hidden:
                continue
            for k, p in enumerate(alternatives):
                if len(p.points) >= 2:
                    near.append((_polyline_distance(np.asarray(p.points, float), xy)[0], i, k, p))
        if near and min(near, key=lambda n: n[0])[0] <= HOVER_RADIUS:
            _, i, k, p = min(near, key=lambda n: n[0])
            chosen = " (chosen)" if k == run.request.paths.chosen(i) else ""
            lines.append(f"path {i + 1}, sample {k + 1}{chosen}: {p.length:.2f} m, cost {p.cost:.1f}")
            trans = np.asarray(run.result.motion.trans, float)
            if state.show_body and len(trans) >= 2:
                dist, f = _polyline_distance(trans[:, :2], xy)
                if dist <= HOVER_RADIUS:
                    lines.append(f"the body passes here at frame {f} ({f / FPS:.2f} s) of {len(trans)}")
    return lines


def _u32(rgb, alpha: float = 1.0) -> int:
    return imgui.color_convert_float4_to_u32(imgui.ImVec4(float(rgb[0]), float(rgb[1]), float(rgb[2]), alpha))


class Viewport:
    """Owns the GL structures and the FBO; `show(state)` draws the Viewport window's contents."""

    def __init__(self, ctx: moderngl.Context, state: StudioState) -> None:
        self.ctx = ctx
        self.screen = ctx.detect_framebuffer()  # hello_imgui's framebuffer, restored after each render
        self.items: dict[str, object] = {}
        self.groups: dict[str, str] = {}  # name -> which toggle shows it
        self.owners: dict[str, tuple[str, int]] = {}  # name -> the Outliner item whose "hide" hides it
        self.editor = Editor()
        self.canvas = (0.0, 0.0, 1, 1)  # the image's screen x, y, width, height (for picking and tests)
        self.orbit = OrbitCamera()
        self.size = (0, 0)
        self.texture = self.depth = self.fbo = None
        self._frame_shown = -1
        self._to_trail = np.eye(4, dtype=np.float32)  # display-mesh skinning -> the trail's coarse mesh
        # What the FBO holds: redrawing the same picture every UI frame is most of an idle frame on llvmpipe.
        self._structure = 0  # bumped by every register / removal, so a reused id() never passes for the old item
        self._drawn: tuple | None = None
        self.still = CachedLayer(ctx)  # the opaque structures outside LIVE_GROUPS, colour and depth
        self._held = False  # this frame drew only the still layer; the rest comes next frame
        self._editing = False  # the left press in progress belongs to the Editor, not the orbit
        self._meshes: list[tuple[object, SkinnedMesh]] = []  # (SkinBinding, its mesh on the GPU)
        self.show_scene(state.scene, state.plain_scene)

    def show_scene(self, scene, plain: bool = False) -> None:
        """Draw this scene (semantic colours, or `plain`) in place of the previous one and its results; frame it."""
        for group in ("anchors", "ghosts", "paths", "body", "trail", "heatmap", "masks", "drag"):
            self.remove_group(group)
        self.register("scene", "scene", scene_mesh(self.ctx, scene, plain))
        self.bounds = np.asarray(scene.bounds, float)
        self.orbit.preset("three_quarter", self.bounds, max(self.size[0], 16) / max(self.size[1], 9))
        self._generation, self._heatmap_of, self._masks_of = -1, None, ()

    # --- structures --------------------------------------------------------------------------------

    def register(self, name: str, group: str, renderable, owner: tuple[str, int] | None = None) -> None:
        old = self.items.pop(name, None)
        if old is not None:
            old.release()
        self._structure += 1
        self.items[name] = renderable
        self.groups[name] = group
        if owner is not None:
            self.owners[name] = owner

    def mesh_of(self, binding) -> SkinnedMesh:
        """The GPU mesh of a core.export.skin.SkinBinding, uploaded the first time it is asked for."""
        for b, mesh in self._meshes:
            if b is binding:
                return mesh
        self._meshes.append((binding, skinned_mesh(self.ctx, binding)))
        return self._meshes[-1][1]

    def remove_group(self, group: str) -> None:
        for name in [n for n, g in self.groups.items() if g == group]:
            self._structure += 1
            self.items.pop(name).release()
            del self.groups[name]
            self.owners.pop(name, None)

    def sync(self, state: StudioState) -> None:
        """Upload what arrived since the last frame; cheap when nothing did."""
        if state.generation != self._generation and state.run is not None:
            self._generation = state.generation
            self._upload_run(state)
        if state.heatmap is not None and state.heatmap is not self._heatmap_of:
            self._heatmap_of = state.heatmap
            h = state.heatmap
            finite = h.values[np.isfinite(h.values)]
            self.heat_range = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            self.register("heatmap", "heatmap", heatmap_overlay(
                self.ctx, h.grid, h.values, *self.heat_range, z=state.cut_height + HEATMAP_ABOVE_CUT,
                impossible=(0, 0, 0, 0)))
        self._sync_edits(state)
        if state.run is not None and "body" in self.items:
            skin = state.run.skin
            f = int(np.clip(round(state.timeline.frame), 0, len(skin) - 1))
            if f != self._frame_shown:
                self.items["body"].pose(skin[f])  # 22 matrices; the GPU skins the mesh
                for k in range(1, TRAIL_BODIES + 1):  # the coarse mesh's bind pose is its own
                    self.items[f"trail/{k}"].pose(skin[max(f - k * TRAIL_EVERY, 0)] @ self._to_trail)
                self._frame_shown = f

    def _sync_edits(self, state: StudioState) -> None:
        """The painted masks (the stroke in progress, else the committed ones) and the dragged ghost."""
        paint = self.editor.paint
        constraints = state.committed.constraints if state.committed is not None else ()
        key = (id(constraints), paint.revision)
        if key != self._masks_of and state.run is not None:
            self._masks_of = key
            self.remove_group("masks")
            grid = state.worker.pipeline.planning.grid
            masks = paint.masks if paint.masks is not None else masks_of(constraints, grid.shape)
            for mode, mask in masks.items():
                if mask.any():  # views.mask_overlay would draw cell borders over the whole floor
                    rgba = np.where(mask[..., None], np.array(MASK_RGBA[mode], np.uint8), np.uint8(0)).astype(np.uint8)
                    overlay = GridOverlay(self.ctx, grid.origin, grid.cell, rgba, z=MASK_Z)
                    self.register(f"mask/{mode}", "masks", overlay)
        d = self.editor.drag
        if d is None and "drag" in self.items:
            self.remove_group("drag")
        elif d is not None and d.moved_px > 0:
            if "drag" not in self.items:
                self.register("drag", "drag", SkinnedBody(self.mesh_of(state.run.binding)))
            ghost = self.items["drag"]
            ghost.pose(d.ghost_skin())  # 22 matrices per mouse move, no vertices
            ghost.color = d.ghost_rgba()

    def _upload_run(self, state: StudioState) -> None:
        run = state.run
        r = run.result
        for group in ("anchors", "ghosts", "paths"):
            self.remove_group(group)
        body, ghost = self.mesh_of(run.binding), self.mesh_of(run.ghost_binding)
        for i, (a, skin) in enumerate(zip(r.chosen_anchors, run.anchor_skins)):
            color = ACTION_COLORS[a.choice.action] if r.anchor_valid[i] else INVALID_COLOR
            self.register(f"anchor/{i}", "anchors", SkinnedBody(body, skin, color), ("anchor", i))
        for k, g in enumerate(run.ghosts):
            self.register(f"ghost/{k}", "ghosts", SkinnedBody(ghost, g.skin, (*ACTION_COLORS[g.action], GHOST_ALPHA)),
                          ("anchor", g.anchor))
        colors = path_colors(max(run.request.paths.samples, 1))
        for i, alternatives in enumerate(r.paths):
            chosen = run.request.paths.chosen(i)
            for k, p in enumerate(alternatives):
                if len(p.points) < 2:
                    continue
                on_top = k == chosen
                z = PATH_Z + (0.01 if on_top else 0.002 * k)  # no z-fighting where lanes overlap
                pts = np.column_stack([p.points, np.full(len(p.points), z)])
                rgba = np.array([*colors[k], 1.0 if on_top else OTHER_PATH_ALPHA])
                width = CHOSEN_PATH_WIDTH if on_top else PATH_WIDTH
                self.register(f"path/{i}/{k}", "paths", LineRenderable(self.ctx, pts, rgba, width), ("path", i))
                verts, tris = arrowheads(p.points, z + 0.001, ARROW_SIZE * width, ARROW_EVERY)
                self.register(f"arrows/{i}/{k}", "paths", MeshRenderable(self.ctx, verts, tris, rgba, flat=True),
                              ("path", i))
        self.register("body", "body", SkinnedBody(body, color=BODY_COLOR))
        self._to_trail = (run.binding.bind @ np.linalg.inv(run.ghost_binding.bind)).astype(np.float32)
        for k, alpha in zip(range(TRAIL_BODIES, 0, -1), trail_alphas(TRAIL_BODIES + 1)):
            self.register(f"trail/{k}", "trail", SkinnedBody(ghost, color=(*BODY_COLOR, 0.6 * alpha)))
        self._frame_shown = -1

    def visible(self, state: StudioState) -> list:
        shown = {"scene": True, "anchors": state.show_anchors, "ghosts": state.show_ghosts,
                 "paths": state.show_paths, "body": state.show_body, "masks": True, "drag": True,
                 "trail": state.show_body and state.timeline.trail,
                 "heatmap": state.show_heatmap and state.heatmap is not None
                 and state.heatmap.action == state.heatmap_action}
        # A trail ghost older than the motion's first frame would stand on it: not drawn.
        young = self._frame_shown // TRAIL_EVERY
        return [r for name, r in self.items.items()
                if shown[self.groups[name]] and self.owners.get(name) not in state.hidden
                and not (name.startswith("trail/") and int(name[6:]) > young)]

    # --- rendering ---------------------------------------------------------------------------------

    def _ensure_fbo(self, w: int, h: int) -> None:
        if (w, h) == self.size:
            return
        for obj in (self.fbo, self.texture, self.depth):
            if obj is not None:
                obj.release()
        self.texture = self.ctx.texture((w, h), 4, samples=0)
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.depth = self.ctx.depth_renderbuffer((w, h), samples=0)
        self.fbo = self.ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
        self.size = (w, h)

    def render(self, state: StudioState, w: int, h: int, if_changed: bool = False, spread: bool = False) -> bool:
        """Draw the viewport into the FBO; with `if_changed`, only when the picture would differ from the
        one already there (camera, size, cut, what is shown or any change to it). True when it drew.

        With `spread`, a change of the still structures under an unmoved camera (a run arriving, an edit)
        is drawn over two frames: this one draws the still layer and keeps the previous picture on show,
        the next one draws the rest over it. A moving camera is drawn at once, frame after frame."""
        self._ensure_fbo(w, h)
        cam = self.orbit.camera()
        view, proj = cam.view_matrix(), cam.projection_matrix(w / h)
        cut = state.cut_height if state.cut_walls else float("inf")
        shown = self.visible(state)
        seen_from = (w, h, view.tobytes(), proj.tobytes(), cut)
        picture = (*seen_from, self._structure, tuple((id(r), r.version) for r in shown))
        if if_changed and picture == self._drawn:
            return False
        live = {id(self.items[name]) for name, group in self.groups.items() if group in LIVE_GROUPS}
        order = draw_sequence(shown, view)
        still = [r for r in order if getattr(r, "draw_order", OPAQUE) == OPAQUE and id(r) not in live]
        rest = [r for r in order if getattr(r, "draw_order", OPAQUE) != OPAQUE or id(r) in live]
        # The key holds the renderables themselves, so a new one at a released one's address is not the old.
        key = (seen_from, tuple((r, r.version) for r in still))
        redrew = self.still.update((w, h), key, lambda fbo: self._draw(fbo, still, view, proj, cut, clear=True))
        unmoved = self._drawn is not None and seen_from == self._drawn[:len(seen_from)]
        if spread and redrew and unmoved and not self._held:
            self._held = True
            self.screen.use()
            return False
        self._held = False
        self.still.copy_to(self.fbo)
        self._draw(self.fbo, rest, view, proj, cut, clear=False)
        self._drawn = picture
        self.screen.use()  # ImGui draws next, into hello_imgui's framebuffer
        return True

    def _draw(self, fbo: moderngl.Framebuffer, renderables: list, view: np.ndarray, proj: np.ndarray, cut: float,
              clear: bool) -> None:
        ctx = self.ctx
        fbo.use()
        ctx.viewport = (0, 0, *fbo.size)
        if clear:
            fbo.clear(*BACKGROUND, 1.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        for r in renderables:
            r.draw(view, proj, cut_height=cut)
        ctx.disable(moderngl.DEPTH_TEST)

    # --- the window ------------------------------------------------------------------------------

    def show(self, state: StudioState) -> None:
        self._toolbar(state)
        avail = imgui.get_content_region_avail()
        w, h = max(int(avail.x), 16), max(int(avail.y), 16)
        self.sync(state)
        self.render(state, w, h, if_changed=True, spread=True)
        origin = imgui.get_cursor_screen_pos()
        self.canvas = (origin.x, origin.y, w, h)
        # GL images are bottom-up: flip v.
        imgui.image(imgui.ImTextureRef(self.texture.glo), imgui.ImVec2(w, h), imgui.ImVec2(0, 1), imgui.ImVec2(1, 0))
        # Before the canvas button: ImGuizmo takes a press only while no item is active.
        self._view_cube()
        imgui.set_cursor_screen_pos(origin)
        flags = (imgui.ButtonFlags_.mouse_button_left | imgui.ButtonFlags_.mouse_button_right
                 | imgui.ButtonFlags_.mouse_button_middle)
        imgui.invisible_button("viewport_canvas", imgui.ImVec2(w, h), flags)
        if not self._on_view_cube():
            self._mouse(state, h)
            self._hover_tooltip(state)
        self._legend(state, origin, w, h)
        self._brush_outline(state)

    def _cube_corner(self) -> imgui.ImVec2:
        x0, y0, w, _ = self.canvas
        return imgui.ImVec2(x0 + w - VIEW_CUBE_PX, y0)

    def _on_view_cube(self) -> bool:
        """Whether the mouse is over the view cube (or dragging it), which then gets the clicks."""
        m, c = imgui.get_io().mouse_pos, self._cube_corner()
        over = c.x <= m.x < c.x + VIEW_CUBE_PX and c.y <= m.y < c.y + VIEW_CUBE_PX
        return over or imguizmo.im_guizmo.is_using_view_manipulate()

    def _view_cube(self) -> None:
        """ImGuizmo's view cube: a click on a face, edge or corner turns the camera to look along it (the
        cube eases there over a few frames; each frame's view becomes the orbit's yaw and pitch)."""
        gizmo = imguizmo.im_guizmo
        gizmo.begin_frame()
        gizmo.set_drawlist()
        # ImGuizmo draws the cube turned half a turn about the view axis from our camera's picture.
        view = HALF_TURN @ self.orbit.camera().view_matrix().astype(np.float64)
        m = gizmo.Matrix16([float(v) for v in view.T.ravel()])  # column-major
        gizmo.view_manipulate(m, self.orbit.distance, self._cube_corner(), imgui.ImVec2(VIEW_CUBE_PX, VIEW_CUBE_PX),
                              0x00000000)
        turned = np.array(m.values, np.float64).reshape(4, 4).T
        if np.abs(turned[:3, :3] - view[:3, :3]).max() > 1e-5:
            self.orbit.look_from(turned[2, :3])  # a view's third row points from the target to the eye

    def _toolbar(self, state: StudioState) -> None:
        for name in PRESETS:
            if imgui.small_button(name.replace("_", " ")):
                self.orbit.preset(name, self.bounds, max(self.size[0], 1) / max(self.size[1], 1))
            if imgui.is_item_hovered():
                imgui.set_tooltip(f"frame the scene from the {name.replace('_', ' ')} view")
            imgui.same_line()
        _, self.orbit.ortho = imgui.checkbox("ortho", self.orbit.ortho)
        imgui.same_line()
        changed, state.plain_scene = imgui.checkbox("plain", state.plain_scene)
        if changed:
            self.items["scene"].update(colors=scene_colors(state.scene, state.plain_scene))
        if imgui.is_item_hovered():
            imgui.set_tooltip("the scene in one neutral colour instead of its semantic classes")
        imgui.same_line()
        _, state.cut_walls = imgui.checkbox("cut walls", state.cut_walls)
        if imgui.is_item_hovered():
            imgui.set_tooltip("hide walls and doors above the cut height, so rooms are seen from above")
        imgui.same_line()
        imgui.set_next_item_width(imgui.get_font_size() * 6)
        _, state.cut_height = imgui.slider_float("##cut", state.cut_height, 0.3, 3.0, "cut %.1f m")
        imgui.same_line()
        if imgui.small_button("focus"):
            self.focus_selection(state)
        if imgui.is_item_hovered():
            imgui.set_tooltip("frame the selected anchor, path or body (nothing selected: the scene); key F")
        imgui.same_line()
        imgui.text_disabled("(mouse?)")
        if imgui.is_item_hovered():
            imgui.set_tooltip("in the view: left drag orbits, right or middle drag pans, the wheel zooms to the\n"
                              "cursor, F frames the selection;\n" + DRAG_HINT)
        self.editor.toolbar(state)

    def _mouse(self, state: StudioState, height_px: int) -> None:
        io = imgui.get_io()
        x0, y0, w, h = self.canvas
        px, py = io.mouse_pos.x - x0, io.mouse_pos.y - y0
        cam = self.orbit.camera()
        if imgui.is_item_activated() and imgui.is_mouse_clicked(imgui.MouseButton_.left):
            self._editing = self.editor.press(state, cam, px, py, w, h)
        if imgui.is_item_deactivated() and self._editing:
            self._editing = False
            self.editor.release(state)
        if imgui.is_item_active():
            dx, dy = io.mouse_delta.x, io.mouse_delta.y
            if self._editing:
                if dx or dy:
                    self.editor.move(state, cam, px, py, w, h, dx, dy, io.key_shift)
            elif imgui.is_mouse_down(imgui.MouseButton_.left):
                self.orbit.orbit(dx, dy)
            elif imgui.is_mouse_down(imgui.MouseButton_.right) or imgui.is_mouse_down(imgui.MouseButton_.middle):
                self.orbit.pan(dx, dy, height_px)
        if imgui.is_item_hovered() and io.mouse_wheel != 0.0:
            self.orbit.zoom(io.mouse_wheel, self._under_cursor(cam, px, py, w, h))
        if imgui.is_window_hovered() and not io.want_text_input and imgui.is_key_pressed(imgui.Key.f, False):
            self.focus_selection(state)

    def _under_cursor(self, cam: Camera, px: float, py: float, w: int, h: int) -> np.ndarray | None:
        """The floor point under the cursor, if it lies in (or near) the scene."""
        hit = floor_point(cam, px, py, w, h)
        lo, hi = self.bounds[0, :2] - 1.0, self.bounds[1, :2] + 1.0
        return None if hit is None or (hit < lo).any() or (hit > hi).any() else np.append(hit, 0.0)

    def selection_box(self, state: StudioState) -> tuple[np.ndarray, np.ndarray]:
        """World box of the selected anchor, path or the body at the current frame; the scene without one."""
        run, sel = state.run, state.selected
        if run is not None and sel is not None:
            kind, i = sel
            if kind == "anchor" and i < len(run.anchor_vertices):
                v = run.anchor_vertices[i]
                return v.min(0), v.max(0)
            if kind == "path" and i < len(run.result.chosen_paths):
                p = np.asarray(run.result.chosen_paths[i].points, float)
                return np.append(p.min(0), 0.0), np.append(p.max(0), 1.7)
            trans = np.asarray(run.result.motion.trans, float)
            if kind == "motion" and len(trans):
                pelvis = trans[int(np.clip(round(state.timeline.frame), 0, len(trans) - 1))]
                return pelvis - (0.6, 0.6, 1.0), pelvis + (0.6, 0.6, 0.9)
        return self.bounds[0], self.bounds[1]

    def focus_selection(self, state: StudioState) -> None:
        """F: frame the selection (or, with none, the whole scene) from the current direction."""
        lo, hi = self.selection_box(state)
        self.orbit.focus(lo, hi, max(self.size[0], 1) / max(self.size[1], 1))

    def _hover_tooltip(self, state: StudioState) -> None:
        """Cell score, path length and cost, frame: once the mouse rests on the view and nothing is dragged."""
        if imgui.is_item_active() or not imgui.is_item_hovered(imgui.HoveredFlags_.delay_normal
                                                               | imgui.HoveredFlags_.no_shared_delay):
            return
        io, (x0, y0, w, h) = imgui.get_io(), self.canvas
        heat = self.items.get("heatmap")
        z = float(heat.center[2]) if heat is not None and any(r is heat for r in self.visible(state)) else None
        lines = hover_lines(state, self.orbit.camera(), io.mouse_pos.x - x0, io.mouse_pos.y - y0, w, h, z)
        if lines:
            imgui.set_tooltip("\n".join(lines))

    def _brush_outline(self, state: StudioState) -> None:
        """The brush's footprint on the floor under the mouse, while the paint tool is on."""
        if not (self.editor.paint.active and imgui.is_item_hovered()):
            return
        io, (x0, y0, w, h) = imgui.get_io(), self.canvas
        cam = self.orbit.camera()
        hit = floor_point(cam, io.mouse_pos.x - x0, io.mouse_pos.y - y0, w, h)
        if hit is None:
            return
        a = np.linspace(0, 2 * math.pi, 33)
        ring = np.column_stack([hit[0] + self.editor.paint.radius * np.cos(a),
                                hit[1] + self.editor.paint.radius * np.sin(a), np.zeros_like(a)])
        pts = [imgui.ImVec2(x0 + u, y0 + v) for u, v in cam.project(ring, w, h)]
        color = (0.2, 0.2, 0.2) if self.editor.paint.erase else np.asarray(MASK_RGBA[self.editor.paint.mode][:3]) / 255
        imgui.get_window_draw_list().add_polyline(pts, _u32(color), 2.0, 0)

    def _legend(self, state: StudioState, origin: imgui.ImVec2, w: int, h: int) -> None:
        """What the colours mean, drawn over the image so it is in every screenshot."""
        dl = imgui.get_window_draw_list()
        fs = imgui.get_font_size()
        entries = []
        if state.run is not None:
            req = state.run.request
            for action in dict.fromkeys(req.actions):
                entries.append((ACTION_COLORS[action], 1.0, f"anchor: {action}"))
            if state.show_ghosts and state.run.ghosts:
                entries.append(((0.6, 0.6, 0.6), GHOST_ALPHA + 0.2, "translucent: other candidates"))
            if state.show_paths and state.run.result.paths:
                colors = path_colors(max(req.paths.samples, 1))
                chosen = req.paths.chosen(0)
                for k, c in enumerate(colors):
                    entries.append((c, 1.0, f"path {k + 1}" + (" (chosen)" if k == chosen else "")))
            if state.show_body:
                entries.append((BODY_COLOR, 1.0, "body (timeline)"))
        for mode in ("avoid", "block"):
            if f"mask/{mode}" in self.items:
                entries.append((np.asarray(MASK_RGBA[mode][:3]) / 255, MASK_RGBA[mode][3] / 255,
                                f"painted: {mode} (paths go round)" if mode == "avoid" else "painted: block"))
        d = self.editor.drag
        if d is not None and d.moved_px > 0:
            verdict = "checking" if d.fit is None else "fits" if math.isfinite(d.fit) else "does not fit"
            entries.append((d.ghost_rgba()[:3], 1.0, f"dragged anchor: {verdict}"))
        if entries:
            pad, row = fs * 0.4, fs * 1.3
            width = max(imgui.calc_text_size(t).x for _, _, t in entries) + fs * 1.6 + 2 * pad
            x0, y0 = origin.x + pad, origin.y + pad
            dl.add_rect_filled(imgui.ImVec2(x0, y0), imgui.ImVec2(x0 + width, y0 + 2 * pad + row * len(entries)),
                               _u32((1, 1, 1), 0.85), 4.0)
            for k, (rgb, alpha, text) in enumerate(entries):
                y = y0 + pad + k * row
                dl.add_rect_filled(imgui.ImVec2(x0 + pad, y + 0.15 * fs), imgui.ImVec2(x0 + pad + fs, y + 1.15 * fs),
                                   _u32(rgb, alpha))
                dl.add_text(imgui.ImVec2(x0 + pad + fs * 1.4, y + 0.1 * fs), _u32((0.1, 0.1, 0.1)), text)
        if state.show_heatmap and state.heatmap is not None and "heatmap" in self.items:
            self._colorbar(dl, state, origin, w, h, fs)

    def _colorbar(self, dl, state: StudioState, origin: imgui.ImVec2, w: int, h: int, fs: float) -> None:
        vmin, vmax = self.heat_range
        title = f"{state.heatmap.action} validity [score]"
        bar_h, bar_w, pad = h * 0.35, fs, fs * 0.5
        labels = [f"{v:.3g}" for v in (vmax, (vmin + vmax) / 2, vmin)]
        width = max(imgui.calc_text_size(title).x, bar_w + fs + max(imgui.calc_text_size(t).x for t in labels))
        x1, y1 = origin.x + w - pad, origin.y + h - pad
        x0, y0 = x1 - width - 2 * pad, y1 - bar_h - 2 * pad - 1.5 * fs
        dl.add_rect_filled(imgui.ImVec2(x0, y0), imgui.ImVec2(x1, y1), _u32((1, 1, 1), 0.85), 4.0)
        dl.add_text(imgui.ImVec2(x0 + pad, y0 + pad), _u32((0.1, 0.1, 0.1)), title)
        bx, by = x0 + pad, y0 + pad + 1.5 * fs
        steps = 24
        colors = viridis(np.linspace(1.0, 0.0, steps + 1))  # top of the bar is the maximum
        for s in range(steps):
            top, bottom = _u32(colors[s]), _u32(colors[s + 1])
            dl.add_rect_filled_multi_color(imgui.ImVec2(bx, by + bar_h * s / steps),
                                           imgui.ImVec2(bx + bar_w, by + bar_h * (s + 1) / steps),
                                           top, top, bottom, bottom)
        for k, text in enumerate(labels):
            ty = by + bar_h * k / 2 - fs / 2
            dl.add_text(imgui.ImVec2(bx + bar_w + fs * 0.4, ty), _u32((0.1, 0.1, 0.1)), text)

    def release(self) -> None:
        for r in self.items.values():
            r.release()
        self.items.clear()
        for _, mesh in self._meshes:
            mesh.release()
        self._meshes.clear()
        self.still.release()
        for obj in (self.fbo, self.texture, self.depth):
            if obj is not None:
                obj.release()

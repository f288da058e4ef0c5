"""Drawable objects that own their GL resources and take plain numpy arrays.

They work in any moderngl context (EGL offscreen or the studio's window). The caller enables depth
testing and alpha blending; a renderable only touches the state it needs and puts it back.
`draw_order` tells a renderer when to draw it: 0 opaque, 1 ground overlays, 2 translucent.
`version` counts the changes made through a renderable's methods (update, pose, colour), so a viewer
can tell that its last picture still holds and skip drawing it again.
"""

from __future__ import annotations

import moderngl
import numpy as np

from app.render.gl import _with_defines, load_program, mat4_bytes
from core.paths import SHADERS

OPAQUE, OVERLAY, TRANSLUCENT = 0, 1, 2


class Versioned:
    version = 0

    def changed(self) -> None:
        self.version += 1


def _f32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _rgba(colors: np.ndarray, count: int) -> np.ndarray:
    colors = np.asarray(colors, dtype=np.float32)
    if colors.ndim == 1:  # one colour for everything
        colors = np.broadcast_to(colors, (count, colors.shape[0]))
    if colors.shape not in ((count, 3), (count, 4)):
        raise ValueError(f"colors must be ({count}, 3) or ({count}, 4), got {colors.shape}.")
    if colors.shape[1] == 3:
        colors = np.concatenate([colors, np.ones((count, 1), np.float32)], axis=1)
    return _f32(colors)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted per-vertex normals (the unnormalised face cross product carries the area)."""
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    corners = np.asarray(faces).ravel()
    normals = np.stack([np.bincount(corners, np.repeat(face_n[:, c], 3), minlength=len(v)) for c in range(3)], 1)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return _f32(np.where(length > 0, normals / np.maximum(length, 1e-12), [0.0, 0.0, 1.0]))


def eye_position(view: np.ndarray) -> np.ndarray:
    """Camera position in world space from a view matrix."""
    rot, trans = view[:3, :3].astype(np.float64), view[:3, 3].astype(np.float64)
    return -rot.T @ trans


def key_light_direction(view: np.ndarray) -> np.ndarray:
    """Unit vector towards the key light: above and to the left of the viewer, so visible faces are lit."""
    rot = view[:3, :3].astype(np.float64)
    right, up, back = rot[0], rot[1], rot[2]
    d = -0.45 * right + 0.75 * up + 0.9 * back + np.array([0.0, 0.0, 0.35])
    return d / np.linalg.norm(d)


class MeshRenderable(Versioned):
    """A triangle mesh with per-vertex colours (alpha from a 4th channel) and an optional wall cut-away.

    `colors` is (V, 3) or (V, 4), or one (3,) / (4,) colour for the whole mesh.
    `flat=True` shades each face crisply without duplicating vertices; otherwise normals are smooth.
    `cut` marks vertices whose fragments vanish above the `cut_height` given to `draw`.
    `closed=True` says the surface is closed with outward counter-clockwise winding (a body): its back
    faces are culled, which changes nothing visible and saves llvmpipe about a third of a body's cost.
    """

    def __init__(self, ctx: moderngl.Context, vertices: np.ndarray, faces: np.ndarray,
                 colors: np.ndarray, flat: bool = False, cut: np.ndarray | None = None, closed: bool = False) -> None:
        self.ctx, self.flat, self.closed = ctx, flat, closed
        self._faces = np.ascontiguousarray(faces, dtype=np.int32)
        vertices = _f32(vertices)
        self._count = len(vertices)
        rgba = _rgba(colors, self._count)
        if cut is not None and np.shape(cut) != (self._count,):
            raise ValueError(f"cut must be ({self._count},) bool, got shape {np.shape(cut)}.")
        defines = {key: 1 for key, on in (("FLAT", flat), ("CUT", cut is not None)) if on}
        self.prog = load_program(ctx, "mesh", defines)
        self.translucent = bool((rgba[:, 3] < 1.0).any())
        self.vbo_pos = ctx.buffer(vertices.tobytes())
        self.vbo_color = ctx.buffer(rgba.tobytes())
        self.ibo = ctx.buffer(self._faces.tobytes())
        content = [(self.vbo_pos, "3f", "in_position"), (self.vbo_color, "4f", "in_color")]
        self.vbo_normal = self.vbo_cut = None
        if not flat:
            self.vbo_normal = ctx.buffer(vertex_normals(vertices, self._faces).tobytes())
            content.append((self.vbo_normal, "3f", "in_normal"))
        if cut is not None:
            self.vbo_cut = ctx.buffer(_f32(np.asarray(cut, bool)).tobytes())
            content.append((self.vbo_cut, "1f", "in_cut"))
        self.vao = ctx.vertex_array(self.prog, content, index_buffer=self.ibo, index_element_size=4)
        self.center = vertices.mean(axis=0) if self._count else np.zeros(3, np.float32)

    @property
    def draw_order(self) -> int:
        return TRANSLUCENT if self.translucent else OPAQUE

    def update(self, vertices: np.ndarray | None = None, colors: np.ndarray | None = None) -> None:
        """Rewrite positions and/or colours in place (same vertex count; the topology is fixed)."""
        self.changed()
        if vertices is not None:
            vertices = _f32(vertices)
            if vertices.shape != (self._count, 3):
                raise ValueError(f"update needs ({self._count}, 3) vertices, got {vertices.shape}.")
            self.vbo_pos.write(vertices.tobytes())
            if self.vbo_normal is not None:
                self.vbo_normal.write(vertex_normals(vertices, self._faces).tobytes())
            self.center = vertices.mean(axis=0)
        if colors is not None:
            rgba = _rgba(colors, self._count)
            self.vbo_color.write(rgba.tobytes())
            self.translucent = bool((rgba[:, 3] < 1.0).any())

    def draw(self, view: np.ndarray, proj: np.ndarray, cut_height: float = float("inf")) -> None:
        draw_lit(self.ctx, self.prog, self.vao, view, proj, cut_height, self.closed, self.translucent)

    def release(self) -> None:
        for obj in (self.vao, self.vbo_pos, self.vbo_color, self.vbo_cut, self.vbo_normal, self.ibo):
            if obj is not None:
                obj.release()


def draw_lit(ctx: moderngl.Context, prog: moderngl.Program, vao: moderngl.VertexArray, view: np.ndarray,
             proj: np.ndarray, cut_height: float, closed: bool, translucent: bool) -> None:
    """One draw of a lit triangle mesh (shaders/mesh.frag) with the view's uniforms set first."""
    prog["u_view"].write(mat4_bytes(view))
    prog["u_proj"].write(mat4_bytes(proj))
    prog["u_light_dir"].value = tuple(key_light_direction(view))
    # Variants drop the uniforms they do not use (flat: u_eye; no cut flags: u_cut_height).
    if "u_cut_height" in prog:
        prog["u_cut_height"].value = min(float(cut_height), 3.0e38)  # GLSL has no inf literal
    if "u_eye" in prog:
        prog["u_eye"].value = tuple(eye_position(view))
    if closed:
        ctx.enable(moderngl.CULL_FACE)  # glCullFace's default: back faces
    if translucent:
        # Depth first (alpha 0 blends to nothing), then colour only where the depth matches, so a ghost
        # shows its nearest surface rather than its insides. Assumes the caller's "<" depth test and
        # SRC_ALPHA / ONE_MINUS_SRC_ALPHA blending (a colour mask would need re-binding the framebuffer).
        prog["u_depth_only"].value = True
        vao.render(moderngl.TRIANGLES)
        prog["u_depth_only"].value = False
        ctx.depth_func = "<="
        vao.render(moderngl.TRIANGLES)
        ctx.depth_func = "<"
    else:
        vao.render(moderngl.TRIANGLES)
    if closed:
        ctx.disable(moderngl.CULL_FACE)


class SkinnedMesh:
    """A mesh bound to a skeleton, uploaded once in its bind pose and posed on the GPU by linear blend
    skinning (shaders/skinned.vert). It is shared, not drawn: each `SkinnedBody` made from it is one
    posed, coloured instance that owns only its (J, 4, 4) skinning matrices (joint world transform @
    inverse bind) and a colour, so a new pose, a new body or a whole new set of bodies uploads nothing.

    `joints` / `weights` are (V, K <= 4) influences per vertex (weights summing to 1), as in
    core.export.skin.SkinBinding. `closed=True`: back faces are culled (see MeshRenderable).
    """

    def __init__(self, ctx: moderngl.Context, vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray,
                 weights: np.ndarray, num_joints: int, closed: bool = False) -> None:
        count, k = np.shape(weights)
        if np.shape(joints) != (count, k) or k > 4 or count != len(vertices):
            raise ValueError(f"joints {np.shape(joints)} and weights {np.shape(weights)} must be (V, K <= 4) "
                             f"for {len(vertices)} vertices.")
        if len(joints) and (np.min(joints) < 0 or np.max(joints) >= num_joints):
            raise ValueError(f"joint indices must lie in [0, {num_joints}).")
        pad = ((0, 0), (0, 4 - k))
        vertices, faces = _f32(vertices), np.ascontiguousarray(faces, dtype=np.int32)
        self.ctx, self.closed, self.num_joints, self.count = ctx, closed, num_joints, len(vertices)
        self.bind_center = np.append(vertices.mean(axis=0) if len(vertices) else np.zeros(3), 1.0)
        self.prog = load_program(ctx, "mesh", {"NUM_JOINTS": num_joints}, vertex="skinned")
        self.buffers = {"in_position": ctx.buffer(vertices.tobytes()),
                        "in_normal": ctx.buffer(vertex_normals(vertices, faces).tobytes()),
                        "in_joint_ids": ctx.buffer(np.ascontiguousarray(np.pad(joints, pad), np.int32).tobytes()),
                        "in_weights": ctx.buffer(_f32(np.pad(weights, pad)).tobytes())}
        self.ibo = ctx.buffer(faces.tobytes())
        formats = {"in_position": "3f", "in_normal": "3f", "in_joint_ids": "4i", "in_weights": "4f"}
        self.vao = ctx.vertex_array(self.prog, [(b, formats[n], n) for n, b in self.buffers.items()],
                                    index_buffer=self.ibo, index_element_size=4)
        self._feedback = None

    def check(self, skin: np.ndarray) -> np.ndarray:
        skin = np.asarray(skin, dtype=np.float32)
        if skin.shape != (self.num_joints, 4, 4):
            raise ValueError(f"pose needs ({self.num_joints}, 4, 4) matrices, got {skin.shape}.")
        return skin

    def skinned_vertices(self, skin: np.ndarray) -> np.ndarray:
        """(V, 3) the vertices posed by `skin` as the GPU computes them, read back by transform feedback (tests)."""
        if self._feedback is None:
            src = (SHADERS / "skinned.vert").read_text()
            prog = self.ctx.program(vertex_shader=_with_defines(src, {"NUM_JOINTS": self.num_joints}),
                                    varyings=["v_world"])
            names = ("in_position", "in_joint_ids", "in_weights")
            vao = self.ctx.vertex_array(prog, [(self.buffers[n], f, n) for n, f in zip(names, ("3f", "4i", "4f"))],
                                        skip_errors=True)
            # A draw needs a complete framebuffer even with nothing rasterised (EGL contexts have none).
            target = self.ctx.simple_framebuffer((1, 1))
            self._feedback = (prog, vao, self.ctx.buffer(reserve=max(self.count, 1) * 12), target)
        prog, vao, out, target = self._feedback
        prog["u_joints"].write(_joint_bytes(self.check(skin)))
        previous = self.ctx.fbo
        target.use()
        vao.transform(out, moderngl.POINTS, vertices=self.count)
        if previous is not None and not isinstance(previous.mglo, moderngl.InvalidObject):  # still alive
            previous.use()
        return np.frombuffer(out.read(), np.float32).reshape(-1, 3)[:self.count].copy()

    def release(self) -> None:
        for obj in (self.vao, *self.buffers.values(), self.ibo, *(self._feedback or ())):
            obj.release()


def _joint_bytes(skin: np.ndarray) -> bytes:
    return np.ascontiguousarray(skin.transpose(0, 2, 1)).tobytes()  # column-major, per joint


class SkinnedBody(Versioned):
    """One posed instance of a SkinnedMesh: `pose(skin)` takes one frame's (J, 4, 4) skinning matrices (row-major
    math layout, as mat4_bytes takes them), `color` is an RGB or RGBA tuple (alpha < 1: a translucent ghost).
    Releasing it frees nothing on the GPU: the mesh belongs to whoever made it."""

    def __init__(self, mesh: SkinnedMesh, skin: np.ndarray | None = None, color=(1.0, 1.0, 1.0)) -> None:
        self.mesh = mesh
        self.color = color
        self.pose(np.tile(np.eye(4, dtype=np.float32), (mesh.num_joints, 1, 1)) if skin is None else skin)

    @property
    def color(self) -> tuple[float, float, float, float]:
        return self._rgba

    @color.setter
    def color(self, color) -> None:
        c = tuple(float(v) for v in color)
        self._rgba = c if len(c) == 4 else (*c, 1.0)
        self.changed()

    @property
    def ctx(self) -> moderngl.Context:
        return self.mesh.ctx

    @property
    def translucent(self) -> bool:
        return self._rgba[3] < 1.0

    @property
    def draw_order(self) -> int:
        return TRANSLUCENT if self.translucent else OPAQUE

    def pose(self, skin: np.ndarray) -> None:
        skin = self.mesh.check(skin)
        self.changed()
        self.skin = skin
        self._skin_bytes = _joint_bytes(skin)
        self.center = (skin[0] @ self.mesh.bind_center)[:3]  # follows the root joint

    def draw(self, view: np.ndarray, proj: np.ndarray, cut_height: float = float("inf")) -> None:
        m = self.mesh
        m.prog["u_joints"].write(self._skin_bytes)
        m.prog["u_color"].value = self._rgba
        draw_lit(m.ctx, m.prog, m.vao, view, proj, cut_height, m.closed, self.translucent)

    def skinned_vertices(self) -> np.ndarray:
        return self.mesh.skinned_vertices(self.skin)

    def release(self) -> None:
        pass  # the shared SkinnedMesh holds the GPU buffers


class GridOverlay(Versioned):
    """An RGBA image of grid cells lying on the plane z, one texel per cell (row i = y, column j = x).

    It covers `nx * cell` by `ny * cell` metres from `origin` and is drawn without depth writes, so
    bodies and paths drawn later stay visible above it. `border_px` > 0 draws thin cell borders.
    """

    draw_order = OVERLAY

    def __init__(self, ctx: moderngl.Context, origin: np.ndarray, cell: float, rgba: np.ndarray,
                 z: float = 0.01, border_px: float = 0.0,
                 border_color: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.35)) -> None:
        self.ctx = ctx
        self.border_px, self.border_color = border_px, border_color
        rgba = self._check(rgba)
        self.shape = rgba.shape[:2]
        ny, nx = self.shape
        x0, y0 = (float(o) for o in origin)
        x1, y1 = x0 + nx * cell, y0 + ny * cell
        quad = np.array([[x0, y0, z, 0, 0], [x1, y0, z, 1, 0], [x0, y1, z, 0, 1], [x1, y1, z, 1, 1]], np.float32)
        self.prog = load_program(ctx, "overlay")
        self.vbo = ctx.buffer(quad.tobytes())
        self.vao = ctx.vertex_array(self.prog, [(self.vbo, "3f 2f", "in_position", "in_uv")])
        # Texture row 0 is sampled at v = 0, i.e. at y0, so the array uploads as it is.
        self.texture = ctx.texture((nx, ny), 4, rgba.tobytes())
        self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.texture.repeat_x = self.texture.repeat_y = False
        self.center = np.array([(x0 + x1) / 2, (y0 + y1) / 2, z], np.float32)

    @staticmethod
    def _check(rgba: np.ndarray) -> np.ndarray:
        rgba = np.asarray(rgba)
        if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
            raise ValueError(f"overlay image must be (ny, nx, 4) uint8, got {rgba.shape} {rgba.dtype}.")
        return np.ascontiguousarray(rgba)

    def update(self, rgba: np.ndarray) -> None:
        self.changed()
        rgba = self._check(rgba)
        if rgba.shape[:2] != self.shape:
            raise ValueError(f"overlay update needs a {self.shape} grid, got {rgba.shape[:2]}.")
        self.texture.write(rgba.tobytes())

    def draw(self, view: np.ndarray, proj: np.ndarray, cut_height: float = float("inf")) -> None:
        ny, nx = self.shape
        self.prog["u_view"].write(mat4_bytes(view))
        self.prog["u_proj"].write(mat4_bytes(proj))
        self.prog["u_cells"].value = (float(nx), float(ny))
        self.prog["u_border_px"].value = float(self.border_px)
        self.prog["u_border_color"].value = tuple(self.border_color)
        self.prog["u_texture"].value = 0
        self.texture.use(0)
        fbo = self.ctx.fbo
        depth_mask = fbo.depth_mask
        fbo.depth_mask = False
        self.vao.render(moderngl.TRIANGLE_STRIP)
        fbo.depth_mask = depth_mask

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.texture):
            obj.release()


def ribbon(points: np.ndarray, width: float) -> np.ndarray:
    """(N, 3) polyline -> (2N, 3) triangle-strip vertices, `width` metres wide, flat in the XY plane.

    Interior points use a (clamped) mitre join so the width stays even around turns.
    """
    p = np.asarray(points, dtype=np.float64)
    d = _horizontal_directions(p)
    incoming, outgoing = np.vstack([d[:1], d]), np.vstack([d, d[-1:]])
    t = incoming + outgoing
    t_len = np.linalg.norm(t, axis=1, keepdims=True)
    t = np.where(t_len > 1e-6, t / np.maximum(t_len, 1e-12), outgoing)  # a U-turn has no mean direction
    normal = _perp(t)
    miter = 1.0 / np.clip(np.abs(np.sum(normal * _perp(outgoing), axis=1, keepdims=True)), 0.5, 1.0)
    offset = np.zeros_like(p)
    offset[:, :2] = normal * miter * (width / 2.0)
    return _f32(np.stack([p + offset, p - offset], axis=1).reshape(-1, 3))


def _perp(d: np.ndarray) -> np.ndarray:
    return np.stack([-d[:, 1], d[:, 0]], axis=1)


def _horizontal_directions(p: np.ndarray) -> np.ndarray:
    """Unit XY direction of each segment; vertical or zero-length steps borrow the previous one."""
    d = np.diff(p[:, :2], axis=0)
    length = np.linalg.norm(d, axis=1)
    good = length > 1e-9
    if not good.any():
        return np.tile([1.0, 0.0], (len(d), 1))
    idx = np.maximum.accumulate(np.where(good, np.arange(len(d)), -1))
    idx[idx < 0] = np.argmax(good)  # leading gaps take the first real step
    return d[idx] / length[idx, None]


class LineRenderable(Versioned):
    """A polyline drawn as a flat ribbon `width` metres wide (for paths on the floor), unlit."""

    def __init__(self, ctx: moderngl.Context, points: np.ndarray, colors: np.ndarray, width: float = 0.05) -> None:
        points = np.asarray(points, dtype=np.float32)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise ValueError(f"a line needs (N >= 2, 3) points, got {points.shape}.")
        self.ctx, self.width, self._count = ctx, float(width), len(points)
        self.prog = load_program(ctx, "line")
        rgba = _rgba(colors, self._count)
        self.translucent = bool((rgba[:, 3] < 1.0).any())
        self.vbo_pos = ctx.buffer(ribbon(points, self.width).tobytes())
        self.vbo_color = ctx.buffer(np.repeat(rgba, 2, axis=0).tobytes())
        self.vao = ctx.vertex_array(self.prog, [(self.vbo_pos, "3f", "in_position"),
                                                (self.vbo_color, "4f", "in_color")])
        self.center = points.mean(axis=0)

    @property
    def draw_order(self) -> int:
        return TRANSLUCENT if self.translucent else OPAQUE

    def update(self, points: np.ndarray | None = None, colors: np.ndarray | None = None) -> None:
        """Rewrite points and/or colours in place (same point count)."""
        self.changed()
        if points is not None:
            points = np.asarray(points, dtype=np.float32)
            if points.shape != (self._count, 3):
                raise ValueError(f"line update needs ({self._count}, 3) points, got {points.shape}.")
            self.vbo_pos.write(ribbon(points, self.width).tobytes())
            self.center = points.mean(axis=0)
        if colors is not None:
            rgba = _rgba(colors, self._count)
            self.vbo_color.write(np.repeat(rgba, 2, axis=0).tobytes())
            self.translucent = bool((rgba[:, 3] < 1.0).any())

    def draw(self, view: np.ndarray, proj: np.ndarray, cut_height: float = float("inf")) -> None:
        self.prog["u_view"].write(mat4_bytes(view))
        self.prog["u_proj"].write(mat4_bytes(proj))
        self.vao.render(moderngl.TRIANGLE_STRIP)

    def release(self) -> None:
        for obj in (self.vao, self.vbo_pos, self.vbo_color):
            obj.release()

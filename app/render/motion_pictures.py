"""Pictures of a motion: rendered frames, a captioned contact sheet, a ghost trail, GIF / MP4 animations.

Every picture uses one fixed camera framing the whole motion (all frames' joints, padded to the body's
reach, plus the scene or a floor patch), so the trajectory reads across frames. A sequence is drawn in
one EGL context with one body mesh whose vertex buffer is rewritten per frame. Bodies are posed in
chunks (Anny is ~5x cheaper per frame in a batch of 32 than one at a time).
"""

from __future__ import annotations

import functools
import math
import os
import secrets
from collections.abc import Iterator, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from app.render import legend
from app.render import camera as camera_module
from app.render.camera import Camera
from app.render.gl import create_offscreen_context
from app.render.offscreen import render
from app.render.pictures import CUT_HEIGHT, FLOOR_COLOR
from app.render.renderables import GridOverlay, LineRenderable, MeshRenderable
from app.render.views import BODY_COLOR, body_mesh, scene_mesh
from core.body.anny_body import anny_body
from core.data.motion import Motion
from core.errors import UserError
from core.fileio import write_atomically
from core.scene.scene import Scene

CHUNK = 32  # frames posed per Anny call
MAX_ANIMATION_FRAMES = 300  # longer motions are subsampled (and the result says so)
GIF_MAX_FPS = 50.0  # GIF delays are in 1/100 s and viewers slow down anything under 20 ms
SUFFIXES = (".png", ".gif", ".mp4")
KINDS = ("sheet", "trail")
VIEWS = tuple(camera_module._VIEW_DIRS)  # three_quarter, front, side, top
PATH_COLOR = (0.16, 0.38, 0.86)  # the pelvis path on the floor
GRID_CELL = 0.5  # metres between the floor patch's grid lines
FLOOR_MARGIN = 0.4  # floor patch beyond the joints' reach, metres
# Joints -> skin: the mesh reaches this far beyond the SMPL-22 joints (hands, toes, top of the head).
BODY_REACH = np.array([[0.25, 0.25, 0.15], [0.25, 0.25, 0.30]])
FOLLOW_HALF_WIDTH = 1.3  # metres around the pelvis a follow camera keeps in view
TILE_EDGE = (200, 200, 200)


@dataclass(frozen=True)
class SavedMotionPicture:
    """What `save_animation` / `save_motion_picture` wrote, for the CLI to report in one line."""

    path: Path
    kind: str  # "sheet", "trail", "gif" or "mp4"
    frames: int  # frames in the file (tiles or poses for a PNG)
    fps: float | None  # playback rate of an animation
    source_frames: int  # frames in the motion
    subsampled: bool  # fewer frames than the motion has (cap or a lower fps)
    note: str  # one sentence saying what was written


# --- posing and framing ------------------------------------------------------------------------


def _as_scene(scene: Scene | str | None) -> Scene | None:
    if isinstance(scene, str):
        from core.scene.builtin import resolve_scene

        return resolve_scene(scene)
    return scene


def _frame_indices(motion: Motion, frames: Sequence[int] | np.ndarray | slice | None) -> np.ndarray:
    n = len(motion)
    if n == 0:
        raise UserError("the motion has no frames; there is nothing to draw.")
    if frames is None:
        return np.arange(n)
    idx = np.arange(n)[frames] if isinstance(frames, slice) else np.asarray(frames, dtype=np.int64).reshape(-1)
    if len(idx) and (idx.min() < -n or idx.max() >= n):
        raise UserError(f"frame indices must lie in 0..{n - 1} for this {n}-frame motion.")
    return idx % n


def _posed_chunks(motion: Motion, frames: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(frames, vertices (k, V, 3) float32, faces) chunks of the display mesh of the motion's body."""
    body = anny_body()
    for start in range(0, len(frames), CHUNK):
        sel = frames[start:start + CHUNK]
        with torch.no_grad():
            out = body.forward(motion.pose(sel), motion.phenotype, topology="display")
        yield sel, out.vertices.numpy().astype(np.float32, copy=False), out.faces.numpy()


def _joints(motion: Motion) -> np.ndarray:
    """(T, 22, 3) world joints of every frame (forward kinematics only: cheap for long motions)."""
    with torch.no_grad():
        pose = motion.pose()
        joints, _ = anny_body().skeleton(motion.phenotype).forward_kinematics(pose.trans.float(),
                                                                              pose.rotations.float())
    return joints.numpy()


def _body_bounds(joints: np.ndarray) -> np.ndarray:
    """(..., 22, 3) joints -> (..., 2, 3) min/max boxes reaching out to the skin."""
    lo, hi = joints.min(-2) - BODY_REACH[0], joints.max(-2) + BODY_REACH[1]
    lo[..., 2] = np.maximum(lo[..., 2], np.minimum(0.0, joints[..., 2].min(-1)))  # soles rest on the floor
    return np.stack([lo, hi], axis=-2)


def _union(*boxes: np.ndarray) -> np.ndarray:
    b = np.stack([np.asarray(x, float) for x in boxes])
    return np.stack([b[:, 0].min(0), b[:, 1].max(0)])


def _corners(boxes: np.ndarray) -> np.ndarray:
    """(..., 2, 3) boxes -> (N, 3) corner points."""
    boxes = np.asarray(boxes, float).reshape(-1, 2, 3)
    pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return np.stack([boxes[:, pick[:, a], a] for a in range(3)], axis=-1).reshape(-1, 3)


def _floor_bounds(body: np.ndarray) -> np.ndarray:
    """A floor patch under the whole motion, snapped outwards to the grid so the lines sit on whole cells."""
    lo = np.floor((body[0, :2] - FLOOR_MARGIN) / GRID_CELL) * GRID_CELL
    hi = np.ceil((body[1, :2] + FLOOR_MARGIN) / GRID_CELL) * GRID_CELL
    return np.array([[lo[0], lo[1], -0.03], [hi[0], hi[1], 0.0]])


def _extent(joints: np.ndarray, scene: Scene | None, view: str) -> tuple[np.ndarray, np.ndarray]:
    """Points the camera must see (each frame's body box, the ground's corners) and the ground's box."""
    frames = _body_bounds(joints)  # (T, 2, 3)
    whole = np.stack([frames[:, 0].min(0), frames[:, 1].max(0)])
    if scene is None:
        ground = _floor_bounds(whole)
        seen = ground
    else:
        ground = np.asarray(scene.bounds, float)
        seen = ground.copy()
        if view != "side":  # walls are cut away: the room shows up to the cut, the body above it
            seen[1, 2] = min(seen[1, 2], CUT_HEIGHT)
    return np.concatenate([_corners(frames), _corners(seen)]), ground


def frame_points(points: np.ndarray, view: str = "three_quarter", aspect: float = 4 / 3,
                 fov_deg: float = 45.0) -> Camera:
    """Like `Camera.framing`, but fitting a point set rather than its box (no empty corners above a floor).

    The same preset directions, margin and iterative re-centring; "top" (orthographic) frames the box.
    """
    points = np.asarray(points, float).reshape(-1, 3)
    box = np.stack([points.min(0), points.max(0)])
    if view == "top" or view not in camera_module._VIEW_DIRS:
        return Camera.framing(box, view, aspect, fov_deg)
    center = box.mean(0)
    rel = points - center
    radius = max(float(np.linalg.norm(rel, axis=1).max()), 1e-3)
    direction = camera_module._VIEW_DIRS[view]
    right, cam_up, forward = Camera(eye=tuple(center + direction), target=tuple(center)).basis()
    x, y, z = rel @ right, rel @ cam_up, rel @ forward
    target = center
    for _ in range(4):  # perspective makes the near half look bigger: re-centre, re-fit
        dist = camera_module._fit_distance(x, y, z, fov_deg, aspect)
        shift = camera_module._screen_center_offset(x, y, z, dist, fov_deg, aspect)
        target = target + right * shift[0] + cam_up * shift[1]
        x, y = x - shift[0], y - shift[1]
    dist = camera_module._fit_distance(x, y, z, fov_deg, aspect)
    return Camera(eye=tuple(float(c) for c in target + direction * dist), target=tuple(float(c) for c in target),
                  fov_deg=fov_deg, near=float(max(0.01, (dist - radius) * 0.5)), far=float(dist + 2.0 * radius))


def motion_camera(motion: Motion, scene: Scene | str | None = None, size: tuple[int, int] = (480, 360),
                  view: str = "three_quarter") -> Camera:
    """The fixed camera every picture of `motion` uses (whole motion + scene or floor patch in view)."""
    points, _ = _extent(_joints(motion), _as_scene(scene), view)
    return frame_points(points, view, aspect=size[0] / size[1])


def _follow_camera(pelvis: np.ndarray, height: float, view: str, aspect: float) -> Camera:
    r = FOLLOW_HALF_WIDTH
    box = np.array([[pelvis[0] - r, pelvis[1] - r, 0.0], [pelvis[0] + r, pelvis[1] + r, height]])
    return Camera.framing(box, view, aspect=aspect)


def _fit_caption(image: np.ndarray, texts: Sequence[str]) -> np.ndarray:
    """The caption with the first of `texts` (longest first) that fits the image's width."""
    style = legend._Style.for_height(image.shape[0])
    room = image.shape[1] - 4 * style.pad
    text = next((t for t in texts if style.font.getlength(t) <= room), texts[-1])
    return legend.draw_caption(image, text)


def frame_caption(motion: Motion, frame: int) -> str:
    """'frame i  |  t s  |  action' (the action only where the motion has labels)."""
    text = f"frame {frame}  |  {frame / motion.fps:.2f} s"
    if motion.actions is not None and len(motion.actions) > frame and str(motion.actions[frame]):
        text += f"  |  {motion.actions[frame]}"
    return text


def _path_points(joints: np.ndarray) -> np.ndarray:
    pts = joints[:, 0].astype(np.float64).copy()
    pts[:, 2] = 0.015
    return pts


def _path_length(joints: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(joints[:, 0, :2], axis=0), axis=1).sum()) if len(joints) > 1 else 0.0


class _Stage:
    """The static part of a motion picture (scene or floor, pelvis path) plus its camera, in one GL context."""

    def __init__(self, motion: Motion, scene: Scene | None, size: tuple[int, int], view: str,
                 show_path: bool) -> None:
        if view not in VIEWS:
            raise UserError(f"view {view!r} is not one of {', '.join(VIEWS)}.")
        self.motion, self.size, self.view = motion, size, view
        self.joints = _joints(motion)
        points, ground = _extent(self.joints, scene, view)
        self.cut = CUT_HEIGHT if scene is not None and view != "side" else float("inf")
        self.ctx = create_offscreen_context()
        self.items: list = []
        try:
            if scene is not None:
                self.items.append(scene_mesh(self.ctx, scene))
            else:
                floor = trimesh.creation.box(bounds=ground)
                self.items.append(MeshRenderable(self.ctx, floor.vertices, floor.faces, np.array(FLOOR_COLOR),
                                                 flat=True))
                cells = np.round((ground[1, :2] - ground[0, :2]) / GRID_CELL).astype(int)
                clear = np.zeros((cells[1], cells[0], 4), np.uint8)
                self.items.append(GridOverlay(self.ctx, ground[0, :2], GRID_CELL, clear, z=0.002, border_px=1.0,
                                              border_color=(0.35, 0.35, 0.35, 0.35)))
            if show_path and len(motion) > 1 and _path_length(self.joints) > 0.05:
                self.items.append(LineRenderable(self.ctx, _path_points(self.joints),
                                                 np.array(PATH_COLOR + (0.8,)), width=0.04))
            self.camera = frame_points(points, view, aspect=size[0] / size[1])
            self.height = float(points[:, 2].max())
        except Exception:
            self.release()
            raise

    def camera_for(self, frame: int, follow: bool) -> Camera:
        if not follow:
            return self.camera
        return _follow_camera(self.joints[frame, 0], self.height, self.view, self.size[0] / self.size[1])

    def draw(self, extra: list, camera: Camera) -> np.ndarray:
        w, h = self.size
        return render(self.items + extra, camera, w, h, cut_height=self.cut, ctx=self.ctx)

    def release(self) -> None:
        for r in self.items:
            r.release()
        self.items = []
        self.ctx.release()


def _iter_frames(motion: Motion, scene: Scene | None, frames: np.ndarray, size: tuple[int, int], view: str,
                 follow: bool, captions: bool, show_path: bool) -> Iterator[np.ndarray]:
    stage = _Stage(motion, scene, size, view, show_path)
    mesh = None
    try:
        for sel, verts, faces in _posed_chunks(motion, frames):
            for frame, v in zip(sel, verts):
                if mesh is None:
                    mesh = body_mesh(stage.ctx, v, faces)
                else:
                    mesh.update(vertices=v)
                image = stage.draw([mesh], stage.camera_for(int(frame), follow))
                if captions:
                    text = frame_caption(motion, int(frame))
                    image = _fit_caption(image, [text, text.replace("frame ", "").replace("  |  ", " | ")])
                yield image
    finally:
        if mesh is not None:
            mesh.release()
        stage.release()


def motion_frames(motion: Motion, scene: Scene | str | None = None, frames=None,
                  size: tuple[int, int] = (480, 360), view: str = "three_quarter", follow: bool = False,
                  captions: bool = False, show_path: bool = False) -> list[np.ndarray]:
    """The Anny body at each selected frame (all by default), (h, w, 3) uint8 each.

    In `scene` (walls cut at 1.2 m) or on a gridded floor patch (0.5 m cells). The camera is fixed and
    frames the whole motion unless `follow`, which keeps a 2.6 m square around the pelvis in view.
    `captions` burns frame / time / action into each; `show_path` draws the pelvis path on the floor.
    """
    idx = _frame_indices(motion, frames)
    return list(_iter_frames(motion, _as_scene(scene), idx, tuple(size), view, follow, captions, show_path))


# --- contact sheet and trail ---------------------------------------------------------------------


def sheet_frames(motion: Motion, count: int) -> np.ndarray:
    """`count` evenly spaced frame indices from the first to the last (fewer if the motion is shorter)."""
    n = len(motion)
    if n <= count:
        return np.arange(n)
    return np.round(np.linspace(0, n - 1, count)).astype(np.int64)


def contact_sheet(motion: Motion, scene: Scene | str | None = None, columns: int = 6, rows: int = 2,
                  size_each: tuple[int, int] = (320, 240), view: str = "three_quarter",
                  show_path: bool = True) -> np.ndarray:
    """Evenly spaced frames tiled row by row, each captioned "frame i | t s | action"; shape (rows*h, columns*w, 3).

    Every tile uses the same camera, so the body's place in the tile is its place in the room; the
    faint blue line is the pelvis path of the whole motion. Tiles past the motion's end stay blank.
    """
    if columns < 1 or rows < 1:
        raise UserError(f"a contact sheet needs at least one row and column, got {rows} x {columns}.")
    w, h = size_each
    idx = sheet_frames(motion, columns * rows)
    tiles = motion_frames(motion, scene, idx, (w, h), view, captions=True, show_path=show_path)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = tile
    for c in range(1, columns):  # thin separators, drawn over the tiles so the shape stays exact
        sheet[:, c * w - 1] = TILE_EDGE
    for r in range(1, rows):
        sheet[r * h - 1, :] = TILE_EDGE
    return sheet


def trail_frames(motion: Motion, every: int, max_bodies: int) -> tuple[np.ndarray, int]:
    """Every `every`-th frame plus the last, thinned to at most `max_bodies`; returns (frames, stride used)."""
    n = len(motion)
    every = max(1, int(every))
    if max_bodies >= 2 and math.ceil((n - 1) / every) + 1 > max_bodies:
        every = math.ceil((n - 1) / (max_bodies - 1))
    idx = list(range(0, n, every))
    if idx[-1] != n - 1:
        if n - 1 - idx[-1] < every / 2 and len(idx) > 1:
            idx[-1] = n - 1  # the final pose matters more than an even step
        else:
            idx.append(n - 1)
    return np.asarray(idx, np.int64), every


def trail_alphas(count: int, oldest: float = 0.18) -> np.ndarray:
    """Opacity per ghost, oldest first: rising to 1.0 (solid) for the newest."""
    if count == 1:
        return np.ones(1)
    return oldest + (1.0 - oldest) * (np.arange(count) / (count - 1)) ** 1.3


def trail_picture(motion: Motion, scene: Scene | str | None = None, every: int = 10,
                  size: tuple[int, int] = (960, 720), view: str = "three_quarter", max_bodies: int = 16,
                  show_path: bool = True) -> np.ndarray:
    """Bodies at every `every`-th frame in one image, older = more transparent, the last one solid.

    With the pelvis path on the floor this is the single picture that shows where a motion goes.
    """
    scene = _as_scene(scene)
    idx, every = trail_frames(motion, every, max_bodies)
    alphas = trail_alphas(len(idx))
    stage = _Stage(motion, scene, tuple(size), view, show_path)
    ghosts: list[MeshRenderable] = []
    try:
        for _, verts, faces in _posed_chunks(motion, idx):
            for v in verts:
                a = alphas[len(ghosts)]
                ghosts.append(MeshRenderable(stage.ctx, v, faces, np.array(BODY_COLOR + (a,), np.float32)))
        image = stage.draw(ghosts, stage.camera)
    finally:
        for g in ghosts:
            g.release()
        stage.release()
    poses = f"{len(idx)} poses, every {every} frames ({every / motion.fps:.2f} s), older = fainter"
    whole = f"{poses}  |  {motion.duration:.1f} s, pelvis path {_path_length(stage.joints):.1f} m"
    texts = [whole, poses, f"{len(idx)} poses, older = fainter"]
    if motion.actions is not None and len(motion.actions):
        texts.insert(0, f"{whole}  |  " + ", ".join(_runs(motion.actions)))
    return _fit_caption(image, texts)


def _runs(actions: np.ndarray, most: int = 6) -> list[str]:
    """Consecutive action labels without repeats (walk, walk, sit -> walk, sit), at most `most` of them."""
    out: list[str] = []
    for a in (str(x) for x in actions):
        if a and (not out or out[-1] != a):
            out.append(a)
    return out if len(out) <= most else out[:most - 1] + [f"... ({len(out)} segments)"]


# --- animations ----------------------------------------------------------------------------------


def animation_frames(motion: Motion, fps: float | None = None, max_frames: int = MAX_ANIMATION_FRAMES
                     ) -> tuple[np.ndarray, float]:
    """Source frame per output frame and the playback rate, so the animation plays in real time.

    At `fps` (default: the motion's own) the output samples the motion every 1/fps seconds; past
    `max_frames` frames the rate drops so that exactly `max_frames` span the whole motion.
    """
    fps = float(fps or motion.fps)
    if not fps > 0:
        raise UserError(f"the animation frame rate must be positive, got {fps}.")
    n = len(motion)
    count = max(1, math.floor((n - 1) * fps / motion.fps + 1e-6) + 1)
    if count > max_frames:
        count = max_frames
        fps = motion.fps * (max_frames - 1) / max(n - 1, 1)
    idx = np.round(np.arange(count) * motion.fps / fps).astype(np.int64)
    return np.minimum(idx, n - 1), fps


def _temp_name(target: Path) -> Path:
    # The same pattern as core.fileio.write_atomically, keeping the suffix so ffmpeg knows the container.
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{target.suffix}")


def _write_gif(frames: Iterator[np.ndarray], path: Path, fps: float) -> int:
    import imageio.v3 as iio

    images = list(frames)
    # Pillow merges a frame identical to the one before; the burnt-in frame caption keeps each one distinct.
    # GIF delays are whole 1/100 s, so 30 fps plays at 1/0.03 s (Pillow truncates 33 ms to 30).
    data = iio.imwrite("<bytes>", images, extension=".gif", plugin="pillow", duration=round(1000.0 / fps), loop=0)
    write_atomically({path: data})
    return len(images)


@functools.cache  # the studio's Export dialog asks every frame
def ffmpeg_available() -> bool:
    try:
        import imageio_ffmpeg

        return Path(imageio_ffmpeg.get_ffmpeg_exe()).exists()
    except (ImportError, RuntimeError):
        return False


def _write_mp4(frames: Iterator[np.ndarray], path: Path, fps: float, size: tuple[int, int]) -> int:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise UserError("writing .mp4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
                        "or ask for a .gif.") from None
    temp = _temp_name(path)
    count = 0
    try:
        writer = imageio_ffmpeg.write_frames(
            str(temp), size, pix_fmt_in="rgb24", pix_fmt_out="yuv420p", fps=fps, codec="libx264",
            quality=None, bitrate=None, macro_block_size=1, ffmpeg_log_level="error",
            # bitexact + no metadata: the same motion gives the same bytes (no encoder/version strings)
            output_params=["-crf", "20", "-preset", "medium", "-map_metadata", "-1", "-fflags", "+bitexact",
                           "-flags:v", "+bitexact", "-movflags", "+faststart", "-f", "mp4"])
        writer.send(None)
        try:
            for image in frames:
                writer.send(np.ascontiguousarray(image))
                count += 1
        finally:
            writer.close()
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)
    return count


def save_animation(motion: Motion, path: str | Path, scene: Scene | str | None = None,
                   size: tuple[int, int] = (480, 360), fps: float | None = None, view: str = "three_quarter",
                   follow: bool = False, max_frames: int = MAX_ANIMATION_FRAMES) -> SavedMotionPicture:
    """A looping GIF or an H.264 (yuv420p) MP4 of the motion, written atomically and deterministically.

    Plays in real time at `fps` (default the motion's rate; GIFs at most 50). Motions longer than
    `max_frames` output frames are subsampled, which the returned note says.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise UserError(f"an animation must be a .gif or .mp4 file, not {path.name!r}.")
    if suffix == ".mp4" and not ffmpeg_available():
        raise UserError("writing .mp4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
                        "or ask for a .gif.")
    w, h = (int(s) for s in size)
    if suffix == ".mp4":
        w, h = w + w % 2, h + h % 2  # yuv420p halves the chroma planes: both sides must be even
    wanted = float(fps or motion.fps)
    if suffix == ".gif":
        wanted = min(wanted, GIF_MAX_FPS)
    idx, rate = animation_frames(motion, wanted, max_frames)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = _iter_frames(motion, _as_scene(scene), idx, (w, h), view, follow, captions=True, show_path=True)
    with closing(frames):  # a failed write still releases the GL context at once
        if suffix == ".gif":
            count = _write_gif(frames, path, rate)
        else:
            count = _write_mp4(frames, path, rate, (w, h))
    subsampled = count < len(motion)
    note = f"wrote {path} ({suffix[1:].upper()}, {count} frames at {rate:.3g} fps, {w}x{h}"
    if count < len(motion):
        why = f"capped at {max_frames} frames" if rate < wanted - 1e-6 else f"{rate:.3g} fps from {motion.fps:.3g}"
        note += f"; subsampled from {len(motion)} frames, {why}"
    note += ")."
    return SavedMotionPicture(path, suffix[1:], count, rate, len(motion), subsampled, note)


# --- one entry point by file name ---------------------------------------------------------------


def check_motion_picture_path(path: str | Path, kind: str = "sheet") -> Path:
    """Fail before any work is done when the output name or kind is not one we can write."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise UserError(f"--out {path} must end in .png (contact sheet or trail), .gif or .mp4 (animation).")
    if kind not in KINDS:
        raise UserError(f"picture kind {kind!r} is not one of {', '.join(KINDS)}.")
    return path


def save_motion_picture(motion: Motion, out_path: str | Path, scene: Scene | str | None = None,
                        kind: str = "sheet", size: tuple[int, int] | None = None, view: str = "three_quarter",
                        **options) -> SavedMotionPicture:
    """By suffix: .png -> contact sheet (`kind="sheet"`) or ghost trail (`kind="trail"`); .gif/.mp4 -> animation.

    `size` is the tile size of a sheet, the image size of a trail, the frame size of an animation;
    `options` go to `contact_sheet`, `trail_picture` or `save_animation`.
    """
    from app.render.png import save_png

    path = check_motion_picture_path(out_path, kind)
    scene = _as_scene(scene)
    if path.suffix.lower() != ".png":
        return save_animation(motion, path, scene, size=size or (480, 360), view=view, **options)
    if kind == "trail":
        image = trail_picture(motion, scene, size=size or (960, 720), view=view, **options)
        count = len(trail_frames(motion, options.get("every", 10), options.get("max_bodies", 16))[0])
        what = f"a ghost trail of {count} poses"
    else:
        image = contact_sheet(motion, scene, size_each=size or (320, 240), view=view, **options)
        count = len(sheet_frames(motion, options.get("columns", 6) * options.get("rows", 2)))
        what = f"a contact sheet of {count} frames"
    save_png(image, path)
    h, w = image.shape[:2]
    note = f"wrote {path} ({what}, {w}x{h})."
    return SavedMotionPicture(path, kind, count, None, len(motion), count < len(motion), note)

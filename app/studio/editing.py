"""The viewport's editing tools: drag an anchor over the floor, paint forbidden regions on the floor grid.

Picking needs no GPU read-back: a pixel's ray is cut with the floor plane z = 0, and an anchor is hit
when the pixel lies within a few pixels of its projected body. A press that moves less than
CLICK_PX is a click (it selects the anchor) rather than a drag. While dragging, the anchor's ghost
follows the mouse, tinted by `Pipeline.anchor_fit` (about 1 ms, probed at most every FIT_INTERVAL so
the UI keeps its frame rate); the release commits one `AnchorEdit`, a paint stroke one set of
`Constraint`s, each a single undo step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from imgui_bundle import imgui

from app.render.camera import Camera
from app.studio.history import with_anchor_edit, with_constraints
from app.studio.state import StudioState
from core.planning.constraints import MODES, Constraint, union
from core.scene.grid import FloorGrid

PICK_PX = 8.0  # a press this close to a projected body vertex grabs that anchor
CLICK_PX = 3.0  # DESIGN: the click-versus-drag threshold
FIT_INTERVAL = 0.05  # s between live validity probes while dragging
YAW_PER_PX = 0.01  # rad per pixel of horizontal mouse motion with shift held
VALID_RGBA = (0.2, 0.78, 0.3, 0.6)
INVALID_RGBA = (0.9, 0.2, 0.2, 0.6)
UNKNOWN_RGBA = (0.6, 0.6, 0.6, 0.5)  # before the first probe answered
MASK_RGBA = {"avoid": (255, 140, 0, 140), "block": (140, 0, 60, 170)}
DRAG_HINT = "drag an anchor body to move it; shift+drag turns it; release to re-plan (Ctrl+Z undoes)"


def floor_point(cam: Camera, px: float, py: float, w: int, h: int, z: float = 0.0) -> np.ndarray | None:
    """World x, y where the ray through pixel (px, py) of a w x h view meets the plane `z` (None: it does not)."""
    inv = np.linalg.inv(cam.projection_matrix(w / h).astype(float) @ cam.view_matrix().astype(float))
    ndc = np.array([2 * px / w - 1, 1 - 2 * py / h])
    near, far = (inv @ np.array([*ndc, z, 1.0]) for z in (-1.0, 1.0))
    near, far = near[:3] / near[3], far[:3] / far[3]
    d = far - near
    if abs(d[2]) < 1e-9:
        return None
    t = (z - near[2]) / d[2]
    return None if t < 0 else (near + t * d)[:2]


def pick_anchor(cam: Camera, px: float, py: float, w: int, h: int,
                bodies: dict[int, np.ndarray]) -> int | None:
    """The anchor whose projected body (index -> (V, 3) world vertices) is nearest the pixel, within PICK_PX."""
    best, best_d = None, PICK_PX
    for i, verts in bodies.items():
        d = float(np.min(np.hypot(*(cam.project(verts, w, h) - (px, py)).T)))
        if d <= best_d:
            best, best_d = i, d
    return best


def brush(mask: np.ndarray, grid: FloorGrid, a: np.ndarray, b: np.ndarray, radius: float, value: bool) -> None:
    """Set every cell whose centre lies within `radius` of the segment a-b (one mouse move of a stroke)."""
    c = grid.centers()
    ab = b - a
    t = np.clip(((c - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    near = np.linalg.norm(c - (a + t[..., None] * ab), axis=-1) <= radius
    mask[near] = value


def masks_of(constraints: tuple[Constraint, ...], shape: tuple[int, int]) -> dict[str, np.ndarray]:
    return {m: union(shape, constraints, m) for m in MODES}


def constraints_of(masks: dict[str, np.ndarray]) -> tuple[Constraint, ...]:
    """One constraint per mode that has cells (the inverse of masks_of)."""
    return tuple(Constraint(m.copy(), mode) for mode, m in masks.items() if m.any())


@dataclass
class AnchorDrag:
    index: int
    start_xy: np.ndarray
    start_yaw: float
    skin: np.ndarray  # (22, 4, 4) the anchor body's skinning matrices where the drag began
    offset: np.ndarray  # anchor xy minus the floor point grabbed, so the body does not jump to the mouse
    xy: np.ndarray
    yaw: float
    moved_px: float = 0.0
    fit: float | None = None  # the score at `probed` (NaN: the pose does not fit there)
    probed: tuple[float, float, float] | None = None
    last_probe: float = -math.inf

    def ghost_skin(self) -> np.ndarray:
        """The dragged body's skinning matrices: the start pose turned about its start spot and moved to `xy`."""
        c, s = math.cos(self.yaw - self.start_yaw), math.sin(self.yaw - self.start_yaw)
        move = np.eye(4)
        move[:2, :2] = [[c, -s], [s, c]]
        move[:2, 3] = self.xy - move[:2, :2] @ self.start_xy
        return (move @ self.skin).astype(np.float32)

    def ghost_rgba(self) -> tuple[float, float, float, float]:
        if self.fit is None:
            return UNKNOWN_RGBA
        return VALID_RGBA if math.isfinite(self.fit) else INVALID_RGBA


@dataclass
class PaintTool:
    active: bool = False
    radius: float = 0.25  # m
    erase: bool = False
    mode: str = "avoid"
    masks: dict[str, np.ndarray] | None = None  # the stroke in progress; None between strokes
    last: np.ndarray | None = None  # the stroke's previous floor point
    revision: int = 0  # +1 per change of `masks`, so the viewport re-uploads only then


@dataclass
class Editor:
    """The viewport's left-button tool: a drag, a paint stroke, or (returning False) the camera's orbit."""

    paint: PaintTool = field(default_factory=PaintTool)
    drag: AnchorDrag | None = None

    def editable(self, state: StudioState) -> bool:
        # Edits index anchors of the run on screen, so they must be the committed request's anchors.
        c, r = state.committed, state.run
        return c is not None and r is not None and c.actions == r.request.actions

    def press(self, state: StudioState, cam: Camera, px: float, py: float, w: int, h: int) -> bool:
        if not self.editable(state):
            return False
        hit = floor_point(cam, px, py, w, h)
        if self.paint.active:
            if hit is None:
                return False
            p = self.paint
            p.masks = masks_of(state.committed.constraints, state.worker.pipeline.planning.grid.shape)
            p.last = hit
            self._stroke(state, hit)
            return True
        run = state.run
        bodies = {i: v for i, v in enumerate(run.anchor_vertices) if ("anchor", i) not in state.hidden}
        i = pick_anchor(cam, px, py, w, h, bodies) if state.show_anchors else None
        if i is None:
            return False
        c = run.result.chosen_anchors[i].choice
        xy = np.asarray(c.xy, float)
        grab = xy if hit is None else hit
        self.drag = AnchorDrag(i, xy, float(c.yaw), run.anchor_skins[i], xy - grab, xy.copy(), float(c.yaw))
        return True

    def move(self, state: StudioState, cam: Camera, px: float, py: float, w: int, h: int,
             dx: float, dy: float, turning: bool) -> None:
        hit = floor_point(cam, px, py, w, h)
        if self.paint.masks is not None:
            if hit is not None:
                self._stroke(state, hit)
            return
        d = self.drag
        if d is None:
            return
        d.moved_px += math.hypot(dx, dy)
        if turning:
            d.yaw = (d.yaw + dx * YAW_PER_PX) % (2 * math.pi)
        elif hit is not None:
            d.xy = hit + d.offset
        self._probe(state, d)

    def _probe(self, state: StudioState, d: AnchorDrag) -> None:
        pose = (float(d.xy[0]), float(d.xy[1]), d.yaw)
        now = time.perf_counter()
        if pose == d.probed or now - d.last_probe < FIT_INTERVAL:
            return
        anchor = state.run.result.chosen_anchors[d.index]
        d.fit = state.worker.pipeline.anchor_fit(anchor, pose[:2], pose[2])
        d.probed, d.last_probe = pose, now

    def _stroke(self, state: StudioState, hit: np.ndarray) -> None:
        p = self.paint
        grid = state.worker.pipeline.planning.grid
        for mode in ([p.mode] if not p.erase else MODES):  # the eraser clears both kinds of paint
            brush(p.masks[mode], grid, p.last, hit, p.radius, not p.erase)
        p.last = hit
        p.revision += 1

    def release(self, state: StudioState) -> None:
        """Commit what the press began (a drag shorter than CLICK_PX selects the anchor instead)."""
        if self.paint.masks is not None:
            p = self.paint
            constraints = constraints_of(p.masks)
            cells = {mode: int(m.sum()) for mode, m in p.masks.items()}
            p.masks, p.last = None, None
            p.revision += 1
            state.commit(with_constraints(state.committed, constraints),
                         f"painted: {cells['avoid']} avoid and {cells['block']} block cells; re-planning paths")
            return
        d, self.drag = self.drag, None
        if d is None:
            return
        if d.moved_px < CLICK_PX:
            state.selected = ("anchor", d.index)
            return
        if d.fit is None or d.probed != (float(d.xy[0]), float(d.xy[1]), d.yaw):
            d.last_probe = -math.inf
            self._probe(state, d)  # the release spot's verdict goes in the log line
        verdict = "fits" if math.isfinite(d.fit) else "does not fit (shown red)"
        state.commit(with_anchor_edit(state.committed, d.index, d.xy, d.yaw),
                     f"moved anchor {d.index + 1} to ({d.xy[0]:.2f}, {d.xy[1]:.2f}) m, yaw "
                     f"{math.degrees(d.yaw) % 360:.0f} deg: it {verdict}; re-planning paths and motion")

    def toolbar(self, state: StudioState) -> None:
        """The paint tool's controls on the Viewport's toolbar (a second row)."""
        p = self.paint
        _, p.active = imgui.checkbox("paint", p.active)
        _tip("paint forbidden regions on the floor with the left button (off: left drag orbits, or moves an anchor)")
        imgui.begin_disabled(not p.active)
        imgui.same_line()
        imgui.set_next_item_width(imgui.get_font_size() * 7)
        _, p.radius = imgui.slider_float("##radius", p.radius, 0.05, 1.0, "brush %.2f m")
        _tip("brush radius in metres")
        for label, erase in (("brush", False), ("eraser", True)):
            imgui.same_line()
            if imgui.radio_button(label, p.erase == erase):
                p.erase = erase
        _tip("the eraser clears both kinds of paint")
        for mode in MODES:
            imgui.same_line()
            if imgui.radio_button(mode, p.mode == mode):
                p.mode = mode
            _tip("block: no path enters these cells" if mode == "block"
                 else "avoid: paths go round these cells when they reasonably can")
        imgui.end_disabled()
        imgui.same_line()
        has_masks = state.committed is not None and bool(state.committed.constraints)
        imgui.begin_disabled(not has_masks)
        if imgui.small_button("clear masks"):
            state.commit(with_constraints(state.committed, ()), "cleared the painted masks; re-planning paths")
        imgui.end_disabled()
        _tip("remove every painted region (one undo step)")
        if self.drag is not None:
            imgui.same_line()
            imgui.text_disabled("shift+drag turns the anchor")


def _tip(text: str) -> None:
    if imgui.is_item_hovered():
        imgui.set_tooltip(text)

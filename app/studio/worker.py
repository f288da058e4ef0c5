"""The one thread that runs `core.pipeline` for the studio, so the UI thread never waits on the method.

The UI submits jobs and polls for what came back once per frame. A new run supersedes the pending
one and cancels the one in progress (through the pipeline's cancel Event), so dragging a seed slider
never queues a backlog. Everything the viewport needs that costs more than a frame (posing every
motion frame's skinning matrices, the anchors' and ghosts' poses, a heatmap) is computed here too. Every
body on screen is skinned on the GPU (app.render.renderables.SkinnedBody): a delivery is matrices, not
meshes, so its arrival uploads next to nothing and the animated body changes 22 matrices per frame.
"""

from __future__ import annotations

import os
import threading
import traceback
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch

from core.body.model import Phenotype
from core.errors import UserError
from core.data.static_poses import canonical_pose
from core.export.skin import SkinBinding, anny_skin_binding, linear_blend_skinning, placed_skin, skinning_matrices
from core.pipeline import Cancelled, Pipeline, Progress, Request, Result
from core.scene.grid import FloorGrid
from core.scene.scene import Scene

GHOSTS_PER_ANCHOR = 5
GHOST_MIN_DISTANCE = 0.25  # m: a candidate this close to the chosen anchor would hide inside it
# Translucent ghosts use Anny's coarse mesh (1.2k vertices, 11x fewer triangles than the display mesh):
# they look the same at a ghost's alpha and size, and each costs llvmpipe two passes.
GHOST_TOPOLOGY = "scoring"
MatrixStack = np.ndarray  # (22, 4, 4) float32 skinning matrices of one body (see core.export.skin)
HEATMAP_POSES = 8  # as `scenemotion render --show heatmap`: best over a few poses shows every usable seat
MARKS_KEPT = 8  # as many motions as the pipeline's cache keeps per stage
WORKER_NICENESS = 10  # the pipeline thread's nice value above the UI's


@dataclass(frozen=True)
class Ghost:
    anchor: int
    action: str
    skin: MatrixStack  # posed and placed, for the GHOST_TOPOLOGY binding


@dataclass(frozen=True)
class FrameMarks:
    """Per motion frame, what the Timeline marks: each foot planted, the scene fit's misses, and the
    motion-quality report's pops, spins and teleports."""

    contact: np.ndarray  # (T, 2) left, right foot planted (on the ground and not sliding)
    inside: np.ndarray  # (T,) colliding or sunk beyond core.metrics.scene_fit's bounds
    floating: np.ndarray  # (T,) floating beyond them, or held up by nothing (the motion-quality report's)
    jolts: np.ndarray  # (T,) a pop, spin or teleport (core.metrics.motion_quality's bounds)

    @property
    def rows(self) -> dict[str, np.ndarray]:
        """(T,) flags per Timeline row."""
        return {"left foot": self.contact[:, 0], "right foot": self.contact[:, 1], "inside": self.inside,
                "floating": self.floating, "pop or spin": self.jolts}

    @cached_property
    def spans(self) -> dict[str, list[tuple[int, int]]]:
        """[start, stop) runs of each row, so the Timeline draws a few rectangles, not one per frame."""
        from core.runs import true_runs

        return {k: true_runs(v) for k, v in self.rows.items()}


def _frame_marks(result: Result, support) -> FrameMarks:
    from core.metrics.motion_quality import motion_quality
    from core.metrics.scene_fit import scene_fit

    fit = scene_fit(result.motion, support, step=1)
    q = motion_quality(result.motion, support)
    return FrameMarks(q.planted, fit.inside, fit.floating | q.floats, q.pops | q.spins | q.teleports)


@dataclass(frozen=True)
class RunDelivery:
    """A finished run with everything the viewport draws from it, ready to upload."""

    request: Request
    result: Result
    anchor_vertices: list[np.ndarray]  # per chosen anchor, (V, 3) its skinned display mesh, world (picking)
    anchor_skins: list[MatrixStack]  # per chosen anchor, posed and placed, for `binding`
    ghosts: list[Ghost]  # the other alternatives and runner-up candidates
    skin: np.ndarray  # (T, 22, 4, 4) float32 skinning matrices of every motion frame
    binding: SkinBinding  # the display mesh in its bind pose, with its joints and weights
    ghost_binding: SkinBinding  # the GHOST_TOPOLOGY mesh's
    marks: FrameMarks


@dataclass(frozen=True)
class HeatmapDelivery:
    action: str
    seed: int
    values: np.ndarray  # (rows, cols) placement score per floor cell, NaN where nothing fits
    grid: FloorGrid


@dataclass(frozen=True)
class Failure:
    what: str
    message: str


def _skin_frames(result: Result) -> tuple[np.ndarray, SkinBinding]:
    """Every frame's skinning matrices: forward kinematics only, milliseconds for a whole motion."""
    from core.body.anny_body import anny_body

    motion = result.motion
    binding, pose = anny_skin_binding(motion.phenotype), motion.pose()
    skeleton = anny_body().skeleton(motion.phenotype)
    skin = skinning_matrices(binding, pose.trans.numpy(), pose.rotations.numpy(), skeleton)
    return skin.astype(np.float32), binding


def _placed_skin(binding: SkinBinding, body, xy, yaw: float, z: float) -> MatrixStack:
    """The skinning matrices of an anchor body (core.anchors.placement.PosedBody) placed at xy, yaw, z."""
    from core.body.anny_body import anny_body

    pose = canonical_pose(body.pose)
    skeleton = anny_body().skeleton(body.phenotype)
    skin = skinning_matrices(binding, pose.trans.numpy(), pose.rotations.numpy(), skeleton)[0]
    return placed_skin(skin, xy, yaw, z).astype(np.float32)


def _ghosts(request: Request, result: Result, binding: SkinBinding) -> list[Ghost]:
    out = []
    for i, (alternatives, chosen) in enumerate(zip(result.anchors, result.chosen_anchors)):
        k = request.anchors.chosen(i)
        spots = [(a.body, a.choice) for j, a in enumerate(alternatives) if j != k]
        spots += [(chosen.body, c) for c in chosen.candidates]
        kept: list[np.ndarray] = [np.asarray(chosen.choice.xy, float)]
        for body, c in spots:
            xy = np.asarray(c.xy, float)
            if len(kept) > GHOSTS_PER_ANCHOR or min(np.linalg.norm(xy - p) for p in kept) < GHOST_MIN_DISTANCE:
                continue
            kept.append(xy)
            out.append(Ghost(i, c.action, _placed_skin(binding, body, c.xy, c.yaw, c.z)))
    return out


def _lower_priority() -> None:
    """Make the calling thread yield the CPU to the UI thread and llvmpipe's rasteriser threads: on Linux a
    thread has its own nice value, so only the pipeline runs at lower priority. Elsewhere a no-op."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), WORKER_NICENESS)
    except (AttributeError, OSError):  # no per-thread priorities here, or not allowed: the studio still works
        pass


class Worker:
    """Runs pipeline jobs on a daemon thread; `poll()` hands back deliveries and failures, oldest first."""

    def __init__(self, scene: Scene) -> None:
        self.pipeline = Pipeline(scene, progress=self._on_progress)
        self.progress: Progress | None = None  # latest report of the job in progress (read by the UI)
        self._cancel = threading.Event()
        self._wake = threading.Condition()
        self._run: Request | None = None
        self._heatmap: tuple[str, int, Phenotype] | None = None
        self._active = False
        self._out: list[RunDelivery | HeatmapDelivery | Failure] = []
        self._stop = False
        # Marks of recent motions by their segments (kept alive here, so their ids stay theirs): an undo or a
        # choice the pipeline's cache answers does not score every frame again.
        self._marks: dict[tuple[int, ...], tuple[list, FrameMarks]] = {}
        self._thread = threading.Thread(target=self._loop, name="scenemotion-pipeline", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        with self._wake:
            return self._active or self._run is not None or self._heatmap is not None

    def submit_run(self, request: Request) -> None:
        with self._wake:
            self._run = request
            self._cancel.set()  # the run in progress (if any) is now stale
            self._wake.notify()

    def submit_heatmap(self, action: str, seed: int, body: Phenotype = Phenotype()) -> None:
        with self._wake:
            self._heatmap = (action, seed, body)
            self._wake.notify()

    def cancel(self) -> None:
        """Stop the run in progress at its next check and drop the queued jobs; what is on screen stays."""
        with self._wake:
            self._run = self._heatmap = None
            self._cancel.set()

    def poll(self) -> list[RunDelivery | HeatmapDelivery | Failure]:
        with self._wake:
            out, self._out = self._out, []
        return out

    def close(self) -> None:
        with self._wake:
            self._stop = True
            self._cancel.set()
            self._wake.notify()
        self._thread.join(timeout=5.0)

    def _on_progress(self, p: Progress) -> None:
        self.progress = p

    def _loop(self) -> None:
        torch.set_num_threads(1)  # the UI thread and llvmpipe need the other core
        _lower_priority()
        while True:
            with self._wake:
                while not self._stop and self._run is None and self._heatmap is None:
                    self._active = False
                    self._wake.wait()
                if self._stop:
                    return
                # Taking a job and clearing the cancel flag is atomic with submit_run, so a newer
                # request can only ever cancel an older one.
                self._active = True
                self._cancel.clear()
                if self._run is not None:
                    job, args, self._run = "run", (self._run,), None
                else:
                    job, args, self._heatmap = "heatmap", self._heatmap, None
            try:
                got = self._do_run(*args) if job == "run" else self._do_heatmap(*args)
            except Cancelled:
                got = None
            except UserError as e:
                got = Failure(job, str(e))
            except Exception:  # a bug in a stage: report it, keep the thread (and the UI) alive
                got = Failure(job, traceback.format_exc(limit=4))
            with self._wake:
                if got is not None:
                    self._out.append(got)
                self.progress = None

    def _do_run(self, request: Request) -> RunDelivery | None:
        result = self.pipeline.run(request, self._cancel)
        if self._cancel.is_set():
            return None
        self.progress = Progress("skinning", 0, 1, f"{len(result.motion)} frames")
        skin, binding = _skin_frames(result)
        anchor_skins = [_placed_skin(binding, a.body, a.choice.xy, a.choice.yaw, a.choice.z)
                        for a in result.chosen_anchors]
        # Picking tests the body as drawn: the skinned mesh, not a second posing of it in Anny.
        anchors = [linear_blend_skinning(binding, s.astype(np.float64)) for s in anchor_skins]
        ghost_binding = anny_skin_binding(request.body, topology=GHOST_TOPOLOGY)
        self.progress = Progress("scene fit", 0, 1, "every frame against the scene")
        marks = self._marks_of(request, result)
        return RunDelivery(request, result, anchors, anchor_skins, _ghosts(request, result, ghost_binding), skin,
                           binding, ghost_binding, marks)

    def _marks_of(self, request: Request, result: Result) -> FrameMarks:
        parts = [alts[request.motion.chosen(i)] for i, alts in enumerate(result.segments)]
        key = tuple(map(id, parts))
        if not parts or key not in self._marks:
            if len(self._marks) >= MARKS_KEPT:
                self._marks.pop(next(iter(self._marks)))
            self._marks[key] = (parts, _frame_marks(result, self.pipeline.motion_scene.support))
        return self._marks[key][1]

    def _do_heatmap(self, action: str, seed: int, body: Phenotype) -> HeatmapDelivery:
        from core.anchors.stage import validity_heatmap

        self.progress = Progress("heatmap", 0, 1, action)
        p = self.pipeline
        values = validity_heatmap(p.placement, action, p.models.pose, seed, HEATMAP_POSES, phenotype=body)
        return HeatmapDelivery(action, seed, values, p.placement.grid)

"""What the studio shows and asks for, in one object the panels edit and the viewport reads.

The UI thread owns it. Results arrive from the worker through `poll()`; until then the previous
ones stay on screen. `generation` counts arrived runs so the viewport knows when to re-upload.
Every edit commits a new immutable request to `history` (app.studio.history), which undo walks back.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np

from app.studio.history import History, revised
from app.studio.worker import Failure, HeatmapDelivery, RunDelivery, Worker
from core.anchors.stage import parse_actions
from core.body.model import Phenotype
from core.data.motion import FPS
from core.errors import UserError
from core.pipeline import STAGES, Request, StageSettings
from core.scene.scene import Scene

MAX_SAMPLES = 8
LOG_LINES = 500
FRAME_HISTORY = 1024  # UI frames kept by FrameClock (~17 s at 60 FPS)


@dataclass(frozen=True)
class Frame:
    """One UI frame: when it started (perf_counter s), how long it took in wall time and whether the worker was busy."""

    start: float
    seconds: float
    busy: bool
    delivered: bool = False  # a worker result arrived in this frame (its meshes were uploaded)


class FrameClock:
    """A ring buffer of UI frame wall times: `tick()` once per frame (the app calls it from `pre_new_frame`)
    stores the time since the previous tick, i.e. everything the UI thread did for that frame (GUI, drawing,
    uploads, swap, and any wait on the GIL or a CPU core while the worker computes). Issue 8 asks for < 50 ms.
    `deliver()` marks the current frame as the one a result arrived in."""

    def __init__(self, size: int = FRAME_HISTORY) -> None:
        self.frames: deque[Frame] = deque(maxlen=size)
        self._last: float | None = None
        self._busy = self._delivered = False

    def tick(self, busy: bool, now: float | None = None) -> None:
        now = time.perf_counter() if now is None else now
        if self._last is not None:
            # The frame that just ended counts as busy if the worker was busy when it began or is now.
            self.frames.append(Frame(self._last, now - self._last, self._busy or busy, self._delivered))
        self._last, self._busy, self._delivered = now, busy, False

    def deliver(self) -> None:
        self._delivered = True

    def clear(self) -> None:
        self.frames.clear()
        self._last = None

    def seconds(self, busy_only: bool = False, since: float = float("-inf")) -> np.ndarray:
        return np.array([f.seconds for f in self.frames if f.start >= since and (f.busy or not busy_only)], float)


@dataclass
class Timeline:
    frame: float = 0.0  # fractional, so slow playback still advances
    playing: bool = False
    loop: bool = True
    speed: float = 1.0
    trail: bool = False  # ghosts of past poses behind the body

    def advance(self, dt: float, frames: int) -> None:
        if not self.playing or frames < 2:
            return
        self.frame += dt * FPS * self.speed
        if self.frame > frames - 1:
            if self.loop:
                self.frame %= frames - 1
            else:
                self.frame, self.playing = frames - 1, False


@dataclass
class StudioState:
    scene: Scene
    worker: Worker
    actions: str = "sit,stand"
    seeds: dict[str, int] = field(default_factory=lambda: {s: 0 for s in STAGES})
    samples: dict[str, int] = field(default_factory=lambda: {s: 3 for s in STAGES})
    body: Phenotype = Phenotype()  # the body shape every stage poses
    body_draft: Phenotype | None = None  # the Body shape sliders while one is dragged
    clean_up: bool = False  # anchors and motions post-optimised out of the scene (synth --optimise)
    run: RunDelivery | None = None
    heatmap: HeatmapDelivery | None = None
    show_heatmap: bool = False
    heatmap_action: str = "sit"
    show_ghosts: bool = True
    show_paths: bool = True
    show_anchors: bool = True
    show_body: bool = True
    cut_walls: bool = True
    plain_scene: bool = False  # one neutral colour instead of semantic classes
    cut_height: float = 1.2
    timeline: Timeline = field(default_factory=Timeline)
    log: list[str] = field(default_factory=list)
    generation: int = 0  # +1 per run that arrived
    last_error: str = ""
    history: History = field(default_factory=History)
    hidden: set[tuple[str, int]] = field(default_factory=set)  # ("anchor" | "path", index) the Outliner hides
    selected: tuple[str, int] | None = None  # ("anchor" | "path" | "motion", index) the Inspector shows
    on_commit: list[Callable[[], None]] = field(default_factory=list)  # e.g. the autosave
    jobs: list[tuple[Future, Callable[[object], str], str]] = field(default_factory=list)  # (future, done, what)
    frame_clock: FrameClock = field(default_factory=FrameClock)  # UI frame wall times (issue 8)
    _t0: float = field(default_factory=time.perf_counter)

    # --- asking ------------------------------------------------------------------------------------

    @property
    def committed(self) -> Request | None:
        """The request of the last edit (the run on screen may still be an older one's)."""
        return self.history.current

    def request(self) -> Request:
        """The request the panels describe (a UserError when the action text does not parse); the
        committed request's edits, masks and choices carry over where they still apply."""
        return revised(self.committed, tuple(parse_actions(self.actions)), self.seeds, self.samples, self.body,
                       self.clean_up)

    def submit(self, why: str, label: str | None = None) -> bool:
        """Commit what the panels describe; `label` names the edit in the Log and History instead of the
        actions and seeds."""
        try:
            request = self.request()
        except UserError as e:
            self.say(f"not run: {e}")
            return False
        self.commit(request, label or f"{why}: {','.join(request.actions)}, seeds "
                    + ", ".join(f"{k} {self.seeds[k]}" for k in STAGES))
        return True

    def set_body(self, body: Phenotype) -> bool:
        """A new body shape: every stage runs again on it (one undo step); the heatmap follows."""
        changed = [f"{k} {v:.2f}" for k, v in body.as_dict().items() if v != self.body.as_dict()[k]]
        if not changed:
            return False
        self.body = body
        if self.heatmap is not None:
            self.ask_heatmap()
        return self.submit("body", "body shape: " + ", ".join(changed))

    def set_clean_up(self, on: bool) -> bool:
        """Post-optimise anchors and motions, or not: every stage runs again (one undo step)."""
        if on == self.clean_up:
            return False
        self.clean_up = on
        return self.submit("clean up", "clean-up " + ("on" if on else "off"))

    def commit(self, request: Request, why: str) -> None:
        """One undo step (unless nothing changed) and a run; a repeated request is answered by the cache."""
        pushed = self.history.push(request, why)
        self.worker.submit_run(request)
        self.say(why)
        if pushed:
            for hook in self.on_commit:
                hook()

    def undo(self) -> bool:
        return self._step(self.history.undo(), "undo")

    def redo(self) -> bool:
        return self._step(self.history.redo(), "redo")

    def go_to(self, step: int) -> bool:
        """Jump to a step of the history (the History panel's click): one run, however many steps."""
        return self._step(self.history.go(step), "history")

    def _step(self, request: Request | None, what: str) -> bool:
        if request is None:
            self.say(f"nothing to {what}")
            return False
        self.show_request(request)
        self.worker.submit_run(request)
        self.say(f"{what}: back to {','.join(request.actions)}, {len(request.edits)} anchor moves, "
                 f"{len(request.constraints)} masks")
        for hook in self.on_commit:
            hook()
        return True

    def show_request(self, r: Request) -> None:
        """Put a request's actions, seeds and K back into the Pipeline panel's fields."""
        self.actions = ",".join(r.actions)
        for k in STAGES:
            s: StageSettings = getattr(r, k)
            self.seeds[k], self.samples[k] = s.seed, s.samples
        self.body, self.body_draft = r.body, None
        self.clean_up = r.optimise_motion

    def later(self, future: Future, done: Callable[[object], str], what: str) -> None:
        """Log `done(result)` when a background job (an export) finishes, or its error."""
        self.jobs.append((future, done, what))

    def resample(self, stage: str) -> bool:
        """A new seed for one stage; the pipeline's cache keeps everything upstream bit-identical."""
        self.seeds[stage] += 1
        return self.submit(f"resample {stage}")

    def ask_heatmap(self) -> None:
        self.worker.submit_heatmap(self.heatmap_action, self.seeds["anchors"], self.body)

    def replace_scene(self, scene: Scene) -> None:
        """Show another scene: a pipeline of its own, and none of the old scene's results, edits or
        history (they index its anchors and floor grid); the Pipeline panel's actions, seeds and K stay."""
        self.worker.close()
        self.scene, self.worker = scene, Worker(scene)
        self.run = self.heatmap = None
        self.history = History()
        self.hidden.clear()
        self.selected, self.last_error = None, ""
        self.timeline.frame = 0.0

    @property
    def busy(self) -> bool:
        return self.worker.busy

    # --- receiving ---------------------------------------------------------------------------------

    def poll(self) -> None:
        for job in [j for j in self.jobs if j[0].done()]:
            self.jobs.remove(job)
            future, done, what = job
            try:
                self.say(done(future.result()))
            except UserError as e:
                self.say(f"{what} failed: {e}")
            except Exception as e:  # a bug: keep the studio running, the session and results stay
                self.say(f"{what} failed ({type(e).__name__}): {e}")
        for got in self.worker.poll():
            self.frame_clock.deliver()
            if isinstance(got, RunDelivery):
                self.run = got
                self.generation += 1
                self.timeline.frame = min(self.timeline.frame, max(len(got.result.motion) - 1, 0))
                r = got.result
                times = ", ".join(f"{k} {v:.2f} s" for k, v in r.seconds.items())
                self.say(f"run done: recomputed {', '.join(r.recomputed) or 'nothing'} ({times}); "
                         f"{len(r.motion)} frames")
                if self.heatmap_action not in got.request.actions:
                    self.heatmap_action = got.request.actions[0]
            elif isinstance(got, HeatmapDelivery):
                self.heatmap = got
                self.say(f"heatmap for {got.action}: {int(np.isfinite(got.values).sum())} cells valid")
            elif isinstance(got, Failure):
                self.last_error = got.message
                self.say(f"{got.what} failed (the previous result stays): {got.message}")

    def say(self, line: str) -> None:
        self.log.append(f"{time.perf_counter() - self._t0:7.1f} s  {line}")
        del self.log[:-LOG_LINES]

"""What the studio shows and asks for, in one object the panels edit and the viewport reads.

The UI thread owns it. Results arrive from the worker through `poll()`; until then the previous
ones stay on screen. `generation` counts arrived runs so the viewport knows when to re-upload.
"""

from __future__ import annotations

import time

import numpy as np
from dataclasses import dataclass, field

from app.studio.worker import Failure, HeatmapDelivery, RunDelivery, Worker
from core.anchors.stage import parse_actions
from core.data.motion import FPS
from core.errors import UserError
from core.pipeline import STAGES, Request, StageSettings
from core.scene.scene import Scene

MAX_SAMPLES = 8
LOG_LINES = 500


@dataclass
class Timeline:
    frame: float = 0.0  # fractional, so slow playback still advances
    playing: bool = False
    loop: bool = True
    speed: float = 1.0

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
    run: RunDelivery | None = None
    heatmap: HeatmapDelivery | None = None
    show_heatmap: bool = False
    heatmap_action: str = "sit"
    show_ghosts: bool = True
    show_paths: bool = True
    show_anchors: bool = True
    show_body: bool = True
    cut_walls: bool = True
    cut_height: float = 1.2
    timeline: Timeline = field(default_factory=Timeline)
    log: list[str] = field(default_factory=list)
    generation: int = 0  # +1 per run that arrived
    last_error: str = ""
    _t0: float = field(default_factory=time.perf_counter)

    # --- asking ------------------------------------------------------------------------------------

    def request(self) -> Request:
        """The request the panels describe (a UserError when the action text does not parse)."""
        names = tuple(parse_actions(self.actions))
        s = {k: StageSettings(self.seeds[k], self.samples[k]) for k in STAGES}
        return Request(names, s["anchors"], s["paths"], s["motion"])

    def submit(self, why: str) -> bool:
        try:
            request = self.request()
        except UserError as e:
            self.say(f"not run: {e}")
            return False
        self.worker.submit_run(request)
        self.say(f"{why}: {','.join(request.actions)}, seeds "
                 + ", ".join(f"{k} {self.seeds[k]}" for k in STAGES))
        return True

    def resample(self, stage: str) -> bool:
        """A new seed for one stage; the pipeline's cache keeps everything upstream bit-identical."""
        self.seeds[stage] += 1
        return self.submit(f"resample {stage}")

    def ask_heatmap(self) -> None:
        self.worker.submit_heatmap(self.heatmap_action, self.seeds["anchors"])

    @property
    def busy(self) -> bool:
        return self.worker.busy

    # --- receiving ---------------------------------------------------------------------------------

    def poll(self) -> None:
        for got in self.worker.poll():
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

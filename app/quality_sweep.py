"""`scenemotion eval --table quality`: what `synth` gives on every built-in scene over many seeds, read
by the motion-quality report (core.metrics.motion_quality), beside the real clips measured the same way.

Each run is what `scenemotion synth --scene S --actions lie,sit,stand,walk,squat --seed N` makes (the
office, which has no bed or sofa, without lie): anchors and motion post-optimised, one sample. A row
per scene and one over all of them give worst cases and medians: pops, spins, teleports, feet under
their support, the walking stretches' gait, and the transitions' durations and falls.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from core.errors import UserError
from core.metrics.motion_quality import MotionQuality, motion_quality
from core.metrics.table import Table

ACTIONS = "lie,sit,stand,walk,squat"
WITHOUT_LIE = {"office": "sit,stand,walk,squat,sit"}  # no bed or sofa to lie on
COLUMNS = ["motions", "frames", "pops", "pops of swinging feet", "spins", "teleports", "feet > 2 cm (%)",
           "feet under, worst (cm)", "floating (frames)", "floating, worst (cm)", "walks", "step (m) median",
           "step (m) worst", "cadence (/s) median",
           "cadence (/s) worst", "planted (%) median", "planted (%) worst", "walks planted < 95 %",
           "skate (cm/frame) mean", "skate (cm/frame) worst", "facing p95 (deg) worst", "walks facing > 25 deg",
           "pelvis jerk (m/s3) median",
           "walking pelvis height (% of standing) lowest", "sit / stand (s) shortest", "sit / stand (s) longest",
           "get-up / lie-down (s) shortest", "get-up / lie-down (s) longest", "falls", "cut off"]
LYING = ("get-up", "lie-down")


def _worst(values: list[float], lo: float, hi: float) -> float:
    """The value furthest outside [lo, hi] (or nearest its edge when all are inside); NaN when none."""
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return float("nan")
    return max(values, key=lambda v: max(lo - v, v - hi))


def row(reports: list[MotionQuality]) -> list[float]:
    """COLUMNS over a set of motions' reports."""
    nan = float("nan")
    b = reports[0].bounds if reports else None
    walks = [s for q in reports for s in q.stretches]
    sits = [t for q in reports for t in q.transitions if t.kind not in LYING]
    lies = [t for q in reports for t in q.transitions if t.kind in LYING]
    frames = sum(len(q) for q in reports)
    fps = reports[0].fps if reports else 30.0

    def med(xs) -> float:
        xs = [x for x in xs if np.isfinite(x)]
        return float(np.median(xs)) if xs else nan

    def ext(xs, f) -> float:
        xs = [x for x in xs if np.isfinite(x)]
        return float(f(xs)) if xs else nan

    return [len(reports), frames, sum(int(q.pops.sum()) for q in reports),
            sum(int(q.stride_pops.sum()) for q in reports), sum(int(q.spins.sum()) for q in reports),
            sum(int(q.teleports.sum()) for q in reports),
            100 * sum(int(q.sinks.sum()) for q in reports) / max(frames, 1),
            100 * max((float(q.feet_under.max(initial=0.0)) for q in reports), default=0.0),
            sum(int(q.floats.sum()) for q in reports),
            100 * max((float(q.body_over.max(initial=0.0)) for q in reports), default=0.0), len(walks),
            med(s.step_length for s in walks), _worst([s.step_length for s in walks], *b.step_length) if b else nan,
            med(s.cadence for s in walks), _worst([s.cadence for s in walks], *b.cadence) if b else nan,
            100 * med(s.planted_share for s in walks), 100 * ext([s.planted_share for s in walks], min),
            sum(s.planted_share < b.planted_share for s in walks) if b else 0,
            100 * ext([s.skate for s in walks], np.mean) / fps, 100 * ext([s.skate for s in walks], max) / fps,
            ext([s.facing_p95 for s in walks], max), sum(s.facing_p95 > b.facing_p95 for s in walks) if b else 0,
            med(s.jerk for s in walks),
            100 * ext([s.height for s in walks], min),
            ext([t.seconds for t in sits if t.settled], min), ext([t.seconds for t in sits if t.settled], max),
            ext([t.seconds for t in lies if t.settled], min), ext([t.seconds for t in lies if t.settled], max),
            sum(t.fall_speed > b.fall_speed for t in sits + lies) if b else 0,
            sum(not t.settled for t in sits + lies)]


def sweep(scene_names: list[str], seeds: list[int], progress: Callable[[str], None] | None = None
          ) -> tuple[dict[str, list[MotionQuality]], list[str]]:
    """Each scene's reports over `seeds`, and a sentence per run that could not be made."""
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    out, skipped = {}, []
    for name in scene_names:
        pipeline = Pipeline(resolve_scene(name))
        out[name] = []
        for seed in seeds:
            if progress:
                progress(f"quality: {name}, seed {seed}")
            request = Request.of(WITHOUT_LIE.get(name, ACTIONS), seed=seed, samples=1, optimise_anchors=True,
                                 optimise_motion=True)
            try:
                motion = pipeline.run(request).motion
            except UserError as e:
                skipped.append(f"{name} seed {seed}: {e}")
                continue
            out[name].append(motion_quality(motion, pipeline.motion_scene.support))
    return out, skipped


def quality_table(scenes: int = 5, samples: int = 10, seed: int = 0,
                  progress: Callable[[str], None] | None = None) -> Table:
    """`scenes` built-in scenes (all five by default) x `samples` seeds from `seed` on."""
    from core.data.deepmimic import reference_clips
    from core.scene.builtin import BUILTINS

    t0 = time.perf_counter()
    names = list(BUILTINS)[:scenes]
    seeds = list(range(seed, seed + samples))
    reports, skipped = sweep(names, seeds, progress)
    rows = {name: row(r) for name, r in reports.items()}
    rows["all scenes"] = row([q for r in reports.values() for q in r])
    rows["real clips (reference)"] = row([motion_quality(m) for m in reference_clips().values()])
    b = next((q.bounds for r in reports.values() for q in r), None)
    notes = [f"`scenemotion synth --scene S --actions {ACTIONS} --seed N` (the office: {WITHOUT_LIE['office']}), "
             f"anchors and motion post-optimised, seeds {seeds[0]}-{seeds[-1]}; the real clips: the DeepMimic walks "
             "unrolled to 6 s and the two get-ups, on an endless floor.",
             "worst: the value furthest outside its bound" + (
                 f" (step {b.step_length[0]}-{b.step_length[1]} m, cadence {b.cadence[0]}-{b.cadence[1]} /s)" if b
                 else "") + "; feet > 2 cm: share of frames with a foot vertex more than 2 cm under its support; "
             "floating: frames whose trunk and legs are all more than 15 cm over what is under them; "
             "falls: transitions whose pelvis drops faster than a person sits; cut off: transitions that do not "
             "settle before the motion ends; pops of swinging feet: those of a foot swinging in a walking "
             "stretch; walks planted < 95 % and walks facing > 25 deg: the walking stretches with a planted foot "
             "in fewer of their frames, and those facing further off travel at the 95th percentile.",
             f"{time.perf_counter() - t0:.0f} s on this machine."] + [f"not made: {s}" for s in skipped]
    return Table("Motion quality of synth on the built-in scenes", COLUMNS, rows, notes,
                 setup={"scenes": names, "seeds": seeds, "actions": ACTIONS})

"""End-to-end benchmarks: one 3-action synthesis on the default scene, and the cost of starting up."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

from app.bench import BenchResult, _ms


def bench_synth(repeat: int) -> BenchResult:
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene

    pipe = Pipeline(resolve_scene(DEFAULT_SCENE))
    pipe.run(Request.of("sit,stand,lie", seed=0))  # loads the models and builds the scene's grids and fields
    seeds = iter(range(1, 10_000))
    stages: dict[str, list[float]] = {}

    def once() -> None:
        r = pipe.run(Request.of("sit,stand,lie", seed=next(seeds)))
        for k, v in r.seconds.items():
            stages.setdefault(k, []).append(v * 1e3)

    ms = _ms(once, repeat)
    return BenchResult("synth_3_actions_models_loaded", ms, 1000.0,
                       parts={k: sorted(v)[len(v) // 2] for k, v in stages.items()})


def bench_synth_optimised(repeat: int) -> BenchResult:
    """What `synth --actions lie,sit,stand,walk,squat --samples 3` computes on the default scene, post-optimised
    (its default), against the networks' own output for the same request and against the same run in
    one process (once each: a run is several seconds)."""
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene

    pipe = Pipeline(resolve_scene(DEFAULT_SCENE))
    pipe.run(Request.of("sit,stand", seed=0))  # loads the models and builds the scene's grids and fields

    def run(optimise: bool) -> dict[str, float]:
        pipe.cache.clear()  # each run computes every stage
        t = time.perf_counter()
        r = pipe.run(Request.of("lie,sit,stand,walk,squat", seed=1, samples=3, optimise_anchors=optimise,
                                optimise_motion=optimise))
        return {"total": (time.perf_counter() - t) * 1e3, **{k: v * 1e3 for k, v in r.seconds.items()}}

    raw, optimised = run(False), run(True)
    with _one_process():
        serial = run(True)
    return BenchResult("synth_5_actions_3_samples_optimised", optimised.pop("total"), 15_000.0,
                       {"the same without post-optimisation": raw["total"],
                        "the same run in one process": serial["total"]}, parts=optimised)


@contextmanager
def _one_process() -> Iterator[None]:
    """core.parallel's jobs run in this process, as on a one-core machine."""
    before = os.environ.get("SCENEMOTION_WORKERS")
    os.environ["SCENEMOTION_WORKERS"] = "1"
    try:
        yield
    finally:
        if before is None:
            del os.environ["SCENEMOTION_WORKERS"]
        else:
            os.environ["SCENEMOTION_WORKERS"] = before


def bench_start(repeat: int) -> BenchResult:
    """Process start to a loaded pipeline: interpreter, imports, checkpoints."""
    code = ("from core.pipeline import Pipeline, Models; m = Models(); "
            "[getattr(m, k) for k in ('pose', 'refiner', 'mapper', 'motion')]")

    def start(snippet: str) -> None:
        subprocess.run([sys.executable, "-c", snippet], check=True, capture_output=True)

    t = time.perf_counter()
    start(code)
    first = (time.perf_counter() - t) * 1e3
    return BenchResult("process_start_to_models_loaded", _ms(lambda: start(code), max(1, repeat // 2)), None,
                       {"first start (cold caches)": first, "bare python": _ms(lambda: start("pass"), repeat)})


BENCHMARKS = (bench_synth, bench_synth_optimised, bench_start)

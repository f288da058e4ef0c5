"""`scenemotion eval --table all --out report.md`: the paper's three tables in one run, with figures.

Every table is computed on unseen (test-seed) rooms by its stage's own `tableN`; the figures show one
of those rooms through each stage: the sit validity heatmap, sampled paths and a completed motion.
Figures go to `<report stem>_files/` beside the report; the report is written last, atomically.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from core.fileio import write_atomically
from core.metrics.table import Table

TABLES = (("1", "core.anchors.evaluate", "table1"), ("2", "core.planning.evaluate", "table2"),
          ("3", "core.motion.evaluate", "table3"))
FIGURE_ROOM = 100_000  # the first test room


def _figures(folder: Path, seed: int) -> list[tuple[str, str]]:
    """(caption, file name) of each figure drawn into `folder`."""
    from app.render.stage_pictures import heatmap, paths
    from app.render.motion_pictures import save_motion_picture
    from app.render.png import save_png
    from core.pipeline import Pipeline, Request
    from core.scene.procedural import generate_room

    scene = generate_room(FIGURE_ROOM)
    folder.mkdir(parents=True, exist_ok=True)
    save_png(heatmap(scene, "sit", seed, (960, 720)), folder / "heatmap_sit.png")
    save_png(paths(scene, 8, seed, (960, 720), None, None), folder / "paths.png")
    motion = Pipeline(scene).run(Request.of("sit,stand,walk", seed=seed)).motion
    save_motion_picture(motion, folder / "motion_sheet.png", scene=scene, kind="sheet")
    return [(f"Stage 1: sit validity heatmap, test room {FIGURE_ROOM}", "heatmap_sit.png"),
            (f"Stage 2: 8 Neural Mapper paths and standard A*, test room {FIGURE_ROOM}", "paths.png"),
            (f"Stage 3: a completed sit, stand, walk sequence, test room {FIGURE_ROOM}", "motion_sheet.png")]


def write_report(out: str | Path, seed: int = 0, scenes: int | None = None, samples: int | None = None,
                 progress: Callable[[str], None] | None = None) -> tuple[Path, list[Table]]:
    import importlib

    out = Path(out)
    kw = {k: v for k, v in (("scenes", scenes), ("samples", samples)) if v is not None}
    tables, lines, t0 = [], ["# scenemotion evaluation report", ""], time.perf_counter()
    for number, module, fn in TABLES:
        t = time.perf_counter()
        table = getattr(importlib.import_module(module), fn)(seed=seed, progress=progress, **kw)
        tables.append(table)
        lines += [table.markdown(), "", f"Command: `{table.setup.get('command', f'scenemotion eval --table {number}')}`"
                  f" ({time.perf_counter() - t:.0f} s)", ""]
    folder = out.with_name(out.stem + "_files")
    for caption, name in _figures(folder, seed):
        lines += [f"![{caption}]({folder.name}/{name})", "", f"*{caption}*", ""]
    lines += [f"All of it in {time.perf_counter() - t0:.0f} s: `scenemotion eval --table all --seed {seed} "
              f"--out {out.name}`."]
    write_atomically({out: "\n".join(lines).encode()})
    return out, tables

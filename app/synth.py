"""`scenemotion synth`: K motions for an action sequence in a scene, exported with previews and provenance.

Sample k takes alternative k at every stage (its own anchors, paths and body movement). Everything
is computed before anything is written, so a user error (an unknown action, nowhere to sit, an
unreachable pair of anchors) leaves the folder as it was; each sample's files are then written
atomically, and `provenance.json` last. The provenance also says how each motion sits in the scene
(every frame scored: worst non-collision, deepest sink, highest float) and how natural it is
(core.metrics.motion_quality: pops, spins, feet under their support, gait, transitions, and every
bound it breaks in a sentence), so its quality is on record.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from core.body.model import Phenotype
from core.errors import UserError
from core.fileio import write_atomically
from core.metrics.motion_quality import motion_quality
from core.metrics.scene_fit import SceneFit, scene_fit
from core.pipeline import Pipeline, Progress, Request, StageSettings
from core.planning.constraints import Constraint
from core.planning.mask_files import load_mask
from core.scene.scene import Scene

SYNTH_FORMATS = ("npz", "bvh", "glb", "png", "gif")  # the previews: a ghost-trail still and an animation


@dataclass(frozen=True)
class SynthResult:
    out_dir: Path
    files: list[Path]
    seconds: dict[str, float]


def avoid_constraint(spec: str, pipeline: Pipeline) -> Constraint:
    """`--avoid`: an .npy boolean mask over the scene's floor grid, or rectangles 'x0,y0,x1,y1[;...]' in metres."""
    grid = pipeline.planning.grid
    if spec.endswith(".npy"):
        return load_mask(spec, grid.shape, "avoid")
    mask = np.zeros(grid.shape, bool)
    centres = grid.centers()
    for part in spec.split(";"):
        try:
            x0, y0, x1, y1 = (float(v) for v in part.split(","))
        except ValueError:
            raise UserError(f"--avoid {spec!r}: give a .npy mask or rectangles 'x0,y0,x1,y1;...' in metres.") from None
        lo, hi = np.minimum([x0, y0], [x1, y1]), np.maximum([x0, y0], [x1, y1])
        mask |= np.all((centres >= lo) & (centres <= hi), axis=-1)
    return Constraint(mask, "avoid")


def _sample_request(base: Request, k: int, n_actions: int) -> Request:
    def pick(s: StageSettings, items: int) -> StageSettings:
        return replace(s, choice=(k,) * items)

    return replace(base, anchors=pick(base.anchors, n_actions), paths=pick(base.paths, n_actions - 1),
                   motion=pick(base.motion, n_actions - 1))


def synth(scene: Scene, actions: str, out_dir: str | Path, seed: int = 0, samples: int = 1, avoid: str | None = None,
          optimise: bool = False, progress: Callable[[Progress], None] | None = None,
          body: Phenotype = Phenotype()) -> SynthResult:
    from app.exports import export_files

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir} exists and is not a folder.")
    pipeline = Pipeline(scene, progress=progress)
    constraints = (avoid_constraint(avoid, pipeline),) if avoid else ()
    base = Request.of(actions, seed=seed, samples=samples, constraints=constraints, optimise_anchors=optimise,
                      optimise_motion=optimise, body=body)
    results = [pipeline.run(_sample_request(base, k, len(base.actions))) for k in range(samples)]
    support = pipeline.motion_scene.support
    fits = [scene_fit(r.motion, support, step=1) for r in results]
    quality = [motion_quality(r.motion, support).summary() for r in results]
    files: list[Path] = []
    for k, r in enumerate(results):
        files += export_files(r.motion, out_dir, f"motion_{k:02d}", SYNTH_FORMATS, scene)
    provenance = {
        "scene": scene.source or scene.name, "actions": list(base.actions), "seed": seed, "samples": samples,
        "avoid": avoid, "optimise": optimise, "body": body.as_meta(), "models": _models(), "version": _version(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "motions": [{"stem": f"motion_{k:02d}", "frames": len(r.motion), "seconds": r.seconds,
                     "anchors": [{"action": a.choice.action, "xy": [float(v) for v in a.choice.xy],
                                  "yaw": a.choice.yaw, "score": a.choice.score} for a in r.chosen_anchors],
                     "path_lengths_m": [p.length for p in r.chosen_paths], "scene_fit": _fit_record(fit),
                     "quality": q}
                    for k, (r, fit, q) in enumerate(zip(results, fits, quality))],
        "command": " ".join(["scenemotion", *sys.argv[1:]]) if sys.argv and "scenemotion" in sys.argv[0] else None,
    }
    write_atomically({out_dir / "provenance.json": json.dumps(provenance, indent=1).encode()})
    files.append(out_dir / "provenance.json")
    return SynthResult(out_dir, files, results[0].seconds)


def _fit_record(fit: SceneFit) -> dict:
    return {"frames_scored": len(fit.non_collision), "worst_non_collision": round(fit.worst_non_collision, 4),
            "mean_non_collision": round(float(fit.non_collision.mean()), 4),
            "max_sink_m": round(fit.max_sink, 4), "max_float_m": round(fit.max_float, 4),
            "frames_inside": int(fit.inside.sum()), "frames_floating": int(fit.floating.sum())}


def _models() -> dict:
    from core.models.train import MANIFEST, MODELS

    try:
        entries = json.loads((MODELS / MANIFEST).read_text())["models"]
    except (OSError, ValueError, KeyError):
        return {}
    return {name: {"sha256": e.get("sha256"), "command": e.get("command")} for name, e in entries.items()}


def _version() -> str:
    from core.models.train import package_version

    return package_version()

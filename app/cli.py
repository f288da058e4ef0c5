"""The `scenemotion` command. Exit 0 on success, 2 on a user error, 1 on a bug."""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads: 2 cores, no spinning

from core.errors import UserError  # noqa: E402

SHOW_CHOICES = ("scene", "grid", "body", "motion", "heatmap", "anchors", "paths")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="scenemotion", description="Diverse, natural, scene-aware 3D human motion.")
    sub = p.add_subparsers(dest="command", required=True)

    sub.add_parser("scenes", help="list the built-in scenes").add_argument("--json", action="store_true")

    r = sub.add_parser("render", help="draw a scene, its walkable grid or a body to a PNG (offscreen)")
    r.add_argument("--scene", default=None, help="built-in scene name or mesh path (default: the default scene)")
    r.add_argument("--show", choices=SHOW_CHOICES, default="scene")
    r.add_argument("--pose", default="tpose", help="with --show body: tpose, stand, sit or lie")
    r.add_argument("--actions", default="sit", help="with --show heatmap: the action whose validity to draw")
    r.add_argument("--seed", type=int, default=0, help="seed of the poses drawn for the heatmap / anchors")
    r.add_argument("--optimise", action="store_true", help="with --show anchors: post-optimise each anchor")
    r.add_argument("--samples", type=int, default=8, help="with --show paths: how many mapper paths to sample")
    r.add_argument("--from", dest="start", default=None, help="with --show paths: start point X,Y in metres "
                   "(default: the two anchor spots farthest apart)")
    r.add_argument("--to", dest="goal", default=None, help="with --show paths: goal point X,Y in metres")
    r.add_argument("--motion", default=None, help="with --show motion: a motion npz (one clip) or a motions "
                   "dataset npz with --index")
    r.add_argument("--index", type=int, default=0, help="which motion of a dataset file")
    r.add_argument("--kind", choices=("sheet", "trail"), default="sheet", help="with --show motion and a .png")
    r.add_argument("--body", default="anny", help="body model: anny (default) or smplx (needs your model files)")
    r.add_argument("--body-model-dir", default=None, help="folder with SMPLX_*.npz, for --body smplx")
    r.add_argument("--view", choices=("three_quarter", "top", "front", "side"), default=None)
    r.add_argument("--size", default="1280x960", help="image size WIDTHxHEIGHT")
    r.add_argument("--up", default=None, help="override the mesh's up axis (x, y, z, -y, ...)")
    r.add_argument("--units", default=None, choices=("m", "cm", "mm"), help="override the mesh's units")
    r.add_argument("--out", required=True, help="output path: .png (or .gif / .mp4 with --show motion)")

    d = sub.add_parser("data", help="generate a training / evaluation dataset (npz + JSON card)")
    d.add_argument("kind", choices=("poses", "motions", "paths"))
    d.add_argument("--out", required=True, help="output folder")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--count", type=int, default=None, help="poses, motions, or rooms for paths")
    d.add_argument("--split", choices=("train", "test"), default="train")

    t = sub.add_parser("train", help="train a model of the method on the generated data")
    t.add_argument("model", choices=(*TRAINERS, "all"),
                   help="; ".join(f"{k}: {v[2]}" for k, v in TRAINERS.items()) + "; all: every one in turn")
    t.add_argument("--quick", action="store_true", help="a tiny run in seconds (for tests and smoke checks)")
    t.add_argument("--long", action="store_true",
                   help="motion only: the hours-long recipe, resumed from its last epoch when run again")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", default=None, help="output folder (default: assets/models, the shipped checkpoints)")

    y = sub.add_parser("synth", help="synthesise K motions for an action sequence and export them")
    y.add_argument("--scene", default=None, help="built-in scene name or mesh path (default: the default scene)")
    y.add_argument("--actions", required=True, help="comma-separated, e.g. lie,sit,stand,walk,squat")
    y.add_argument("--seed", type=int, default=0)
    y.add_argument("--samples", type=int, default=1, help="K motions, each with its own anchors, paths and movement")
    y.add_argument("--avoid", default=None, help="paths avoid this: an .npy floor-grid mask or 'x0,y0,x1,y1;...'")
    y.add_argument("--optimise", action=argparse.BooleanOptionalAction, default=True,
                   help="post-optimise anchors and motions out of the scene and onto their supports (the default; "
                        "--no-optimise writes the networks' own output, several times faster)")
    y.add_argument("--body-shape", default="", metavar="SHAPE",
                   help="Anny body controls in [0, 1], e.g. 'height=0.8,weight=0.3' (gender, age, muscle, weight, "
                        "height, proportions; 0.5 each by default)")
    y.add_argument("--up", default=None, help="override the mesh's up axis (x, y, z, -y, ...)")
    y.add_argument("--units", default=None, choices=("m", "cm", "mm"), help="override the mesh's units")
    y.add_argument("--out", required=True, help="output folder")

    e = sub.add_parser("eval", help="reproduce the paper's tables on unseen (test-seed) procedural rooms")
    e.add_argument("--table", choices=(*TABLES, "all"), required=True,
                   help="1 anchors, 2 paths, 3 motion; quality: synth's motion quality on the built-in scenes "
                        "(--scenes of them x --samples seeds); all: the paper's tables and figures, with --out report.md")
    e.add_argument("--out", default=None, help="with --table all: the Markdown report to write")
    e.add_argument("--scenes", type=int, default=None, help="how many test rooms (default: each table's own)")
    e.add_argument("--samples", type=int, default=None, help="samples per action / start-goal pair")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--json", action="store_true")

    b = sub.add_parser("bench", help="time the hot paths against baselines measured in the same run")
    b.add_argument("--json", action="store_true")
    b.add_argument("--repeat", type=int, default=5)
    b.add_argument("--only", default=None, help="run only the benchmarks whose name contains this, e.g. heatmap")

    st = sub.add_parser("studio", help="the desktop studio (needs a display)")
    st.add_argument("--scene", default=None, help="built-in scene name or mesh path (default: the default scene)")
    st.add_argument("--actions", default=None, help="run the pipeline on these actions at start, e.g. sit,stand")
    st.add_argument("--seed", type=int, default=0, help="the first seed of every stage")
    st.add_argument("--samples", type=int, default=3, help="K alternatives per stage")
    st.add_argument("--heatmap", action="store_true", help="show the first action's validity heatmap at start")
    st.add_argument("--size", default="1280x720", help="window size WIDTHxHEIGHT")
    st.add_argument("--screenshot", default=None, help="render --quit-after frames, save the window here (.png), exit")
    st.add_argument("--quit-after", type=int, default=3, help="with --screenshot: frames to render (after the run)")
    st.add_argument("--session", default=None, help="reopen a saved session (.json): its scene, request and view")
    return p


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {text!r} is not WIDTHxHEIGHT, e.g. 1280x960.") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise UserError(f"--size {text!r} is outside 16..8192 pixels per side.")
    return w, h


def _load(spec: str | None, up: str | None = None, units: str | None = None):
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene

    return resolve_scene(spec or DEFAULT_SCENE, up=up, units=units)


def cmd_synth(args: argparse.Namespace) -> None:
    from app.synth import synth
    from core.body.model import Phenotype
    from core.scene.builtin import BUILTINS

    if args.samples < 1:
        raise UserError("--samples must be at least 1.")
    body = Phenotype.parse(args.body_shape)
    scene = _load(args.scene, args.up, args.units)
    if args.scene and args.scene not in BUILTINS:
        print(scene.normalisation.describe(), file=sys.stderr)
    bar = None
    if sys.stderr.isatty():
        def bar(p) -> None:
            filled = int(20 * p.done / max(p.total, 1))
            line = f"\r{p.stage:<8}[{'#' * filled}{'.' * (20 - filled)}] {p.note:<30}"
            print(line, end="", file=sys.stderr, flush=True)
    result = synth(scene, args.actions, args.out, args.seed, args.samples, args.avoid, args.optimise, bar, body)
    if bar:
        print(file=sys.stderr)
    for f in result.files:
        print(f)


def cmd_scenes(args: argparse.Namespace) -> None:
    from core.scene.builtin import BUILTINS, DEFAULT_SCENE

    rows = []
    for name, b in BUILTINS.items():
        scene = _load(name)
        s = scene.summary()
        rows.append({"name": name, "size_m": s["size_m"], "objects": sum(s["objects"].values()),
                     "seats": len(scene.seats()), "doors": s["doors"], "default": name == DEFAULT_SCENE,
                     "description": b.description})
    if args.json:
        print(json.dumps({"scenes": rows}))
        return
    print(f"{'name':<13}{'size (m)':<18}{'objects':>8}{'seats':>7}  description")
    for r in rows:
        size = " x ".join(f"{v:.1f}" for v in r["size_m"])
        mark = " (default)" if r["default"] else ""
        print(f"{r['name']:<13}{size:<18}{r['objects']:>8}{r['seats']:>7}  {r['description']}{mark}")


def cmd_render(args: argparse.Namespace) -> None:
    from app.render import stage_pictures
    from app.render.pictures import body_picture, scene_picture
    from app.render.png import check_png_path, save_png
    from core.scene.builtin import BUILTINS

    if args.show == "motion":
        return _render_motion(args)
    size, _ = _size(args.size), check_png_path(args.out)
    if args.show == "body":
        from core.body.backends import load_body

        image = body_picture(load_body(args.body, args.body_model_dir), args.pose, size, args.view or "front")
    else:
        scene = _load(args.scene, args.up, args.units)
        if args.scene and args.scene not in BUILTINS:  # say what was done to the user's own mesh
            print(scene.normalisation.describe(), file=sys.stderr)
        if args.show == "heatmap":
            image = stage_pictures.heatmap(scene, args.actions, args.seed, size)
        elif args.show == "anchors":
            image = stage_pictures.anchors(scene, args.actions, args.seed, size, args.optimise)
        elif args.show == "paths":
            image = stage_pictures.paths(scene, args.samples, args.seed, size, args.start, args.goal)
        else:
            image = scene_picture(scene, args.show, size, args.view)
    save_png(image, args.out)
    print(args.out)


def _render_motion(args: argparse.Namespace) -> None:
    from app.render.motion_pictures import check_motion_picture_path, save_motion_picture
    from core.data.motion import load_motion_or_dataset

    if not args.motion:
        raise UserError("--show motion needs --motion FILE (a motion npz, e.g. from `scenemotion data motions`).")
    check_motion_picture_path(args.out)
    motion = load_motion_or_dataset(args.motion, args.index)
    scene = _load(args.scene, args.up, args.units) if args.scene else None
    result = save_motion_picture(motion, args.out, scene=scene, kind=args.kind, view=args.view or "three_quarter")
    print(result.note)


DEFAULT_COUNTS = {"poses": 1000, "motions": 200, "paths": 20}


def cmd_data(args: argparse.Namespace) -> None:
    from core.data.datasets import write_dataset

    count = args.count or DEFAULT_COUNTS[args.kind]
    progress = None
    if args.kind == "motions" and sys.stderr.isatty():
        def progress(done: int, total: int) -> None:
            print(f"\r{done}/{total} motions", end="", file=sys.stderr, flush=True)
    kw = {"progress": progress} if args.kind == "motions" else {}
    card = write_dataset(args.kind, args.out, args.seed, count, args.split, **kw)
    if progress:
        print(file=sys.stderr)
    print(card)


# model name -> (module, its CHECKPOINT_NAME + train function `fn(out, quick=, seed=, progress=)`, what it is)
TRAINERS = {
    "pose": ("core.anchors.pose_cvae", "train_pose_cvae", "the stage-1 PoseCVAE"),
    "refiner": ("core.anchors.refiner_training", "train_refiner", "the stage-1 PlaceRefiner"),
    "mapper": ("core.planning.mapper", "train_mapper", "the stage-2 NeuralMapper"),
    "motion": ("core.motion.training", "train_motion", "the stage-3 motion Transformer CVAE"),
    "encoder": ("core.motion.encoder", "train_encoder", "the stage-3 FD motion encoder"),
}


# `train all` runs these lanes side by side, one process and one core each (a lane trains its models in
# order): the models are independent, and one small model's training keeps only about one core busy.
# Balanced on measured times: stage 1 and the encoder, ~22 min; the mapper and the motion CVAE, ~21 min.
TRAIN_LANES = (("pose", "refiner", "encoder"), ("mapper", "motion"))


def cmd_train(args: argparse.Namespace) -> None:
    import time

    from core.parallel import ordered_map

    t0 = time.perf_counter()
    if args.model != "all":
        _train_one(args.model, args)
        return
    jobs = [(lane, args) for lane in TRAIN_LANES]
    if args.quick:  # seconds of work: not worth spawning processes for
        for job in jobs:
            _train_lane(job)
    else:
        ordered_map(_train_lane, jobs, serial_below=1)
    print(f"all {len(TRAINERS)} models in {time.perf_counter() - t0:.0f} s")


def _train_lane(job: tuple[tuple[str, ...], argparse.Namespace]) -> None:
    lane, args = job
    for name in lane:
        _train_one(name, args)


def _train_one(name: str, args: argparse.Namespace) -> None:
    import importlib
    import time

    from core.models.train import MODELS

    module_name, fn_name, _ = TRAINERS[name]
    module = importlib.import_module(module_name)
    out = (Path(args.out) if args.out else MODELS) / module.CHECKPOINT_NAME
    if out.parent.exists() and not out.parent.is_dir():
        raise UserError(f"--out {out.parent} exists and is not a folder.")
    out.parent.mkdir(parents=True, exist_ok=True)

    def progress(p: dict) -> None:
        if sys.stderr.isatty() and "epoch" in p:
            print(f"\r{name} epoch {p['epoch']}: loss {p.get('loss', float('nan')):.4f}", end="", file=sys.stderr,
                  flush=True)

    t0 = time.perf_counter()
    extra = {"long": True} if getattr(args, "long", False) and name == "motion" else {}
    result = getattr(module, fn_name)(out, quick=args.quick, seed=args.seed, progress=progress, **extra)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    print(f"{out}  ({result.steps} steps, {result.seconds:.0f} s training, {time.perf_counter() - t0:.0f} s "
          f"with data; final loss {result.final['loss']:.4f})", flush=True)


# table -> (module, function `fn(scenes=, samples=, seed=, progress=) -> core.metrics.table.Table`)
TABLES = {
    "1": ("core.anchors.evaluate", "table1"),
    "2": ("core.planning.evaluate", "table2"),
    "3": ("core.motion.evaluate", "table3"),
    "quality": ("app.quality_sweep", "quality_table"),
}


def cmd_eval(args: argparse.Namespace) -> None:
    import importlib

    kw = {k: v for k, v in (("scenes", args.scenes), ("samples", args.samples)) if v is not None}
    if any(v < 1 for v in kw.values()):
        raise UserError("--scenes and --samples must be at least 1.")

    def progress(text: str) -> None:
        if sys.stderr.isatty():
            print(f"\r{text:<70}", end="", file=sys.stderr, flush=True)

    if args.table == "all":
        from app.report import write_report

        if not args.out:
            raise UserError("--table all writes a report: give --out report.md.")
        path, tables = write_report(args.out, args.seed, progress=progress, **kw)
        if sys.stderr.isatty():
            print(file=sys.stderr)
        print(json.dumps({"report": str(path), "tables": [t.as_dict() for t in tables]}) if args.json else path)
        return
    module_name, fn_name = TABLES[args.table]
    table = getattr(importlib.import_module(module_name), fn_name)(seed=args.seed, progress=progress, **kw)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    print(json.dumps(table.as_dict()) if args.json else table.markdown())


def cmd_bench(args: argparse.Namespace) -> None:
    from app.bench import run_benchmarks

    report = run_benchmarks(repeat=args.repeat, only=args.only)
    if args.json:
        print(json.dumps(report))
        return
    print(f"{'benchmark':<34}{'ms':>9}{'budget':>9}  baselines (ms, x slower than ours)")
    for r in report["results"]:
        budget = f"{r['budget_ms']:.0f}" if r["budget_ms"] is not None else "-"
        base = ", ".join(f"{k} {v:.1f} ({v / r['ms']:.1f}x)" for k, v in r["baselines"].items())
        if r.get("parts"):
            parts = ", ".join(f"{k} {v:.1f}" for k, v in r["parts"].items())
            base = (base + "; " if base else "") + "of which " + parts
        print(f"{r['name']:<34}{r['ms']:>9.1f}{budget:>9}  {base}")


def cmd_studio(args: argparse.Namespace) -> None:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError("the studio needs a display (DISPLAY is not set); run it under a desktop or xvfb-run.")
    if not 1 <= args.samples <= 8:
        raise UserError("--samples must be between 1 and 8.")
    from app.studio.app import run_studio

    scene = None if args.session and not args.scene else _load(args.scene)  # None: the session's own scene
    run_studio(scene, args.actions, args.seed, args.samples, _size(args.size), args.screenshot,
               args.quit_after, args.heatmap, session=args.session)
    if args.screenshot:
        print(args.screenshot)


COMMANDS = {"scenes": cmd_scenes, "synth": cmd_synth, "render": cmd_render, "data": cmd_data, "train": cmd_train,
            "eval": cmd_eval, "bench": cmd_bench, "studio": cmd_studio}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        COMMANDS[args.command](args)
    except UserError as e:
        print(f"scenemotion: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception:  # a bug, not the user's fault: keep the traceback for the report
        traceback.print_exc()
        print("scenemotion: internal error (the traceback above is a bug; please report it).", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The studio in a real window under Xvfb: scripted screenshots, and clicks, drags, strokes and keys
driven by the Dear ImGui Test Engine. Each studio runs in its own process (one GL window per process,
like a user's).

Run as a script (`python tests/app/test_studio.py OUT.json`) this file is the driven app: it runs the
pipeline, clicks "Resample paths", drags an anchor, paints an avoid stroke, undoes and redoes, saves a
session, exports and takes screenshots, and writes what the state held at each step to OUT.json.
`python tests/app/test_studio.py --load SESSION OUT.json` opens a session in a fresh app and reports;
`--view MESH OUT.json` drives the view tools (focus, zoom to cursor, plain) and opens MESH from File > Open scene.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SIZE = (1280, 720)
BACKGROUND = np.array([237, 240, 245])  # viewport.BACKGROUND in 8 bits
TIMEOUT = 600  # a driven session runs the pipeline a dozen times; on a busy 2-core machine that takes minutes
# Seed 2 puts the sit and the stand 4.2 m apart with a 5.5 m path across the open floor (measured): bodies
# do not hide the path, nor each other when one is grabbed.
DRIVEN_SEED = 2


def _viewport_region(image: np.ndarray) -> np.ndarray:
    """Well inside the default layout's Viewport (left panels 30 %, timeline 16 %, toolbar on top)."""
    h, w = image.shape[:2]
    return image[int(0.2 * h):int(0.75 * h), int(0.4 * w):int(0.95 * w)]


def _studio(display: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "DISPLAY": display, "OMP_WAIT_POLICY": "PASSIVE"}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT)


def _screenshot(display: str, out: Path, *extra: str) -> np.ndarray:
    from PIL import Image

    got = _studio(display, "-m", "app.cli", "studio", "--screenshot", str(out), "--quit-after", "3", *extra)
    assert got.returncode == 0, got.stderr[-3000:]
    return np.asarray(Image.open(out).convert("RGB"))


def test_screenshot_after_a_run_shows_scene_paths_and_bodies(display, tmp_path):
    from app.render.path_pictures import path_colors

    image = _screenshot(display, tmp_path / "run.png", "--actions", "sit,stand", "--samples", "2",
                        "--seed", str(DRIVEN_SEED))
    assert image.shape == (SIZE[1], SIZE[0], 3)
    region = _viewport_region(image).astype(int)
    drawn = np.abs(region - BACKGROUND).max(axis=-1) > 12
    assert drawn.mean() > 0.3, "the viewport shows little but its clear colour"
    chosen = np.round(path_colors(2)[0] * 255).astype(int)  # paths are unlit: their colour is exact
    on_path = (np.abs(region - chosen).max(axis=-1) <= 3).sum()
    # Unlit, exact and wide (0.1 m): a few hundred pixels of this colour are the ribbon, whatever the layout.
    assert on_path > 150, f"only {on_path} pixels of the chosen path's colour in the viewport"
    # The body and anchors are lit skin / action colours: warm pixels with red well above blue.
    warm = ((region[..., 0] - region[..., 2]) > 60) & (region[..., 0] > 150)
    assert warm.sum() > 200


@pytest.fixture(scope="module")
def driven(display, tmp_path_factory):
    """One driven session (every editing step, in order) and a fresh app reopening its saved session."""
    tmp = tmp_path_factory.mktemp("driven")
    out = tmp / "drive.json"
    got = _studio(display, str(Path(__file__).resolve()), str(out))
    assert got.returncode == 0, (got.stdout + got.stderr)[-3000:]
    report = json.loads(out.read_text())
    loaded = tmp / "load.json"
    got = _studio(display, str(Path(__file__).resolve()), "--load", report["session"], str(loaded))
    assert got.returncode == 0, (got.stdout + got.stderr)[-3000:]
    return report, json.loads(loaded.read_text())


def _image(path: str) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _new_orange(image: np.ndarray, before: np.ndarray) -> int:
    """Pixels that turned the colour of the translucent avoid overlay (255, 140, 0 over the lit floor)
    since `before` (so orange chairs and the sit anchor, there in both, do not count)."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    orange = (r > 170) & (g > 110) & (g < 200) & (b < 120) & (r - g > 30)
    return int((orange & (np.abs(image - before).sum(axis=-1) > 40)).sum())


def test_resample_paths_click_keeps_anchors_and_drag_orbits(driven):
    report, _ = driven
    assert report["clicked"] and report["after_generation"] == report["before_generation"] + 1
    assert report["anchors_before"] == report["anchors_after"]
    assert report["paths_seed_after"] == report["paths_seed_before"] + 1
    assert report["paths_before"] != report["paths_after"]
    assert "anchors" not in report["recomputed"] and "paths" in report["recomputed"]
    assert report["orbited"], "dragging in the viewport did not orbit the camera"
    assert Path(report["capture"]).stat().st_size > 0


def test_dragging_an_anchor_moves_it_and_replans_only_downstream(driven):
    d = driven[0]["drag"]
    assert d["grabbed"], "the press on the anchor's body did not start a drag"
    assert d["live_fit"] is not None and np.isfinite(d["live_fit"]), "no live validity while dragging"
    assert "anchors" not in d["recomputed"] and {"paths", "motion"} <= set(d["recomputed"])
    moved = np.array(d["anchor_after"][:2])
    assert np.linalg.norm(moved - d["target"][:2]) < 0.05, (moved, d["target"])
    assert abs((d["anchor_after"][2] - d["target"][2] + np.pi) % (2 * np.pi) - np.pi) < 0.03, "shift+drag yaw"
    assert d["valid"] and d["paths_before"] != d["paths_after"]
    # The ghost at the mouse is tinted green (it fits there): green pixels appear around the target.
    before, during = _image(d["before_png"]), _image(d["during_png"])
    x, y = (int(v) for v in d["target_px"])
    win = (slice(max(y - 70, 0), y + 70), slice(max(x - 70, 0), x + 70))

    def green(im):
        return int(((im[..., 1] - im[..., 0] > 40) & (im[..., 1] - im[..., 2] > 40)).sum())

    assert green(during[win]) > green(before[win]) + 40


def test_avoid_stroke_reroutes_the_path_and_shows_the_overlay(driven):
    p = driven[0]["paint"]
    assert p["cells"] > 10 and p["mode"] == "avoid"
    assert p["inside_before"] >= 3, "the stroke did not cross the chosen path"
    assert p["inside_after"] <= max(2, p["inside_before"] // 4), p
    assert p["recomputed"] == ["paths", "motion"]
    assert _new_orange(_image(p["after_png"]), _image(p["before_png"])) > 1200


def test_undo_and_redo_restore_requests_and_results_bit_identically(driven):
    u = driven[0]["undo"]
    assert u["undo_is_previous"] and u["redo_is_painted"]
    assert u["paths_undo"] == u["paths_before_paint"] and u["paths_redo"] == u["paths_after_paint"]
    assert u["recomputed_undo"] == [] and u["recomputed_redo"] == []  # the cache answered both
    assert u["history"] == 3  # run, resample paths, drag; the stroke is the current request


def test_the_history_panel_lists_every_edit_and_jumps_to_any(driven):
    h = driven[0]["history_panel"]
    assert len(h["labels"]) == 4 and h["labels"][0].startswith("run") and "painted" in h["labels"][-1], h["labels"]
    assert h["first_is_run"] and h["back_to_painted"]
    assert Path(h["capture"]).stat().st_size > 0


def test_a_body_shape_slider_runs_every_stage_on_that_body_and_the_session_keeps_it(driven):
    report, loaded = driven
    b = report["body"]
    assert b["motion_height"] == pytest.approx(0.9) and all(h == pytest.approx(0.9) for h in b["anchor_heights"])
    assert b["label"] == "body shape: height 0.90" and b["kept_masks"]
    assert loaded["body"]["height"] == pytest.approx(0.9) and loaded["motion_body"] == loaded["body"]


def test_the_trail_shows_past_poses_back_to_the_first_frame(driven):
    assert driven[0]["trail"] == {"100": 6, "10": 1}


def test_session_reopens_identically_and_bad_files_change_nothing(driven):
    report, loaded = driven
    s = report["session_check"]
    assert loaded["anchors"] == report["final"]["anchors"] and loaded["paths"] == report["final"]["paths"]
    assert loaded["camera_yaw"] == report["final"]["camera_yaw"]
    for why in ("corrupt", "version"):
        assert not s[f"{why}_opened"] and s[f"{why}_unchanged"]
        assert s[f"{why}_line"].count(". ") == 0 and "nothing was changed" in s[f"{why}_line"], s[f"{why}_line"]
    assert "version 99" in s["version_line"]
    assert Path(s["autosave"]).exists() and json.loads(Path(s["autosave"]).read_text())["version"] == 2


def test_painted_masks_go_out_to_files_and_come_back(driven):
    m = driven[0]["masks"]
    assert m["exported"] and [Path(f).name for f in m["files"]] == ["stroke.avoid.npy"]
    assert not m["wrong_imported"] and "floor grid" in m["wrong_line"] and m["wrong_line"].count(". ") == 0
    assert m["imported"] and m["same_as_painted"]


def test_export_writes_data_files_pictures_and_screenshot_button(driven):
    e = driven[0]["export"]
    assert sorted(Path(f).suffix for f in e["files"]) == [".bvh", ".gif", ".glb", ".npz", ".png"]
    assert all(Path(f).stat().st_size > 1000 for f in e["files"])
    # the pictures are rendered offline in the export thread, beside the window's own GL context
    from PIL import Image

    gif = Image.open(next(f for f in e["files"] if f.endswith(".gif")))
    assert gif.n_frames > 30 and gif.size == (480, 360)
    shot = _image(e["screenshot"])
    assert shot.shape == (SIZE[1], SIZE[0], 3)
    assert _new_orange(shot, _image(driven[0]["paint"]["before_png"])) > 1200, "the screenshot misses the mask"


def test_view_tools_and_opening_a_users_mesh_from_the_dialog(display, tmp_path):
    """F frames the selected anchor, the wheel zooms to the cursor, "plain" recolours the scene, and File >
    Open scene loads a Y-up centimetre PLY the studio has never seen, then runs the actions there."""
    import trimesh

    from core.scene.io import TO_Z_UP
    from core.scene.procedural import generate_room

    room = generate_room(100_004, "living_room")
    mesh = tmp_path / "my_room.ply"
    trimesh.Trimesh(room.vertices @ TO_Z_UP["y"] * 100.0, room.faces, process=False).export(mesh)
    np.save(tmp_path / "my_room.labels.npy", room.labels)
    out = tmp_path / "view.json"
    got = _studio(display, str(Path(__file__).resolve()), "--view", str(mesh), str(out))
    assert got.returncode == 0, (got.stdout + got.stderr)[-3000:]
    v = json.loads(out.read_text())
    assert np.linalg.norm(np.array(v["target_after_f"][:2]) - v["anchor_center"][:2]) < 0.05
    assert v["distance_after_f"] < 0.6 * v["distance_before_f"]
    assert np.linalg.norm(np.array(v["under_cursor_after_zoom"]) - v["under_cursor_before_zoom"]) < 0.05
    assert v["pitch_before_cube"] < 1.0 and v["pitch_after_cube"] > 1.55 and v["target_kept_by_cube"]
    assert v["distance_after_zoom"] < v["distance_after_f"]
    plain, semantic = _image(v["plain_png"]), _image(v["semantic_png"])
    changed = np.abs(plain - semantic).sum(-1) > 30
    assert changed.mean() > 0.05, "the plain toggle did not recolour the scene"
    assert v["dialog_closed"] and v["scene_name"] == "my_room" and v["actions"] == ["sit", "stand"]
    assert v["history"] == 0  # nothing to undo: the old scene's edits do not carry over to the new one
    assert "Y-up" in v["log"] and "centimetres" in v["log"], v["log"]
    lo, hi = room.bounds[0, :2] - 0.1, room.bounds[1, :2] + 0.1
    assert all(np.all(np.array(xy) >= lo) and np.all(np.array(xy) <= hi) for xy in v["anchors_xy"])
    opened = _viewport_region(_image(v["opened_png"]))
    assert (np.abs(opened - BACKGROUND).max(axis=-1) > 12).mean() > 0.3, "the new scene is not drawn"


def test_cli_session_refuses_a_corrupt_file_in_one_sentence(display, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    got = _studio(display, "-m", "app.cli", "studio", "--session", str(bad))
    assert got.returncode == 2 and "not a scenemotion session" in got.stderr, got.stderr[-2000:]


# --- the driven app (runs in its own process) ---------------------------------------------------------


def _drive(out: Path) -> None:
    from app.studio.app import run_studio
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene

    report: dict = {"clicked": False}

    def wait_idle(ctx, studio, generation: int) -> None:
        for _ in range(20000):  # frames; a run takes seconds
            if studio.state.generation > generation and not studio.state.busy:
                return
            ctx.yield_()
        raise RuntimeError("the pipeline run never arrived")

    def snapshot(studio) -> tuple[list, list]:
        r = studio.state.run.result
        anchors = [[float(v) for v in (*a.choice.xy, a.choice.yaw, a.choice.z)] for a in r.chosen_anchors]
        paths = [[float(v) for v in p.points.ravel()] for alts in r.paths for p in alts]
        return anchors, paths

    def test(ctx, studio) -> None:
        from imgui_bundle import imgui
        from imgui_bundle.immapp import testing

        wait_idle(ctx, studio, 0)
        report["before_generation"] = studio.state.generation
        report["paths_seed_before"] = studio.state.seeds["paths"]
        report["anchors_before"], report["paths_before"] = snapshot(studio)
        ctx.set_ref("Pipeline")
        ctx.item_click("**/Resample paths")
        report["clicked"] = not ctx.is_error()
        wait_idle(ctx, studio, report["before_generation"])
        report["after_generation"] = studio.state.generation
        report["paths_seed_after"] = studio.state.seeds["paths"]
        report["anchors_after"], report["paths_after"] = snapshot(studio)
        report["recomputed"] = list(studio.state.run.result.recomputed)
        yaw = studio.viewport.orbit.yaw
        x0, y0, w, h = studio.viewport.canvas
        corner = imgui.ImVec2(x0 + 0.08 * w, y0 + 0.9 * h)  # background: no body there to grab instead
        ctx.mouse_move_to_pos(corner)
        ctx.mouse_down(0)
        ctx.mouse_move_to_pos(imgui.ImVec2(corner.x + 80.0, corner.y))
        ctx.mouse_up(0)
        report["orbited"] = studio.viewport.orbit.yaw != yaw and not ctx.is_error()
        report["capture"] = str(out.with_suffix(".png"))
        testing.capture(ctx, report["capture"])

        _edit(ctx, studio, out, report, wait_idle, snapshot)

    run_studio(resolve_scene(DEFAULT_SCENE), "sit,stand", seed=DRIVEN_SEED, samples=2, test_function=test)
    out.write_text(json.dumps(report))


def _screen(studio, xy) -> tuple[float, float]:
    """Window pixel of the floor point xy (z = 0) in the viewport as it is now."""
    x0, y0, w, h = studio.viewport.canvas
    u, v = studio.viewport.orbit.camera().project(np.array([[xy[0], xy[1], 0.0]]), w, h)[0]
    return float(x0 + u), float(y0 + v)


def _edit(ctx, studio, out: Path, report: dict, wait_idle, snapshot) -> None:
    from imgui_bundle import imgui
    from imgui_bundle.immapp import testing

    from app.studio.editing import YAW_PER_PX, floor_point
    from app.studio.history import request_key

    state, vp = studio.state, studio.viewport
    pipeline = state.worker.pipeline

    # --- drag anchor 1 to a runner-up seat, turning it to that seat's heading with shift -----------
    vp.orbit.preset("top", vp.bounds, vp.size[0] / vp.size[1])  # the whole floor in view
    ctx.yield_(3)
    run = state.run
    anchor = run.result.chosen_anchors[0]
    start = np.asarray(anchor.choice.xy, float)
    targets = [(c.xy, c.yaw) for c in anchor.candidates] + [(a.choice.xy, a.choice.yaw) for a in run.result.anchors[0]]
    other = np.asarray(run.result.chosen_anchors[1].choice.xy, float)
    # Another seat, and one far from the stand: the path between them must stay long enough for the stroke below.
    target = next((np.asarray(xy, float), float(yaw)) for xy, yaw in targets
                  if np.linalg.norm(np.asarray(xy) - start) > 0.4 and np.linalg.norm(np.asarray(xy) - other) > 1.5
                  and np.isfinite(pipeline.anchor_fit(anchor, xy, yaw)))
    x0, y0, w, h = vp.canvas
    cam = vp.orbit.camera()
    proj = cam.project(run.anchor_vertices[0], w, h)
    grab_px = proj[np.argmin(np.linalg.norm(proj - proj.mean(axis=0), axis=1))]
    grab_xy = floor_point(cam, *grab_px, w, h)
    drop = _screen(studio, grab_xy + target[0] - start)
    d = report["drag"] = {"target": [*map(float, target[0]), target[1]], "target_px": list(_screen(studio, target[0]))}
    d["before_png"] = str(out.with_name("drag_before.png"))
    testing.capture(ctx, d["before_png"])
    d["paths_before"] = snapshot(studio)[1]
    generation, history = state.generation, len(state.history.past)
    ctx.mouse_move_to_pos(imgui.ImVec2(x0 + grab_px[0], y0 + grab_px[1]))
    ctx.mouse_down(0)
    ctx.yield_(2)
    d["grabbed"] = vp.editor.drag is not None
    turn = (target[1] - anchor.choice.yaw + np.pi) % (2 * np.pi) - np.pi
    ctx.key_down(imgui.Key.mod_shift)
    ctx.mouse_move_to_pos(imgui.ImVec2(x0 + grab_px[0] + turn / YAW_PER_PX, y0 + grab_px[1]))
    ctx.key_up(imgui.Key.mod_shift)
    ctx.mouse_move_to_pos(imgui.ImVec2(*drop))
    ctx.yield_(8)  # a few frames for the throttled validity probe and the ghost upload
    d["live_fit"] = vp.editor.drag.fit if vp.editor.drag is not None else None
    d["during_png"] = str(out.with_name("drag_during.png"))
    testing.capture(ctx, d["during_png"])
    ctx.mouse_up(0)
    wait_idle(ctx, studio, generation)
    r = state.run.result
    c = r.chosen_anchors[0].choice
    d["anchor_after"] = [float(c.xy[0]), float(c.xy[1]), float(c.yaw)]
    d["valid"], d["recomputed"] = bool(r.anchor_valid[0]), list(r.recomputed)
    d["paths_after"] = snapshot(studio)[1]
    assert len(state.history.past) == history + 1
    dragged = state.committed

    # --- paint an avoid stroke across the middle of the chosen path --------------------------------
    ctx.set_ref("Viewport")
    ctx.item_click("**/paint")
    pts = state.run.result.chosen_paths[0].points
    mid = pts[len(pts) // 2]
    tangent = pts[len(pts) // 2 + 3] - pts[len(pts) // 2 - 3]
    normal = np.array([-tangent[1], tangent[0]]) / np.linalg.norm(tangent)
    p = report["paint"] = {"mode": vp.editor.paint.mode, "before_png": str(out.with_name("paint_before.png"))}
    testing.capture(ctx, p["before_png"])
    generation = state.generation
    ctx.mouse_move_to_pos(imgui.ImVec2(*_screen(studio, mid - 0.35 * normal)))
    ctx.mouse_down(0)
    for t in np.linspace(-0.35, 0.35, 6)[1:]:
        ctx.mouse_move_to_pos(imgui.ImVec2(*_screen(studio, mid + t * normal)))
    ctx.mouse_up(0)
    ctx.item_click("**/paint")  # the tool off again: left drags orbit
    ctx.mouse_move_to_pos(imgui.ImVec2(x0 + w - 4, y0 + h - 4))  # away from the toolbar: no tooltip
    mask = state.committed.constraints[0].mask
    grid = pipeline.planning.grid

    def inside(points) -> int:
        ij = grid.cell_of(points)
        return int(mask[ij[:, 0], ij[:, 1]].sum())

    p["cells"], p["inside_before"] = int(mask.sum()), inside(pts)
    wait_idle(ctx, studio, generation)
    p["inside_after"] = inside(state.run.result.chosen_paths[0].points)
    p["recomputed"] = list(state.run.result.recomputed)
    p["after_png"] = str(out.with_name("paint_after.png"))
    testing.capture(ctx, p["after_png"])
    painted = state.committed

    # --- undo (Ctrl+Z) and redo (Ctrl+Shift+Z) ------------------------------------------------------
    u = report["undo"] = {"paths_before_paint": d["paths_after"], "paths_after_paint": snapshot(studio)[1]}
    generation = state.generation
    ctx.key_press(imgui.Key.mod_ctrl | imgui.Key.z)
    wait_idle(ctx, studio, generation)
    u["undo_is_previous"] = state.committed is dragged and request_key(state.run.request) == request_key(dragged)
    u["paths_undo"], u["recomputed_undo"] = snapshot(studio)[1], list(state.run.result.recomputed)
    generation = state.generation
    ctx.key_press(imgui.Key.mod_ctrl | imgui.Key.mod_shift | imgui.Key.z)
    wait_idle(ctx, studio, generation)
    u["redo_is_painted"] = state.committed is painted and request_key(state.run.request) == request_key(painted)
    u["paths_redo"], u["recomputed_redo"] = snapshot(studio)[1], list(state.run.result.recomputed)
    u["history"] = len(state.history.past)

    # --- the History panel: click the first step, then the last (the painted one) again -------------------
    from imgui_bundle import hello_imgui

    h = report["history_panel"] = {"labels": state.history.labels()}
    hello_imgui.get_runner_params().docking_params.focus_dockable_window("History")
    ctx.yield_(2)
    ctx.set_ref("History")
    generation = state.generation
    ctx.item_click("**/###step0")
    wait_idle(ctx, studio, generation)
    h["first_is_run"] = len(state.history.past) == 0 and request_key(state.run.request) == request_key(
        state.history.current)
    h["capture"] = str(out.with_name("history.png"))
    testing.capture(ctx, h["capture"])
    generation = state.generation
    ctx.item_click(f"**/###step{len(h['labels']) - 1}")
    wait_idle(ctx, studio, generation)
    h["back_to_painted"] = state.committed is painted
    hello_imgui.get_runner_params().docking_params.focus_dockable_window("Log")

    # --- body shape: a slider let go runs every stage on that body, one undo step ----------------------
    b = report["body"] = {}
    ctx.set_ref("Pipeline")
    ctx.item_open("**/Body shape")
    generation = state.generation
    ctx.item_input_value("**/height", 0.9)
    wait_idle(ctx, studio, generation)
    b["motion_height"] = state.run.result.motion.phenotype.height
    b["anchor_heights"] = [a.body.phenotype.height for a in state.run.result.chosen_anchors]
    b["label"] = state.history.labels()[-1]
    b["kept_masks"] = len(state.committed.constraints) == len(painted.constraints)
    painted = state.committed  # what the session steps below save and must leave unchanged

    # --- the Timeline's trail: ghosts of past poses, none older than the first frame ------------------
    ctx.set_ref("Timeline")
    ctx.item_check("**/trail")
    trail = report["trail"] = {}
    for frame in (100, 10):
        state.timeline.frame = float(frame)
        ctx.yield_(2)
        shown = {id(r) for r in vp.visible(state)}
        trail[frame] = sum(1 for n, r in vp.items.items() if n.startswith("trail/") and id(r) in shown)
    ctx.item_uncheck("**/trail")

    # --- session: save; corrupt and newer files are refused with the state unchanged ------------------
    files = studio.files
    report["session"] = str(out.with_name("session.json"))
    assert files.save(report["session"])
    anchors, paths = snapshot(studio)
    report["final"] = {"anchors": anchors, "paths": paths, "camera_yaw": vp.orbit.yaw}
    s = report["session_check"] = {}
    newer = json.loads(Path(report["session"]).read_text())
    newer["version"] = 99
    for why, text in (("corrupt", '{"format": "scenemotion-session", "version": 1, "request": {'),
                      ("version", json.dumps(newer))):
        bad = out.with_name(f"{why}.json")
        bad.write_text(text)
        s[f"{why}_opened"] = files.open(bad)
        s[f"{why}_line"] = state.log[-1]
        s[f"{why}_unchanged"] = state.committed is painted
    files.autosave = out.with_name("autosave.json")
    files.do_autosave()
    s["autosave"] = str(files.autosave)

    # --- the painted mask out to a file, cleared, and back in; a mask of another grid refused ------------
    from app.studio.history import with_constraints

    m = report["masks"] = {"exported": files.export_masks(out.with_name("stroke"))}
    m["files"] = sorted(str(f) for f in out.parent.glob("stroke.*.npy"))
    generation = state.generation
    state.commit(with_constraints(painted, ()), "cleared")
    wrong = out.with_name("wrong.avoid.npy")
    np.save(wrong, np.ones((3, 3), bool))
    m["wrong_imported"], m["wrong_line"] = files.import_mask(wrong), state.log[-1]
    m["imported"] = files.import_mask(out.with_name("stroke.avoid.npy"))
    m["same_as_painted"] = request_key(state.committed) == request_key(painted)
    wait_idle(ctx, studio, generation)

    # --- export the chosen motion and take a window screenshot -----------------------------------------
    e = report["export"] = {}
    assert files.export(out.with_name("export"), "motion", ("npz", "bvh", "glb", "png", "gif"))
    for _ in range(20000):
        if not state.jobs:
            break
        ctx.yield_()
    e["files"] = [str(f) for f in sorted(out.with_name("export").glob("motion.*"))]
    e["screenshot"] = str(files.screenshot(out.with_name("window.png")))
    ctx.yield_(3)


def _load(session: Path, out: Path) -> None:
    from app.studio.app import run_studio

    report: dict = {}

    def test(ctx, studio) -> None:
        for _ in range(20000):
            if studio.state.run is not None and not studio.state.busy:
                break
            ctx.yield_()
        ctx.yield_(2)  # the session's camera is applied once the viewport exists
        r = studio.state.run.result
        report["anchors"] = [[float(v) for v in (*a.choice.xy, a.choice.yaw, a.choice.z)] for a in r.chosen_anchors]
        report["paths"] = [[float(v) for v in p.points.ravel()] for alts in r.paths for p in alts]
        report["camera_yaw"] = studio.viewport.orbit.yaw
        report["body"] = studio.state.body.as_dict()
        report["motion_body"] = r.motion.phenotype.as_dict()

    run_studio(None, session=session, test_function=test)
    out.write_text(json.dumps(report))


def _view(mesh: Path, out: Path) -> None:
    from imgui_bundle import imgui
    from imgui_bundle.immapp import testing

    from app.studio.app import run_studio
    from app.studio.editing import floor_point
    from app.studio.viewport import VIEW_CUBE_PX
    from core.scene.builtin import resolve_scene

    report: dict = {}

    def settled(ctx, studio, ready) -> None:
        for _ in range(20000):
            if ready() and not studio.state.busy and not studio.state.jobs:
                ctx.yield_(2)
                return
            ctx.yield_()
        raise RuntimeError("the studio never settled")

    def test(ctx, studio) -> None:
        state, vp = studio.state, studio.viewport
        settled(ctx, studio, lambda: state.run is not None)
        x0, y0, w, h = vp.canvas
        # --- F frames the selected anchor ---------------------------------------------------------
        state.selected = ("anchor", 0)
        report["anchor_center"] = [float(c) for c in state.run.anchor_vertices[0].mean(0)]
        report["distance_before_f"] = vp.orbit.distance
        ctx.mouse_move_to_pos(imgui.ImVec2(x0 + w / 2, y0 + h / 2))
        ctx.key_press(imgui.Key.f)
        ctx.yield_(2)
        report["target_after_f"] = [float(c) for c in vp.orbit.target]
        report["distance_after_f"] = vp.orbit.distance
        # --- the wheel zooms to the cursor: the floor point under it stays put ------------------------
        px, py = w * 0.7, h * 0.6
        ctx.mouse_move_to_pos(imgui.ImVec2(x0 + px, y0 + py))
        report["under_cursor_before_zoom"] = [float(c) for c in floor_point(vp.orbit.camera(), px, py, w, h)]
        ctx.mouse_wheel(imgui.ImVec2(0.0, 2.0))
        ctx.yield_(2)
        report["under_cursor_after_zoom"] = [float(c) for c in floor_point(vp.orbit.camera(), px, py, w, h)]
        report["distance_after_zoom"] = vp.orbit.distance
        # --- the view cube: a click on its top face turns the camera to look straight down ---------------
        vp.orbit.preset("three_quarter", vp.bounds, w / h)
        corner = vp._cube_corner()
        report["pitch_before_cube"] = vp.orbit.pitch
        ctx.mouse_move_to_pos(imgui.ImVec2(corner.x + VIEW_CUBE_PX * 0.5, corner.y + VIEW_CUBE_PX * 0.32))
        ctx.yield_(2)
        target = [float(c) for c in vp.orbit.target]
        ctx.mouse_click(0)
        ctx.yield_(45)  # the cube eases there over 40 frames
        report["pitch_after_cube"], report["target_kept_by_cube"] = vp.orbit.pitch, target == list(vp.orbit.target)
        # --- plain shading ------------------------------------------------------------------------------
        vp.orbit.preset("three_quarter", vp.bounds, w / h)
        report["semantic_png"] = str(out.with_name("semantic.png"))
        testing.capture(ctx, report["semantic_png"])
        ctx.set_ref("Viewport")
        ctx.item_click("**/plain")
        report["plain_png"] = str(out.with_name("plain.png"))
        testing.capture(ctx, report["plain_png"])
        ctx.item_click("**/plain")
        # --- File > Open scene: type the path in the dialog's field, Enter ------------------------------
        studio.files.dialog = "scene"
        ctx.yield_(2)
        ctx.set_ref("Open scene")
        ctx.item_input_value("**/mesh##path", str(mesh))  # types it and presses Enter, which opens it
        report["dialog_closed"] = studio.files.dialog is None
        settled(ctx, studio, lambda: state.scene.name == mesh.stem and state.run is not None)
        report["scene_name"] = state.scene.name
        report["actions"] = list(state.run.request.actions)
        report["history"] = len(state.history.past)
        report["anchors_xy"] = [[float(v) for v in a.choice.xy] for a in state.run.result.chosen_anchors]
        report["log"] = " | ".join(state.log[-6:])
        report["opened_png"] = str(out.with_name("opened.png"))
        testing.capture(ctx, report["opened_png"])

    run_studio(resolve_scene("studio"), "sit,stand", samples=1, test_function=test)
    out.write_text(json.dumps(report))


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    if sys.argv[1] == "--load":
        _load(Path(sys.argv[2]), Path(sys.argv[3]))
    elif sys.argv[1] == "--view":
        _view(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        _drive(Path(sys.argv[1]))

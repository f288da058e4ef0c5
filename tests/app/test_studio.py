"""The studio in a real window under Xvfb: scripted screenshots, and one click driven by the Dear ImGui
Test Engine. Each studio runs in its own process (one GL window per process, like a user's).

Run as a script (`python tests/app/test_studio.py OUT.json`) this file is the driven app: it runs the
pipeline, clicks "Resample paths" and writes what the state held before and after to OUT.json.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SIZE = (1280, 720)
BACKGROUND = np.array([237, 240, 245])  # viewport.BACKGROUND in 8 bits
TIMEOUT = 240


def _viewport_region(image: np.ndarray) -> np.ndarray:
    """Well inside the default layout's Viewport (left panels 30 %, timeline 16 %, toolbar on top)."""
    h, w = image.shape[:2]
    return image[int(0.2 * h):int(0.75 * h), int(0.4 * w):int(0.95 * w)]


@pytest.fixture(scope="module")
def display():
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb): the studio needs a display to test.")
    read, write = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start: the studio needs a display to test.")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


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

    image = _screenshot(display, tmp_path / "run.png", "--actions", "sit,stand", "--samples", "2")
    assert image.shape == (SIZE[1], SIZE[0], 3)
    region = _viewport_region(image).astype(int)
    drawn = np.abs(region - BACKGROUND).max(axis=-1) > 12
    assert drawn.mean() > 0.3, "the viewport shows little but its clear colour"
    chosen = np.round(path_colors(2)[0] * 255).astype(int)  # paths are unlit: their colour is exact
    on_path = (np.abs(region - chosen).max(axis=-1) <= 3).sum()
    assert on_path > 300, f"only {on_path} pixels of the chosen path's colour in the viewport"
    # The body and anchors are lit skin / action colours: warm pixels with red well above blue.
    warm = ((region[..., 0] - region[..., 2]) > 60) & (region[..., 0] > 150)
    assert warm.sum() > 200


def test_resample_paths_click_keeps_anchors_and_drag_orbits(display, tmp_path):
    out = tmp_path / "drive.json"
    got = _studio(display, str(Path(__file__).resolve()), str(out))
    assert got.returncode == 0, (got.stdout + got.stderr)[-3000:]
    report = json.loads(out.read_text())
    assert report["clicked"] and report["after_generation"] == report["before_generation"] + 1
    assert report["anchors_before"] == report["anchors_after"]
    assert report["paths_seed_after"] == report["paths_seed_before"] + 1
    assert report["paths_before"] != report["paths_after"]
    assert "anchors" not in report["recomputed"] and "paths" in report["recomputed"]
    assert report["orbited"], "dragging in the viewport did not orbit the camera"
    assert Path(report["capture"]).stat().st_size > 0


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
        ctx.item_drag_with_delta("//Viewport/viewport_canvas", (80.0, 0.0))
        report["orbited"] = studio.viewport.orbit.yaw != yaw and not ctx.is_error()
        report["capture"] = str(out.with_suffix(".png"))
        testing.capture(ctx, report["capture"])

    run_studio(resolve_scene(DEFAULT_SCENE), "sit,stand", samples=2, test_function=test)
    out.write_text(json.dumps(report))


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    _drive(Path(sys.argv[1]))

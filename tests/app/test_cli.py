"""The `scenemotion` command as a user meets it: exit codes, one-sentence errors, real pictures."""

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from PIL import Image

from app.cli import main
from core.paths import ASSETS
from core.scene.builtin import BUILTINS

MOTIONS = ASSETS / "motions"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenes_lists_the_builtins(capsys):
    code, out, _ = run(capsys, "scenes", "--json")
    rows = json.loads(out)["scenes"]
    assert code == 0 and len(rows) >= 4 and {r["name"] for r in rows} == set(BUILTINS)
    assert all(r["objects"] > 3 and r["seats"] >= 1 for r in rows)
    code, out, _ = run(capsys, "scenes")
    assert code == 0 and all(name in out for name in BUILTINS)


@pytest.mark.parametrize("name", list(BUILTINS))
def test_render_every_builtin_scene(capsys, tmp_path, name):
    out = tmp_path / f"{name}.png"
    code, stdout, _ = run(capsys, "render", "--scene", name, "--size", "480x360", "--out", str(out))
    img = np.asarray(Image.open(out))
    assert code == 0 and img.shape == (360, 480, 3)
    assert (img < 245).any(axis=-1).mean() > 0.25  # the room fills a good part of the white frame


def test_render_grid_shows_walkable_and_blocked(capsys, tmp_path):
    out = tmp_path / "grid.png"
    assert run(capsys, "render", "--scene", "studio", "--show", "grid", "--size", "480x360", "--out", str(out))[0] == 0
    img = np.asarray(Image.open(out)).astype(int)
    greenish = (img[..., 1] > img[..., 0] + 30) & (img[..., 1] > img[..., 2] + 30)
    reddish = (img[..., 0] > img[..., 1] + 40) & (img[..., 0] > img[..., 2] + 40)
    assert greenish.mean() > 0.1 and reddish.mean() > 0.03


@pytest.mark.parametrize("pose", ["tpose", "sit", "lie"])
def test_render_body(capsys, tmp_path, pose):
    out = tmp_path / f"{pose}.png"
    assert run(capsys, "render", "--show", "body", "--pose", pose, "--size", "320x240", "--out", str(out))[0] == 0
    assert Image.open(out).size == (320, 240)


def _nan_mesh(path):
    m = trimesh.creation.box(extents=(4, 4, 0.1))
    v = m.vertices.copy()
    v[0, 0] = np.nan
    return _exported(path, trimesh.Trimesh(v, m.faces, process=False))


def _written(path, data: bytes) -> str:
    path.write_bytes(data)
    return str(path)


def _exported(path, mesh) -> str:
    mesh.export(path)
    return str(path)


BAD_INPUTS = {
    "missing file": lambda d: str(d / "nowhere.ply"),
    "empty file": lambda d: _written(d / "empty.ply", b""),
    "not a mesh": lambda d: _written(d / "notes.obj", b"this is not a mesh\n"),
    "NaN vertices": lambda d: _nan_mesh(d / "nan.ply"),
    "no floor": lambda d: _exported(d / "ball.ply", trimesh.creation.icosphere()),
    "unknown scene": lambda d: "atlantis",
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_scene_input_exits_2_with_one_sentence(capsys, tmp_path, case):
    spec = BAD_INPUTS[case](tmp_path)
    code, _, err = run(capsys, "render", "--scene", spec, "--out", str(tmp_path / "x.png"))
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.startswith("scenemotion:")]
    assert len(lines) == 1 and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("argv", [
    ["render", "--size", "big", "--out", "x.png"],
    ["render", "--out", "picture.jpg"],
    ["render", "--show", "body", "--pose", "cartwheel", "--out", "x.png"],
])
def test_bad_parameters_exit_2(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2 and err.startswith("scenemotion:") and err.count("\n") == 1


def test_console_script_runs_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "app.cli", "render", "--scene", "atlantis", "--out",
                           str(tmp_path / "x.png")], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "atlantis" in proc.stderr


def test_core_imports_no_gl_or_gui():
    code = ("import sys, pkgutil, importlib, core\n"
            "for m in pkgutil.walk_packages(core.__path__, 'core.'):\n"
            "    importlib.import_module(m.name)\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('moderngl', 'imgui_bundle', 'glfw', 'app', 'OpenGL')]\n"
            "print(','.join(bad))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""


def test_data_poses_writes_npz_and_card(capsys, tmp_path):
    code, out, _ = run(capsys, "data", "poses", "--count", "5", "--seed", "3", "--out", str(tmp_path))
    card = json.loads((tmp_path / "poses_train.json").read_text())
    assert code == 0 and out.strip().endswith("poses_train.json")
    assert card["count"] == 5 and card["seed"] == 3 and "sit" in card["action_table"]
    with np.load(tmp_path / "poses_train.npz") as z:
        assert z["rotations"].shape == (5, 22, 3) and len(z["action"]) == 5


def test_data_rejects_bad_count(capsys, tmp_path):
    code, _, err = run(capsys, "data", "poses", "--count", "-3", "--out", str(tmp_path))
    assert code == 2 and "--count" in err


def test_render_motion_sheet_of_a_shipped_clip(capsys, tmp_path):
    out = tmp_path / "walk.png"
    code, stdout, _ = run(capsys, "render", "--show", "motion", "--motion", str(MOTIONS / "walk.npz"),
                          "--out", str(out))
    assert code == 0 and out.exists() and "contact sheet" in stdout
    code, _, err = run(capsys, "render", "--show", "motion", "--out", str(out))
    assert code == 2 and "--motion" in err


def test_train_pose_quick_writes_a_checkpoint(capsys, tmp_path):
    code, out, _ = run(capsys, "train", "pose", "--quick", "--out", str(tmp_path))
    assert code == 0 and (tmp_path / "pose_cvae.pt").exists() and (tmp_path / "manifest.json").exists()
    assert "final loss" in out


def test_render_anchors_end_to_end(capsys, tmp_path):
    out = tmp_path / "anchors.png"
    code, _, err = run(capsys, "render", "--scene", "bedroom", "--show", "anchors", "--actions", "sit,stand",
                       "--size", "320x240", "--out", str(out))
    assert code == 0 and out.exists(), err
    code, _, err = run(capsys, "render", "--scene", "bedroom", "--show", "anchors", "--actions", "sit,fly",
                       "--out", str(out))
    assert code == 2 and "fly" in err


def test_render_paths_between_anchors_and_given_points(capsys, tmp_path):
    out = tmp_path / "paths.png"
    code, _, err = run(capsys, "render", "--scene", "studio", "--show", "paths", "--samples", "3", "--size",
                       "320x240", "--out", str(out))
    assert code == 0 and out.exists(), err
    code, _, err = run(capsys, "render", "--scene", "studio", "--show", "paths", "--samples", "2", "--from",
                       "0.5,3.1", "--to", "4.7,0.6", "--size", "320x240", "--out", str(out))
    assert code == 0, err
    for bad, what in ((["--from", "1.0,1.0"], "--to"), (["--from", "x", "--to", "1,1"], "--from"),
                      (["--samples", "0"], "--samples")):
        code, _, err = run(capsys, "render", "--scene", "studio", "--show", "paths", *bad, "--out", str(out))
        assert code == 2 and what in err and "Traceback" not in err


def test_train_mapper_quick_and_eval_table_2_json(capsys, tmp_path):
    code, out, err = run(capsys, "train", "mapper", "--quick", "--out", str(tmp_path))
    assert code == 0 and (tmp_path / "neural_mapper.pt").exists(), err
    code, out, err = run(capsys, "eval", "--table", "2", "--scenes", "1", "--samples", "2", "--json")
    assert code == 0, err
    table = json.loads(out)
    assert table["rows"]["Standard"][0] == 0 and "Neural Mapper" in table["rows"]


def test_train_all_lanes_cover_every_model_once():
    from app.cli import TRAIN_LANES, TRAINERS

    names = [n for lane in TRAIN_LANES for n in lane]
    assert sorted(names) == sorted(TRAINERS) and len(names) == len(set(names))

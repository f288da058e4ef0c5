"""`scenemotion synth`: K motions exported with previews and provenance; bad input leaves the folder untouched."""

import json

import numpy as np
import pytest

from app.cli import main
from core.data.motion import load_motion
from core.export.amass import load_amass


@pytest.fixture(scope="module")
def synthesised(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "two"
    code = main(["synth", "--scene", "studio", "--actions", "sit,stand", "--samples", "2", "--seed", "3",
                 "--out", str(out)])
    return code, out


def test_synth_writes_every_format_for_every_sample(synthesised):
    code, out = synthesised
    assert code == 0
    for k in range(2):
        for ext in ("npz", "bvh", "glb", "png", "gif"):
            assert (out / f"motion_{k:02d}.{ext}").stat().st_size > 0
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["actions"] == ["sit", "stand"] and prov["samples"] == 2 and len(prov["motions"]) == 2
    assert "pose_cvae.pt" in prov["models"]
    assert prov["body"]["phenotype"]["height"] == 0.5
    for m in prov["motions"]:  # every frame's fit is on record
        fit = m["scene_fit"]
        assert fit["frames_scored"] == m["frames"] and 0.0 <= fit["worst_non_collision"] <= 1.0
        assert 0 <= fit["frames_inside"] + fit["frames_floating"] <= m["frames"]
        assert fit["max_sink_m"] >= 0.0 and fit["max_float_m"] >= 0.0
        quality = m["quality"]  # the motion-quality report, the same as core.metrics.motion_quality's
        assert quality["frames"] == m["frames"] and quality["spins"] == 0 and quality["teleports"] == 0
        assert quality["feet_under_m"]["max"] <= 0.03 and isinstance(quality["failures"], list)


def test_the_samples_differ_and_reimport(synthesised):
    _, out = synthesised
    a, b = (load_amass(out / f"motion_{k:02d}.npz") for k in range(2))
    assert np.isfinite(a.trans).all() and a.rotations.shape[1:] == (22, 3)
    assert not np.allclose(a.trans[0], b.trans[0])  # their own anchors
    assert len(load_motion(out / "motion_00.npz")) == len(a)


@pytest.mark.parametrize("argv, says", [
    (["--actions", "sit,dance"], "give a comma-separated list"),
    (["--actions", "sit", "--samples", "0"], "at least 1"),
    (["--actions", "sit,stand", "--avoid", "1,2,3"], "rectangles"),
    (["--actions", "sit", "--body-shape", "height=1.5"], "--body-shape"),
])
def test_bad_input_is_one_sentence_and_writes_nothing(capsys, tmp_path, argv, says):
    out = tmp_path / "nothing"
    code = main(["synth", "--scene", "studio", *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and says in err and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_an_out_that_is_a_file_is_refused(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["synth", "--scene", "studio", "--actions", "sit", "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_synth_on_a_users_y_up_centimetre_mesh(capsys, tmp_path):
    import trimesh

    from core.scene.io import TO_Z_UP
    from core.scene.procedural import generate_room

    room = generate_room(100_004, "living_room")
    mesh = tmp_path / "my_room.ply"
    trimesh.Trimesh(room.vertices @ TO_Z_UP["y"] * 100.0, room.faces, process=False).export(mesh)
    np.save(tmp_path / "my_room.labels.npy", room.labels)  # the per-vertex classes a user's scan would carry
    out = tmp_path / "mine"
    code = main(["synth", "--scene", str(mesh), "--actions", "sit,stand", "--no-optimise", "--out", str(out)])
    _, err = capsys.readouterr()
    assert code == 0 and "Y-up" in err and "centimetres" in err
    prov = json.loads((out / "provenance.json").read_text())
    sit = prov["motions"][0]["anchors"][0]
    lo, hi = room.bounds[0, :2], room.bounds[1, :2]
    assert np.all(np.array(sit["xy"]) >= lo - 0.1) and np.all(np.array(sit["xy"]) <= hi + 0.1)
    assert (out / "motion_00.glb").stat().st_size > 0


def test_synthesised_bodies_stay_out_of_the_scene(synthesised):
    from core.anchors.placement import PlacementScene
    from core.metrics.scene_fit import FIT_BOUND, NON_COLLISION_BOUND, scene_fit
    from core.scene.builtin import resolve_scene

    _, out = synthesised  # post-optimised, synth's default
    sdf = PlacementScene.build(resolve_scene("studio")).sdf
    for k in range(2):
        fit = scene_fit(load_amass(out / f"motion_{k:02d}.npz"), sdf, step=1)
        assert fit.worst_non_collision >= NON_COLLISION_BOUND, k
        assert fit.max_float <= FIT_BOUND and fit.max_sink <= FIT_BOUND, (k, fit.max_float, fit.max_sink)

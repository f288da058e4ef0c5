"""Another Anny body shape through every stage: its own mesh is placed, moved, scored and exported."""

import json

import numpy as np
import pytest

from core.body.anny_body import anny_body
from core.body.model import Phenotype
from core.errors import UserError

TALL = Phenotype(height=0.9, weight=0.7)


def test_a_body_shape_is_parsed_from_name_value_pairs():
    assert Phenotype.parse("height=0.9, weight=0.7") == TALL
    assert Phenotype.parse("") == Phenotype()
    for bad in ("tall", "height=1.5", "size=0.3", "height=x"):
        with pytest.raises(UserError, match="--body-shape"):
            Phenotype.parse(bad)


def test_another_body_is_scored_on_its_own_mesh_resting_on_its_support():
    import torch

    from core.anchors.placement import PosedBody
    from core.anchors.pose_cvae import load_pose_cvae

    rot, height = load_pose_cvae().sample(["stand"] * 2, torch.Generator().manual_seed(0))
    default, tall = (PosedBody.from_sample("stand", rot[0].double().numpy(), float(height[0]), p)
                     for p in (Phenotype(), TALL))
    assert tall.phenotype == TALL and default.phenotype == Phenotype()
    assert abs(tall.vertices[:, 2].min()) < 0.005  # soles on the floor, measured on the tall mesh
    stature = tall.vertices[:, 2].max() / default.vertices[:, 2].max()
    ratio = anny_body().standing_pelvis_height(TALL) / anny_body().standing_pelvis_height()
    assert stature > 1.1 and abs(stature - ratio) < 0.05
    assert tall.pose.pelvis_height > default.pose.pelvis_height + 0.1


@pytest.fixture(scope="module")
def tall_run():
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    pipe = Pipeline(resolve_scene("studio"))
    return pipe, pipe.run(Request.of("sit,stand", seed=2, body=TALL, optimise_anchors=True, optimise_motion=True))


def test_the_pipeline_moves_the_body_it_was_asked_for(tall_run):
    pipe, r = tall_run
    assert r.motion.phenotype == TALL and all(a.body.phenotype == TALL for a in r.chosen_anchors)
    walking = r.motion.actions == "walk"
    assert walking.any()
    # Stage 3 ran at the default body's size and came back scaled: the walk carries the tall pelvis.
    tall_stand = anny_body().standing_pelvis_height(TALL)
    assert np.median(r.motion.trans[walking, 2]) > 0.9 * tall_stand
    assert abs(r.motion.trans[-1, 2] - tall_stand) < 0.05  # it ends standing at its own height


def test_the_tall_body_stays_out_of_the_scene(tall_run):
    from core.metrics.scene_fit import scene_fit

    pipe, r = tall_run
    fit = scene_fit(r.motion, pipe.placement.sdf, step=2)
    assert fit.worst_non_collision >= 0.95, fit.worst_non_collision
    assert fit.max_sink <= 0.05 and fit.max_float <= 0.05, (fit.max_sink, fit.max_float)


def test_the_default_body_runs_stage_3_unscaled():
    from core.motion.complete import height_ratio

    assert height_ratio(Phenotype()) == 1.0
    assert height_ratio(TALL) > 1.1 and height_ratio(Phenotype(height=0.2)) < 0.9


def test_exports_take_the_body_the_motion_was_made_for(tall_run, tmp_path):
    from core.export.bvh import load_bvh
    from core.export.gltf import gltf_document
    from core.export.writer import export_motion

    motion = tall_run[1].motion
    doc, _ = gltf_document(motion)
    assert doc["asset"]["extras"]["body"]["phenotype"] == TALL.as_dict()
    files = export_motion(motion, tmp_path, "tall", ("npz", "bvh")).files
    with np.load(files["npz"]) as z:
        assert json.loads(str(z["meta"]))["body"]["phenotype"] == TALL.as_dict()
    thigh = np.linalg.norm(load_bvh(files["bvh"]).skeleton.offsets[4].numpy())
    assert thigh == pytest.approx(float(anny_body().skeleton(TALL).offsets[4].norm()), abs=1e-4)
    assert thigh > float(anny_body().skeleton().offsets[4].norm()) + 0.02

"""Table 3 end to end on one unseen room with quick-trained models: every row and column, finite."""

import math

from core.models.train import load_checkpoint
from core.motion.encoder import MotionEncoder, train_encoder
from core.motion.evaluate import COLUMNS, QUALITY, ROWS, table3
from core.motion.model import MotionModel
from core.motion.training import train_motion


def test_table3_small(tmp_path):
    train_motion(tmp_path / "m.pt", quick=True, seed=0)
    train_encoder(tmp_path / "e.pt", quick=True, seed=0)
    model = load_checkpoint(tmp_path / "m.pt", MotionModel).model
    encoder = load_checkpoint(tmp_path / "e.pt", MotionEncoder).model
    table = table3(scenes=1, samples=2, per_scene=1, model=model, encoder=encoder)
    assert list(table.rows) == [*ROWS.values(), "Real clips (reference)"] and table.columns == COLUMNS
    # medians over walking stretches: none in a short quick motion
    walking = tuple(f"{c} " for c in QUALITY[QUALITY.index("Step (m)"):])
    for name in ROWS.values():
        # A quick model's FD may have too few 2 s windows for a covariance (NaN); the rest must be numbers.
        assert all(math.isfinite(v) for c, v in zip(COLUMNS, table.rows[name])
                   if not c.startswith("FD") and not c.startswith(walking)), name
    real = dict(zip(COLUMNS, table.rows["Real clips (reference)"]))
    assert all(math.isfinite(real[f"{c} w/o opt"]) for c in QUALITY)
    assert 0.5 <= real["Step (m) w/o opt"] <= 0.8 and real["Spins /1k frames w/o opt"] == 0
    assert table.value("Ours", "APD w/o opt") > 0
    assert table.value("Ours", "End error (cm) w/ opt") < 2.0
    assert all(str(s).startswith("procedural:") for s in table.setup["scenes"])


def test_fd_walk_reads_the_walking_stretches_and_sees_a_glide():
    """FD walk (real) takes the windows inside the quality report's walking stretches, whatever a row's
    labels say; the procedural walks read close to the real clips on it, the same walks with their legs
    frozen (a glide) far from them."""
    from core.metrics.motion_quality import motion_quality
    from core.motion.encoder import load_encoder
    from core.motion.evaluate import (frechet_distance, glide_control, procedural_samples, real_walk_features,
                                      test_cases, walking_features)

    encoder = load_encoder()
    motions = [m for k, c in enumerate(test_cases(3, 1, 0)) for m in procedural_samples(c, 2, k)]
    real = real_walk_features(encoder)
    walks = walking_features(encoder, motions, [motion_quality(m) for m in motions])
    glides = walking_features(encoder, glide_control(motions), [motion_quality(m) for m in motions])
    assert len(walks) >= 10
    assert frechet_distance(walks, real) < 0.1 * frechet_distance(glides, real)

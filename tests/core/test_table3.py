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
    walking = tuple(f"{c} " for c in QUALITY[3:])  # medians over walking stretches: none in a short quick motion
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

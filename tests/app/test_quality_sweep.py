"""`scenemotion eval --table quality`: synth's motions on built-in scenes read by the motion-quality report."""

import math

from app.quality_sweep import COLUMNS, quality_table


def test_one_scene_one_seed_beside_the_real_clips():
    table = quality_table(scenes=1, samples=1, seed=5)
    assert list(table.rows) == ["studio", "all scenes", "real clips (reference)"] and table.columns == COLUMNS
    studio = dict(zip(COLUMNS, table.rows["studio"]))
    assert studio["motions"] == 1 and studio["frames"] > 300
    assert studio["spins"] == 0 and studio["teleports"] == 0 and studio["feet under, worst (cm)"] <= 3.0
    assert table.rows["all scenes"] == table.rows["studio"]
    real = dict(zip(COLUMNS, table.rows["real clips (reference)"]))
    assert real["walks"] == 2 and 0.5 <= real["step (m) median"] <= 0.8 and real["spins"] == 0
    assert real["walks planted < 95 %"] == 0 and real["walks facing > 25 deg"] == 0
    assert 0 <= studio["walks planted < 95 %"] <= studio["walks"] and studio["planted (%) median"] <= 100
    assert math.isfinite(real["get-up / lie-down (s) longest"])
    assert "seeds 5-5" in table.notes[0]

"""The paper's Table 2 on unseen rooms (core/planning/evaluate.py), at a size a test can afford:
the rows and columns, Standard's zero diversity, sampled methods' non-zero diversity, and no
collisions anywhere."""

import numpy as np
import pytest

from core.planning.evaluate import COLUMNS, FRACTION_NAMES, table2


@pytest.fixture(scope="module")
def table():
    return table2(scenes=1, samples=6, seed=0)


def test_rows_and_columns(table):
    assert {"Standard", "Random Noise", "Shared Noise", "Neural Mapper"} <= set(table.rows)
    assert table.columns == COLUMNS and all(len(v) == len(COLUMNS) for v in table.rows.values())
    assert table.setup["samples"] == 6 and table.setup["scenes"] == 1
    assert all(s >= 100_000 for s in table.setup["room_seeds"])  # test seeds only


def test_standard_is_deterministic_and_sampled_methods_diverse(table):
    std = [f"STD {f}" for f in FRACTION_NAMES]
    assert all(table.value("Standard", c) == 0 for c in std)
    assert all(table.value("Neural Mapper", c) > 0 for c in std)


def test_no_path_collides_and_naturalness_is_finite(table):
    for row in table.rows:
        assert table.value(row, "collisions") == 0
        assert table.value(row, "length ratio") >= 1.0 - 1e-6
        assert np.isfinite(table.value(row, "turning (rad/m)")) and table.value(row, "clearance (m)") > 0


def test_same_seed_same_table(table):
    again = table2(scenes=1, samples=6, seed=0)
    assert again.rows.keys() == table.rows.keys()
    for row in table.rows:  # NaN (the human row's own human distance) equals NaN here
        np.testing.assert_array_equal(again.rows[row], table.rows[row])


def test_noise_sweep_runs_on_train_rooms_only():
    from core.planning.evaluate import noise_sweep

    sweep = noise_sweep(weights=(2.0, 32.0), rooms=1, samples=4)
    assert {"Random Noise (w = 2)", "Random Noise (w = 32)", "Neural Mapper"} <= set(sweep.rows)
    assert all(sweep.value(row, "collisions") == 0 for row in sweep.rows)
    assert sweep.setup["weights"] == [2.0, 32.0]


def test_noise_baselines_plan_at_the_noise_weight(table):
    from core.planning.evaluate import NOISE_WEIGHT

    assert table.setup["methods"]["Random Noise"]["weight"] == NOISE_WEIGHT
    assert table.setup["methods"]["Neural Mapper"]["weight"] == table.setup["weight"]

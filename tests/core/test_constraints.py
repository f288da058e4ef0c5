"""core.planning.constraints: block cells are never entered, avoided ones are walked round when a detour exists."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import UserError
from core.planning.astar import Unreachable, astar
from core.planning.constraints import Constraint, apply_constraints, avoid_moves, avoid_weight, union
from core.planning.planner import DEFAULT_WEIGHT


def two_corridors():
    """A 24 x 40 floor with a block in the middle: a short way along the top, a long one along the bottom."""
    walk = np.ones((24, 40), bool)
    walk[4:18, 12:29] = False
    avoid = np.zeros_like(walk)
    avoid[0:4, 19:22] = True  # across the top corridor
    return walk, avoid, (6, 3), (6, 36)


def plan(walk, start, goal, feasibility, weight, constraints):
    walk_c, feas = apply_constraints(walk, feasibility, constraints)
    av = union(walk.shape, constraints, "avoid")
    return astar(walk_c, start, goal, feas, weight, avoid=av if av.any() else None, avoid_weight=avoid_weight(weight))


def test_block_cells_are_never_entered():
    rng = np.random.default_rng(0)
    planned = 0
    for _ in range(20):
        walk = rng.random((20, 25)) < 0.85
        block = rng.random((20, 25)) < 0.1
        walk_c, _ = apply_constraints(walk, None, [Constraint(block, "block")])
        assert not walk_c[block].any() and np.array_equal(walk_c, walk & ~block)
        free = np.argwhere(walk_c)
        start, goal = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
        try:
            path = astar(walk_c, start, goal, rng.random((20, 25, 8)).astype(np.float32))
        except Unreachable:
            continue
        planned += 1
        assert not block[path.cells[:, 0], path.cells[:, 1]].any()
    assert planned >= 10


@pytest.mark.parametrize("weight", [DEFAULT_WEIGHT, 3.0])
def test_avoid_region_is_walked_round_with_noisy_feasibility(weight):
    walk, avoid, start, goal = two_corridors()
    rng = np.random.default_rng(1)
    constraints = [Constraint(avoid, "avoid")]
    standard = plan(walk, start, goal, None, weight, ())
    assert avoid[standard.cells[:, 0], standard.cells[:, 1]].any()  # the direct route crosses it
    kept_off = 0
    for _ in range(40):
        feas = rng.random((*walk.shape, 8)).astype(np.float32)
        path = plan(walk, start, goal, feas, weight, constraints)
        kept_off += not avoid[path.cells[:, 0], path.cells[:, 1]].any()
    assert kept_off >= 0.95 * 40


def test_avoid_region_is_crossed_where_there_is_no_other_way():
    walk, avoid, start, goal = two_corridors()
    walk[18:, 20] = False  # close the long way round
    path = plan(walk, start, goal, None, DEFAULT_WEIGHT, [Constraint(avoid, "avoid")])
    assert avoid[path.cells[:, 0], path.cells[:, 1]].sum() == 3  # straight across the 3-cell band


def test_avoid_sets_m_to_zero_and_leaves_inputs_alone():
    walk = np.ones((6, 6), bool)
    avoid = np.zeros((6, 6), bool)
    avoid[2, 3] = True
    feas = np.full((6, 6, 8), 0.7, np.float32)
    walk_c, out = apply_constraints(walk, feas, [Constraint(avoid, "avoid")])
    assert np.array_equal(walk_c, walk) and (feas == np.float32(0.7)).all()
    assert out[2, 2, 4] == 0.0 and out[1, 2, 7] == 0.0  # moves into (2, 3) from its left and upper left
    assert out[2, 3, 4] == np.float32(0.7)  # moves out of it are not penalised
    assert (out == 0).sum() == 8
    _, default = apply_constraints(walk, None, [Constraint(avoid, "avoid")])
    assert default.shape == (6, 6, 8) and (default == 0).sum() == 8 and default.max() == 1.0
    assert apply_constraints(walk, feas, [])[1] is feas


def test_a_diagonal_avoid_line_cannot_be_slipped_through():
    line = np.eye(5, dtype=bool)
    moves = avoid_moves(line)
    assert moves[1, 0, 2]  # (1, 0) -> (0, 1) squeezes between (0, 0) and (1, 1)
    walk = np.ones((5, 5), bool)
    path = plan(walk, (4, 0), (0, 4), None, 1.0, [Constraint(line, "avoid")])
    assert path.cost >= avoid_weight(1.0)


def test_bad_constraints_are_user_errors():
    walk = np.ones((4, 4), bool)
    with pytest.raises(UserError, match="covers all the walkable floor"):
        apply_constraints(walk, None, [Constraint(np.ones((4, 4), bool), "block")])
    with pytest.raises(UserError, match="does not match the floor grid"):
        apply_constraints(walk, None, [Constraint(np.ones((3, 4), bool), "block")])
    with pytest.raises(UserError, match="not one of block, avoid"):
        Constraint(np.ones((4, 4), bool), "forbid")

"""The certificate of anytime runs: the pairwise lower bound never passes the optimum, and the
proven bound it gives is tighter than ``sum_of_loss / soc_lb`` where agents must give way."""

from __future__ import annotations

import numpy as np
import pytest

import lmstar
from lmstar import _lmstar
from tests.helpers import assert_valid, brute_force_sum_of_loss


def _tiny_instances(seed: int, count: int):
    rng = np.random.default_rng(seed)
    made = 0
    while made < count:
        grid = rng.random((3, 4)) > 0.15
        free = np.argwhere(grid)
        n = int(rng.integers(2, 4))
        if len(free) < 2 * n:
            continue
        pick = rng.choice(len(free), size=2 * n, replace=False)
        cells = [tuple(map(int, free[i])) for i in pick]
        try:
            lb = _lmstar.lower_bound(grid, cells[:n], cells[n:])
        except lmstar.InvalidInputError:  # a goal its agent cannot reach
            continue
        made += 1
        yield grid, cells[:n], cells[n:], lb


def test_the_pairwise_bound_never_passes_the_brute_force_optimum():
    raised = 0
    for grid, starts, goals, lb in _tiny_instances(5, 40):
        best = brute_force_sum_of_loss(grid, starts, goals)
        assert lb["complete"] and lb["value"] >= lb["pairs_value"] >= lb["soc_lb"]
        if best is not None:
            assert lb["value"] <= best, (starts, goals, lb)
        raised += lb["value"] > lb["soc_lb"]
    assert raised > 3, "agents that must give way raise the bound"


def test_three_agents_through_one_corridor_gain_more_as_a_group_than_as_a_pair():
    # A one-wide corridor with a bay at its middle; agents 0 and 1 swap ends and agent 2 crosses
    # from the bay to the corridor: the best matching holds one pair, the group all three.
    grid = np.array([[True, True, True, True, True], [False, False, True, False, False]])
    starts, goals = [(0, 0), (0, 4), (1, 2)], [(0, 4), (0, 0), (0, 3)]
    lb = _lmstar.lower_bound(grid, starts, goals)
    best = brute_force_sum_of_loss(grid, starts, goals)
    # The bay serves one agent at a time: the pair bound is 13, the three together the optimum.
    assert lb["complete"] and lb["pairs_value"] == 13 and lb["groups"] == 1
    assert lb["value"] == best == 25


@pytest.mark.parametrize("planner", ["odrmstar", "lacam"])
def test_an_anytime_proven_bound_is_never_below_the_true_ratio(planner):
    for grid, starts, goals, _ in _tiny_instances(9, 15):
        best = brute_force_sum_of_loss(grid, starts, goals)
        r = lmstar.solve(grid, starts, goals, planner=planner, anytime=True, time_limit=10)
        if best is None:
            assert r.status == "infeasible"
            continue
        assert_valid(grid, starts, goals, r)
        assert r.soc_lb <= r.lower_bound <= best
        assert r.proven_bound >= r.sum_of_loss / best - 1e-12
        assert all(b >= c / best - 1e-12 for _, c, b in r.improvements)


def test_the_certificate_is_tighter_than_the_distances_on_a_shipped_map(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 40)
    r = lmstar.solve(grid, starts, goals, anytime=True, time_limit=3)
    assert_valid(grid, starts, goals, r)
    assert r.lower_bound > r.soc_lb
    assert r.proven_bound < r.sum_of_loss / r.soc_lb
    assert r.proven_bound == pytest.approx(min(b for _, _, b in r.improvements))
    # A one-shot run carries the distances (or its own cost, once proven optimal) as its bound.
    once = lmstar.solve(grid, starts, goals, inflation=10)
    assert once.lower_bound == once.soc_lb
    small = lmstar.solve(grid, starts[:5], goals[:5])
    assert small.proven_bound == 1.0 and small.lower_bound == small.sum_of_loss

"""planner="lacam" (LaCAM*) through the Python API: valid, optimal when it says so, seeded,
anytime, and its errors."""

from __future__ import annotations

import numpy as np
import pytest

import lmstar
from tests.helpers import assert_valid, brute_force_sum_of_loss, grid_from_rows


def _random_instance(rng: np.random.Generator, h: int, w: int, n: int):
    grid = rng.random((h, w)) > 0.2
    free = np.argwhere(grid)
    if len(free) < 2 * n:
        return None
    pick = rng.choice(len(free), size=2 * n, replace=False)
    cells = [tuple(map(int, free[i])) for i in pick]
    return grid, cells[:n], cells[n:]


def test_first_solution_is_valid_on_a_shipped_map(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 150)
    r = lmstar.solve(grid, starts, goals, planner="lacam", time_limit=30)
    assert r.planner == "lacam" and r.policy == "optimal" and not r.anytime
    assert_valid(grid, starts, goals, r)
    assert r.expanded >= 1 and r.generated >= 1
    assert r.proven_bound == pytest.approx(r.sum_of_loss / r.soc_lb) or r.proven_bound == 1.0


def test_anytime_reaches_and_proves_the_optimum_on_tiny_instances():
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 25:
        inst = _random_instance(rng, 3, 4, int(rng.integers(2, 4)))
        if inst is None:
            continue
        grid, starts, goals = inst
        best = brute_force_sum_of_loss(grid, starts, goals)
        try:
            r = lmstar.solve(grid, starts, goals, planner="lacam", anytime=True, time_limit=20)
        except lmstar.InvalidInputError as e:  # a goal its agent cannot reach is bad input
            assert "unreachable" in str(e) and best is None
            continue
        if best is None:
            assert r.status == "infeasible" and r.paths == [], (starts, goals, r.status)
        else:
            costs = assert_valid(grid, starts, goals, r)
            assert costs["sum_of_loss"] == best, (starts, goals)
            assert r.proven_bound == 1.0
            # The improvements fall, end at the answer, and each bound is at least its true ratio.
            costs_seen = [c for _, c, _ in r.improvements]
            assert costs_seen == sorted(costs_seen, reverse=True) and costs_seen[-1] == best
            assert all(b >= best / r.soc_lb - 1e-12 for _, _, b in r.improvements[:-1])
        checked += 1


def test_infeasible_instance_is_reported_infeasible():
    grid = grid_from_rows(["..."])  # a corridor: two agents cannot pass each other
    r = lmstar.solve(grid, [(0, 0), (0, 2)], [(0, 2), (0, 0)], planner="lacam", anytime=True)
    assert r.status == "infeasible" and r.paths == []


def test_same_seed_same_solution_and_seeds_differ_somewhere(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 200)
    runs = [lmstar.solve(grid, starts, goals, planner="lacam", seed=s, time_limit=30) for s in (0, 0, 1, 2)]
    assert runs[0].paths == runs[1].paths
    for r in runs:
        assert_valid(grid, starts, goals, r)
    assert any(r.paths != runs[0].paths for r in runs[2:])


def test_anytime_improves_within_the_time_limit(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 100)
    first = lmstar.solve(grid, starts, goals, planner="lacam")
    r = lmstar.solve(grid, starts, goals, planner="lacam", anytime=True, time_limit=2.0)
    assert r.anytime and r.solved
    assert_valid(grid, starts, goals, r)
    # (Its first solution is its own: the spread pre-pass and Monte-Carlo generation.)
    costs = [c for _, c, _ in r.improvements]
    assert costs and all(b <= a for a, b in zip(costs, costs[1:]))  # (the last: the bound tightens)
    assert r.sum_of_loss == costs[-1] < first.sum_of_loss
    assert r.runtime_s < 10


@pytest.mark.parametrize("policy", ["paths", "avoid"])
def test_a_native_policy_as_pibt_order(shipped_random, policy):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 100)
    r = lmstar.solve(grid, starts, goals, planner="lacam", policy=policy)
    assert r.policy == policy
    assert_valid(grid, starts, goals, r)


@pytest.mark.parametrize("mode", ["free", "tie-break"])
def test_the_learned_model_as_pibts_order(shipped_random, mode):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 150)
    opts = lmstar.PolicyOptions(policy_mode=mode)
    r = lmstar.solve(grid, starts, goals, planner="lacam", policy="model", options=opts, time_limit=30)
    assert r.policy == "model" and r.options.policy_mode == mode and r.options.base_policy == "optimal"
    assert_valid(grid, starts, goals, r)
    assert r.predictions > 0 and 0 < r.policy_asked <= r.policy_queries
    again = lmstar.solve(grid, starts, goals, planner="lacam", policy="model", options=opts, time_limit=30)
    assert again.paths == r.paths and again.expanded == r.expanded


def test_a_callable_as_pibts_order_is_asked_and_stays_complete():
    """A callable that always answers "wait" cannot stop LaCAM*: stuck agents take the distance
    order, and the anytime refinement still proves the brute-force optimum."""
    rng = np.random.default_rng(3)
    calls = []

    def wait(agents, positions, need):
        calls.append(len(need))
        return np.zeros(len(need), dtype=np.int64)

    checked = 0
    while checked < 12:
        inst = _random_instance(rng, 4, 4, 3)
        if inst is None:
            continue
        grid, starts, goals = inst
        want = brute_force_sum_of_loss(grid, starts, goals)
        try:
            r = lmstar.solve(grid, starts, goals, planner="lacam", policy=wait, anytime=True, time_limit=10)
        except lmstar.InvalidInputError as e:  # a goal its agent cannot reach is bad input
            assert "unreachable" in str(e) and want is None
            continue
        if want is None:
            assert r.status == "infeasible"
        else:
            assert_valid(grid, starts, goals, r)
            assert r.sum_of_loss == want and r.proven_bound == 1.0
        checked += 1
    assert calls and all(k > 0 for k in calls)


def test_limits_are_results_not_errors(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 300)
    r = lmstar.solve(grid, starts, goals, planner="lacam", node_limit=2)
    assert r.status == "node_limit" and r.paths == []


@pytest.mark.parametrize("kwargs, words", [
    (dict(policy="model", options=lmstar.PolicyOptions(policy_mode="bounded")), ["lacam", "bounded"]),
    (dict(policy="model", options=lmstar.PolicyOptions(base_policy="avoid")), ["lacam", "avoid"]),
    (dict(options=lmstar.PolicyOptions(gate_radius=2)), ["gate_radius", "'optimal'"]),
    (dict(inflation=1.5), ["lacam", "inflation"]),
    (dict(seed=-1), ["seed"]),
    (dict(seed=True), ["seed"]),
])
def test_what_lacam_does_not_take_is_one_clear_error(kwargs, words):
    grid = np.ones((4, 4), dtype=bool)
    with pytest.raises(lmstar.InvalidInputError) as e:
        lmstar.solve(grid, [(0, 0)], [(3, 3)], planner="lacam", **kwargs)
    for w in words:
        assert w in str(e.value)


def test_result_file_round_trips(tmp_path, shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 50)
    r = lmstar.solve(grid, starts, goals, planner="lacam", anytime=True, time_limit=0.5)
    out = tmp_path / "result.txt"
    lmstar.write_result(out, "random-32-32-20.map", grid, starts, goals, r)
    back = lmstar.read_result(str(out))
    assert back["solver"] == "lmstar-lacam"
    assert [list(map(tuple, p)) for p in back["paths"]] == [list(p) for p in r.paths]
    # The core's writer carries lmstar's own keys, and they read back exactly.
    assert back["proven_bound"] == r.proven_bound and r.improvements
    assert back["improvements"] == [tuple(i) for i in r.improvements]
    with pytest.raises(lmstar.InvalidInputError, match="proven bounds"):
        lmstar._lmstar.write_result(str(out), "m.map", grid, starts, goals, r.paths, proven_bound=0.5)

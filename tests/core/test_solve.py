"""lmstar.solve through the Python API: statuses, costs, optimality, determinism."""

from __future__ import annotations

import dataclasses
import json
import threading
import time

import numpy as np
import pytest

import lmstar
from tests.helpers import assert_valid, brute_force_sum_of_loss, grid_from_rows

PLANNERS = ["mstar", "rmstar", "odmstar", "odrmstar"]


def test_single_agent_straight_line():
    grid = grid_from_rows(["...."])
    r = lmstar.solve(grid, [(0, 0)], [(0, 3)])
    assert r.solved and r.status == "solved"
    assert r.paths == [[(0, 0), (0, 1), (0, 2), (0, 3)]]
    assert (r.soc, r.sum_of_loss, r.makespan, r.soc_lb) == (3, 3, 3, 3)
    assert_valid(grid, [(0, 0)], [(0, 3)], r)


def test_agent_already_on_goal_costs_nothing(open_grid):
    starts, goals = [(0, 0), (4, 4)], [(0, 0), (4, 0)]
    r = lmstar.solve(open_grid, starts, goals)
    costs = assert_valid(open_grid, starts, goals, r)
    assert costs["sum_of_loss"] == 4 and costs["soc_lb"] == 4
    assert all(p[0] == s for p, s in zip(r.paths, starts))


@pytest.mark.parametrize("planner", PLANNERS)
def test_each_planner_is_optimal_on_tiny_instances(planner):
    grid = grid_from_rows(["...", ".@.", "..."])
    cases = [
        ([(0, 0), (0, 2)], [(0, 2), (0, 0)]),  # swap along the top: someone must go round
        ([(0, 0), (2, 2), (0, 2)], [(2, 2), (0, 0), (2, 0)]),
        ([(0, 1), (1, 0), (2, 1)], [(2, 1), (1, 2), (0, 1)]),
    ]
    for starts, goals in cases:
        r = lmstar.solve(grid, starts, goals, planner=planner)
        costs = assert_valid(grid, starts, goals, r)
        assert costs["sum_of_loss"] == brute_force_sum_of_loss(grid, starts, goals), (planner, starts, goals)
        assert r.planner == planner


@pytest.mark.parametrize("seed", range(4))
def test_planners_agree_on_random_instances(seed):
    grid = lmstar.random_map(6, 6, 0.2, seed)
    starts, goals = lmstar.random_instance(grid, 3, seed)
    optimum = brute_force_sum_of_loss(grid, starts, goals)
    for planner in PLANNERS:
        r = lmstar.solve(grid, starts, goals, planner=planner)
        assert assert_valid(grid, starts, goals, r)["sum_of_loss"] == optimum, planner


@pytest.mark.parametrize("planner", PLANNERS)
def test_each_planner_solves_the_shipped_benchmark(planner, shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 5)
    r = lmstar.solve(grid, starts, goals, planner=planner, time_limit=20)
    assert_valid(grid, starts, goals, r)
    assert r.soc_lb <= r.soc and r.expanded > 0 and r.generated > 0


@pytest.mark.parametrize("eps", [1.1, 2.0, 10.0])
def test_inflation_stays_within_its_bound(eps):
    grid = lmstar.random_map(8, 8, 0.15, 11)
    starts, goals = lmstar.random_instance(grid, 4, 5)
    exact = lmstar.solve(grid, starts, goals)
    r = lmstar.solve(grid, starts, goals, inflation=eps)
    assert_valid(grid, starts, goals, r)
    assert r.inflation == eps
    assert exact.sum_of_loss <= r.sum_of_loss <= eps * exact.sum_of_loss


def test_same_input_gives_the_same_output(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 6)
    a = lmstar.solve(grid, starts, goals)
    assert a.solved
    b = lmstar.solve(grid, starts, goals)
    assert a.paths == b.paths
    keys = ["status", "soc", "sum_of_loss", "expanded", "generated", "max_collision_set", "conflicts", "conflict_cells"]
    assert [getattr(a, k) for k in keys] == [getattr(b, k) for k in keys]


def test_proven_infeasible_is_a_status():
    grid = grid_from_rows([".."])  # two agents swapping in a 1x2 corridor
    r = lmstar.solve(grid, [(0, 0), (0, 1)], [(0, 1), (0, 0)])
    assert r.status == "infeasible" and not r.solved
    assert r.paths == [] and r.soc is None and r.sum_of_loss is None and r.makespan is None
    assert r.soc_lb == 2


def test_node_limit_is_a_status(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 30)
    r = lmstar.solve(grid, starts, goals, planner="mstar", node_limit=5)
    assert r.status == "node_limit"
    assert r.paths == [] and r.soc is None


def _hard_instance():
    return lmstar.load_instance(lmstar.data_path("maze-32-32-2.map"),
                                lmstar.data_path("maze-32-32-2-random-1.scen"), 60)


def test_time_limit_is_a_status_and_is_kept():
    grid, starts, goals = _hard_instance()
    t0 = time.perf_counter()
    r = lmstar.solve(grid, starts, goals, planner="mstar", time_limit=0.3)
    elapsed = time.perf_counter() - t0
    assert r.status == "timeout"
    assert r.runtime_s <= 0.3 + 0.05 + 0.05  # spec: overshoot at most 50 ms (plus slack)
    assert elapsed < 2.0


def test_search_releases_the_gil():
    grid, starts, goals = _hard_instance()
    ticks = []
    done = threading.Event()

    def search():
        lmstar.solve(grid, starts, goals, planner="mstar", time_limit=0.4)
        done.set()

    worker = threading.Thread(target=search)
    worker.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
        time.sleep(0.005)
    worker.join()
    assert len(ticks) >= 10, "the main thread could not run while the search ran"


def test_result_has_the_spec_fields_and_round_trips_to_json(open_grid):
    r = lmstar.solve(open_grid, [(0, 0), (0, 4)], [(4, 4), (4, 0)])
    names = [f.name for f in dataclasses.fields(lmstar.SolveResult)]
    assert names[:11] == ["status", "paths", "soc", "sum_of_loss", "makespan", "soc_lb", "runtime_s",
                          "expanded", "generated", "max_collision_set", "conflicts"]
    assert set(names[11:]) == {"conflict_cells", "policy_time_s", "policy_queries", "policy_asked", "subplanners",
                               "memory_bytes", "planner", "inflation", "policy", "model_time_s", "predictions",
                               "cache_hits", "policy_mode", "gate_radius", "base_policy", "proven_bound", "lower_bound",
                               "anytime", "improvements", "seed",
                               "search_cost", "policy_overrides", "coupled", "race_winner", "options"}
    assert (r.policy, r.model_time_s, r.predictions) == ("optimal", 0.0, 0)
    d = json.loads(json.dumps(r.to_dict()))
    assert d["paths"][0][0] == [0, 0] and d["status"] == "solved"
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.status = "timeout"  # type: ignore[misc]
    assert all(isinstance(c, tuple) and len(c) == 2 for p in r.paths for c in p)
    assert r.policy_time_s == 0.0


def test_conflict_cells_are_reported():
    grid = grid_from_rows(["...", ".@.", "..."])
    r = lmstar.solve(grid, [(0, 0), (0, 2)], [(0, 2), (0, 0)], planner="mstar")
    assert r.conflicts > 0 and r.max_collision_set == 2
    assert sum(n for _, _, n in r.conflict_cells) == r.conflicts
    assert all(grid[row, col] for row, col, _ in r.conflict_cells)


@pytest.mark.parametrize(
    "starts",
    [
        [(0, 0), (0, 4)],
        [[0, 0], [0, 4]],
        ((0, 0), (0, 4)),
        np.array([[0, 0], [0, 4]], dtype=np.int32),
        np.array([[0, 0], [0, 4]], dtype=np.uint8),
        np.asfortranarray(np.array([[0, 0], [0, 4]])),
    ],
)
def test_starts_may_be_arrays_or_sequences(open_grid, starts):
    r = lmstar.solve(open_grid, starts, np.array([[4, 4], [4, 0]]))
    assert r.paths[0][0] == (0, 0) and r.paths[1][-1] == (4, 0)


@pytest.mark.parametrize("view", ["transposed", "reversed"])
def test_grid_views_are_read_in_logical_order(view):
    base = grid_from_rows(["..@", "...", "@@."])
    grid = base.T if view == "transposed" else base[::-1, ::-1]  # non-C-contiguous views
    free = [(r, c) for r in range(3) for c in range(3) if grid[r, c]]
    start, goal = free[0], free[-1]
    r = lmstar.solve(grid, [start], [goal])
    assert_valid(np.ascontiguousarray(grid), [start], [goal], r)
    assert all(grid[c] for c in r.paths[0])
    assert r.sum_of_loss == 4

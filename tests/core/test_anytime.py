"""Anytime M* (lmstar.solve(..., anytime=True)): the best of a decreasing-eps schedule, every
improvement recorded, and a proven bound that the brute-force optimum never contradicts."""

from __future__ import annotations

import dataclasses
import functools
import json
import random

import numpy as np
import pytest

import lmstar
from lmstar.anytime import DEFAULT_SCHEDULE, iter_anytime, schedule_for
from tests.helpers import assert_valid, brute_force_sum_of_loss, grid_from_rows

ROOM = grid_from_rows([
    ".....",
    ".@.@.",
    ".....",
    "@.@.@",
    ".....",
])


@functools.lru_cache(maxsize=None)
def _tiny_instances(count: int, seed: int = 5):
    """``count`` random instances on ROOM (2-3 agents) with their brute-force optimum."""
    rng = random.Random(seed)
    free = [(r, c) for r in range(ROOM.shape[0]) for c in range(ROOM.shape[1]) if ROOM[r, c]]
    out = []
    for _ in range(count):
        n = rng.randint(2, 3)
        cells = rng.sample(free, 2 * n)
        out.append((cells[:n], cells[n:], brute_force_sum_of_loss(ROOM, cells[:n], cells[n:])))
    return tuple(out)


@pytest.mark.parametrize("planner", lmstar.PLANNERS)
def test_the_proven_bound_holds_against_the_brute_force_optimum(planner):
    for starts, goals, optimum in _tiny_instances(10):
        r = lmstar.solve(ROOM, starts, goals, planner=planner, anytime=True, time_limit=None)
        if optimum is None:
            assert r.status == "infeasible"
            continue
        assert_valid(ROOM, starts, goals, r)
        # No limit: the eps = 1 round (or the lower bound) proves optimality.
        assert r.optimal and r.proven_bound == 1.0 and r.sum_of_loss == optimum
        costs = [c for _, c, _ in r.improvements]
        bounds = [b for _, _, b in r.improvements]
        times = [t for t, _, _ in r.improvements]
        assert costs == sorted(costs, reverse=True) and bounds == sorted(bounds, reverse=True)
        assert times == sorted(times) and costs[-1] == r.sum_of_loss and bounds[-1] == 1.0
        for _, cost, bound in r.improvements:  # every bound claimed along the way was true
            assert cost <= bound * optimum + 1e-9


def test_a_limited_run_returns_its_best_solution_with_a_bound_it_proved(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 40)
    r = lmstar.solve(grid, starts, goals, anytime=True, time_limit=None, node_limit=40_000)
    first = lmstar.solve(grid, starts, goals, planner="lacam", time_limit=None, node_limit=40_000)
    assert_valid(grid, starts, goals, r)
    assert r.anytime and r.status == "solved" and len(r.improvements) >= 2
    # The first incumbent is LaCAM's first solution; the M* rounds find cheaper ones.
    assert r.improvements[0][1] == first.sum_of_loss
    assert r.sum_of_loss < first.sum_of_loss and r.planner == "odrmstar"
    assert r.proven_bound == pytest.approx(min(b for _, _, b in r.improvements))
    assert 1.0 <= r.proven_bound <= min(10.0, r.sum_of_loss / r.soc_lb) + 1e-12
    assert r.generated <= 40_000 + 5 * 40  # the limit is shared by the rounds (one expansion of slack)
    # Reproducible under a node limit.
    again = lmstar.solve(grid, starts, goals, anytime=True, time_limit=None, node_limit=40_000)
    assert (again.paths, [i[1:] for i in again.improvements]) == (r.paths, [i[1:] for i in r.improvements])


def test_a_one_shot_result_states_its_bound(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 10)
    exact = lmstar.solve(grid, starts, goals, inflation=1.0)
    assert exact.proven_bound == 1.0 and exact.optimal and not exact.anytime and exact.improvements == ()
    loose = lmstar.solve(grid, starts, goals, inflation=3.0)
    assert loose.proven_bound == pytest.approx(min(3.0, loose.sum_of_loss / loose.soc_lb))
    # A free-mode external policy keeps no eps bound: only the lower bound is claimed.
    wait = lambda agents, positions, need: np.zeros(len(need), dtype=np.int64)  # noqa: E731
    free = lmstar.solve(grid, starts, goals, inflation=1.0, policy=wait,
                        options=lmstar.PolicyOptions(policy_mode="free"))
    assert free.proven_bound == pytest.approx(free.sum_of_loss / free.soc_lb)


def test_on_improvement_sees_every_improvement_and_can_stop(shipped_random):
    grid, starts, goals = lmstar.load_instance(*shipped_random, 40)
    seen = []
    r = lmstar.solve(grid, starts, goals, anytime=True, time_limit=None, node_limit=40_000,
                     on_improvement=lambda t, cost, bound: seen.append((t, cost, bound)))
    assert seen == list(r.improvements)
    first = lmstar.solve(grid, starts, goals, anytime=True, time_limit=None, node_limit=40_000,
                         on_improvement=lambda t, cost, bound: False)
    assert len(first.improvements) == 1 and first.improvements[0][1] == seen[0][1]
    yielded = list(iter_anytime(grid, starts, goals, time_limit=None, node_limit=40_000))
    assert yielded[-1].paths == r.paths and [len(y.improvements) for y in yielded][:2] == [1, 2]


def test_schedules():
    assert schedule_for(1.0) == DEFAULT_SCHEDULE
    assert schedule_for(1.5) == (10.0, 3.0, 2.0, 1.5)
    assert schedule_for(1.3) == (10.0, 3.0, 2.0, 1.5, 1.3)
    for bad in (0.5, float("nan"), float("inf")):
        with pytest.raises(lmstar.InvalidInputError, match="inflation"):
            schedule_for(bad)
    # A schedule of one's own was an option; it never beat the default (docs/results.md).
    with pytest.raises(TypeError):
        lmstar.PolicyOptions(schedule=(2.0, 1.0))  # type: ignore[call-arg]


def test_an_infeasible_instance_is_infeasible():
    r = lmstar.solve(grid_from_rows([".."]), [(0, 0), (0, 1)], [(0, 1), (0, 0)], anytime=True)
    assert r.status == "infeasible" and r.proven_bound is None and r.improvements == ()


def test_the_command_line(lmstar_cli, shipped_random, tmp_path):
    map_path, scen_path = shipped_random
    run = lmstar_cli("solve", "-m", map_path, "-i", scen_path, "-N", "30", "--anytime", "--node-limit", "30000",
                     "--json")
    assert run.code == 0, run.err
    d = json.loads(run.out)
    assert d["anytime"] and d["status"] == "solved" and d["improvements"]
    assert d["proven_bound"] == min(b for _, _, b in d["improvements"])
    run = lmstar_cli("solve", "-m", map_path, "-i", scen_path, "-N", "10", "--anytime", "-t", "5")
    assert run.code == 0 and "proven bound" in run.out and "improvements" in run.out and "anytime" in run.out
    # result.txt carries the proven bound and every improvement, and stays a valid result file.
    out = tmp_path / "r.txt"
    run = lmstar_cli("solve", "-m", map_path, "-i", scen_path, "-N", "30", "--anytime", "--node-limit", "30000",
                     "-o", out, "--json")
    d = json.loads(run.out)
    lines = out.read_text().splitlines()
    written = next(line for line in lines if line.startswith("improvements=")).split("=", 1)[1].split(",")
    assert [(int(c), float(b)) for _, c, b in (w.split(":") for w in written)] == \
        [(c, pytest.approx(b, rel=1e-5)) for _, c, b in d["improvements"]]
    assert float(next(line for line in lines if line.startswith("proven_bound="))[13:]) == \
        pytest.approx(d["proven_bound"], rel=1e-5)
    assert lines.index(next(line for line in lines if line.startswith("improvements="))) < \
        lines.index(next(line for line in lines if line.startswith("solution=")))
    check = lmstar_cli("validate", out, "-m", map_path)
    assert check.code == 0, check.err


def test_rounds_are_time_sliced_until_a_first_solution(monkeypatch, shipped_random):
    """A round that runs out of its slice before any solution exists hands over to the next
    inflation with a doubled slice; once solved, rounds get all the time left."""
    import lmstar.anytime as anytime

    grid, starts, goals = lmstar.load_instance(*shipped_random, 10)
    calls = []
    real = anytime.solve_once

    def fake(*args, inflation, time_limit, **kwargs):
        calls.append((inflation, time_limit))
        if inflation > 2.5:  # eps 10 and 3 "time out" within their slices
            r = real(*args, inflation=inflation, time_limit=time_limit, **kwargs)
            return dataclasses.replace(r, status="timeout", paths=[], soc=None, sum_of_loss=None, makespan=None)
        return real(*args, inflation=inflation, time_limit=time_limit, **kwargs)

    monkeypatch.setattr(anytime, "solve_once", fake)
    # (LaCAM's first solution would be the incumbent at once: no slicing. Left out here.)
    monkeypatch.setattr(anytime, "SEED_WITH_LACAM", False)
    # (At N = 10 the pairwise bound proves eps 2's plan optimal and ends the run: left out here.)
    monkeypatch.setattr(anytime, "pairwise_bound", lambda *args: 0)
    r = lmstar.solve(grid, starts, goals, anytime=True, time_limit=20.0, inflation=1.5)
    assert_valid(grid, starts, goals, r)
    assert [e for e, _ in calls] == [10.0, 3.0, 2.0, 1.5]
    # Slices 2 s and 4 s for the first two rounds, at most 8 s for the third, all that is left after.
    assert calls[0][1] == pytest.approx(2.0) and calls[1][1] == pytest.approx(4.0)
    assert calls[2][1] == pytest.approx(8.0) and 8.0 < calls[3][1] <= 20.0
    # Nothing is claimed from the sliced-out rounds: the first bound is eps 2 or the cost ratio.
    assert r.improvements[0][2] == pytest.approx(min(2.0, r.improvements[0][1] / r.soc_lb))
    # Without a time limit there is nothing to slice: the first timeout-free round runs to the end.
    calls.clear()
    r = lmstar.solve(grid, starts, goals, anytime=True, time_limit=None, inflation=1.5)
    assert calls[0] == (10.0, None) and r.status == "timeout"  # the fake's eps-10 "timeout" ends it



def test_rounds_prune_at_the_incumbent_and_an_empty_eps_one_round_proves_it():
    """``solve_once(..., incumbent=C)``: only solutions cheaper than C; at eps 1 none left when
    C is the brute-force optimum (the proof an anytime run takes as ``proven_bound`` 1)."""
    from lmstar.planner import solve_once

    checked = 0
    for starts, goals, opt in _tiny_instances(20, seed=8):
        if opt is None:
            continue
        at = solve_once(ROOM, starts, goals, planner="odrmstar", incumbent=opt)
        assert at.status == "infeasible" and not at.paths
        above = solve_once(ROOM, starts, goals, planner="odrmstar", incumbent=opt + 1)
        assert above.status == "solved" and above.sum_of_loss == opt
        assert_valid(ROOM, starts, goals, above)
        checked += 1
    assert checked >= 10
    with pytest.raises(lmstar.InvalidInputError, match="incumbent"):
        solve_once(ROOM, [(0, 0)], [(0, 4)], incumbent=-1)

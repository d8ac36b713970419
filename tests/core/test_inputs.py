"""Every kind of bad input raises InvalidInputError (a ValueError) with a clear message."""

from __future__ import annotations

import numpy as np
import pytest

import lmstar
from tests.helpers import grid_from_rows

GRID = grid_from_rows(["....", ".@..", "....", "@@@@", "...."])  # the bottom row is cut off


def solve_error(match, grid=GRID, starts=((0, 0),), goals=((2, 3),), **kw):
    with pytest.raises(lmstar.InvalidInputError, match=match) as info:
        lmstar.solve(grid, starts, goals, **kw)
    assert isinstance(info.value, ValueError) and isinstance(info.value, lmstar.LmstarError)
    return str(info.value)


def test_the_exception_hierarchy():
    assert issubclass(lmstar.InvalidInputError, lmstar.LmstarError)
    assert issubclass(lmstar.InvalidInputError, ValueError)
    assert issubclass(lmstar.PolicyError, lmstar.LmstarError) and issubclass(lmstar.PolicyError, RuntimeError)
    assert issubclass(lmstar.LmstarIOError, lmstar.LmstarError) and issubclass(lmstar.LmstarIOError, OSError)
    assert lmstar.InvalidInputError.__module__ == "lmstar"


def test_blocked_start():
    msg = solve_error("blocked", starts=[(1, 1)])
    assert "agent 0" in msg and "start" in msg


def test_blocked_goal():
    solve_error("goal .*blocked", goals=[(1, 1)])


@pytest.mark.parametrize("cell", [(-1, 0), (0, 4), (5, 0), (0, -3), (2**40, 0)])
def test_out_of_bounds_start(cell):
    solve_error("outside", starts=[cell])


def test_duplicate_starts():
    solve_error("same start", starts=[(0, 0), (0, 0)], goals=[(2, 3), (2, 2)])


def test_duplicate_goals():
    solve_error("same goal", starts=[(0, 0), (0, 1)], goals=[(2, 3), (2, 3)])


def test_unreachable_goal():
    solve_error("unreachable", goals=[(4, 0)])


def test_mismatched_numbers_of_starts_and_goals():
    solve_error("2 starts but 1 goals", starts=[(0, 0), (0, 1)], goals=[(2, 3)])


def test_no_agents():
    solve_error("at least one agent", starts=[], goals=[])


@pytest.mark.parametrize("eps", [0.99, 0.0, -1.0, float("nan"), float("inf")])
def test_inflation_below_one_or_not_finite(eps):
    solve_error("inflation", inflation=eps)


@pytest.mark.parametrize("limit", [0, -1.0, float("nan"), float("-inf"), 1e300])
def test_bad_time_limit(limit):
    solve_error("time_limit", time_limit=limit)


@pytest.mark.parametrize("limit", [0, -5, 2**70, True, "10", 1.5])
def test_bad_node_limit(limit):
    solve_error("node_limit", node_limit=limit)


def test_unknown_planner():
    solve_error("unknown planner 'astar'", planner="astar")


@pytest.mark.parametrize(
    "grid, words",
    [
        (GRID.astype(np.int64), "bool"),
        (GRID.astype(float), "bool"),
        (GRID[0], r"shape \(4,\)"),
        (GRID[None], r"shape \(1, 5, 4\)"),
        (GRID.tolist(), "list"),
        (np.ones((0, 3), dtype=bool), "at least one row"),
    ],
)
def test_grid_of_the_wrong_type_shape_or_dtype(grid, words):
    msg = solve_error(words, grid=grid)
    assert msg.startswith("grid") or "grid" in msg


@pytest.mark.parametrize(
    "starts, words",
    [
        (np.array([[0, 0, 0]]), r"starts must be .*shape \(1, 3\)"),
        (np.array([0, 0]), r"starts must be .*shape \(2,\)"),
        (np.array([[0.0, 0.0]]), "starts must hold integers"),
        (np.array([[True, False]]), "starts must hold integers"),
        ([(0, 0), (1,)], "starts"),
        ([("a", "b")], "starts"),
        (5, "starts"),
    ],
)
def test_starts_of_the_wrong_shape_or_dtype(starts, words):
    solve_error(words, starts=starts)


def test_goals_are_named_in_their_errors():
    solve_error(r"goals must be .*shape \(1, 1\)", goals=np.array([[2]]))


def test_malformed_map_text_names_the_line():
    with pytest.raises(lmstar.InvalidInputError, match=r"<string>:5"):
        lmstar.parse_map("type octile\nheight 2\nwidth 3\nmap\n..x\n...\n")
    with pytest.raises(lmstar.InvalidInputError):
        lmstar.parse_map("type octile\nheight 3\nwidth 3\nmap\n...\n...\n")  # a row short
    with pytest.raises(lmstar.InvalidInputError):
        lmstar.parse_map("")


def test_random_map_arguments_are_checked():
    for args in [(0, 4, 0.2, 1), (4, -1, 0.2, 1), (4, 4, 1.5, 1), (4, 4, float("nan"), 1), (2**20, 2**20, 0.1, 1),
                 (4, 4, 0.2, -1), (4, 4, 0.2, 2**64), (4.5, 4, 0.2, 1), (True, 4, 0.2, 1)]:
        with pytest.raises(lmstar.InvalidInputError):
            lmstar.random_map(*args)
    with pytest.raises(lmstar.InvalidInputError):
        lmstar.random_instance(np.ones((2, 2), dtype=bool), 5, 0)
    with pytest.raises(lmstar.InvalidInputError):
        lmstar.random_instance(np.ones((2, 2), dtype=bool), 0, 0)
    with pytest.raises(lmstar.InvalidInputError, match="seed"):
        lmstar.random_instance(np.ones((2, 2), dtype=bool), 2, -3)

"""lmstar.validate: the independent checker, through the Python API."""

from __future__ import annotations

import numpy as np
import pytest

import lmstar
from tests.helpers import grid_from_rows

GRID = grid_from_rows(["...", "...", "..."])


def check(starts, goals, paths):
    return lmstar.validate(GRID, starts, goals, paths)


def test_a_valid_solution_has_costs():
    report = check([(0, 0), (2, 2)], [(0, 2), (2, 0)], [[(0, 0), (0, 1), (0, 2)], [(2, 2), (2, 1), (2, 1), (2, 0)]])
    assert report == {"valid": True, "violations": [],
                      "costs": {"soc": 5, "sum_of_loss": 5, "makespan": 3, "soc_lb": 4}}


def test_paths_may_be_arrays():
    report = check([(0, 0)], [(0, 2)], [np.array([[0, 0], [0, 1], [0, 2]])])
    assert report["valid"]


def test_a_vertex_conflict():
    report = check([(0, 0), (0, 2)], [(1, 1), (2, 1)], [[(0, 0), (0, 1), (1, 1)], [(0, 2), (0, 1), (1, 1), (2, 1)]])
    assert not report["valid"] and report["costs"] is None
    assert any("vertex conflict" in v and "(row 0, col 1)" in v for v in report["violations"])


def test_a_swap_conflict():
    report = check([(0, 0), (0, 1)], [(0, 1), (0, 0)], [[(0, 0), (0, 1)], [(0, 1), (0, 0)]])
    assert any("swap conflict" in v for v in report["violations"])


def test_following_is_allowed():
    report = check([(0, 0), (0, 1)], [(0, 1), (0, 2)], [[(0, 0), (0, 1)], [(0, 1), (0, 2)]])
    assert report["valid"], report["violations"]


@pytest.mark.parametrize(
    "path, words",
    [
        ([(1, 1), (0, 1), (0, 2)], "starts at (row 1, col 1)"),
        ([(0, 0), (0, 1)], "ends at (row 0, col 1)"),
        ([(0, 0), (0, 2)], "jumps"),
        ([(0, 0), (-1, 0), (0, 0), (0, 1), (0, 2)], "(row -1, col 0), which is off the map"),
        ([(0, 0), (0, 1), (0, 2), (0, 3), (0, 2)], "(row 0, col 3), which is off the map"),
    ],
)
def test_each_violation_names_the_agent_and_cell(path, words):
    report = check([(0, 0)], [(0, 2)], [path])
    assert not report["valid"]
    assert any(words in v and v.startswith("agent 0") for v in report["violations"]), report["violations"]


def test_a_wrong_number_of_paths():
    report = check([(0, 0), (2, 2)], [(0, 2), (2, 0)], [[(0, 0), (0, 1), (0, 2)]])
    assert not report["valid"] and "2 agents but 1 paths" in report["violations"][0]


def test_bad_paths_are_invalid_input():
    with pytest.raises(lmstar.InvalidInputError, match=r"paths\[0\]"):
        check([(0, 0)], [(0, 2)], [[(0, 0, 0)]])
    with pytest.raises(lmstar.InvalidInputError, match="paths"):
        check([(0, 0)], [(0, 2)], 3)

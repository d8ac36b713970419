"""Test-only solve functions that break a worker on purpose (importable by the workers).

Each behaves like ``lmstar.solve`` except on instances of exactly three agents.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import time
from typing import Any

import lmstar


def exit_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    if len(starts) == 3:
        os._exit(7)
    return lmstar.solve(grid, starts, goals, **kwargs)


def segfault_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    if len(starts) == 3:
        ctypes.string_at(0)
    return lmstar.solve(grid, starts, goals, **kwargs)


def hog_memory_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    if len(starts) == 3:
        hog = bytearray(3 << 30)  # over the tests' 1 GiB cap
        hog[0] = 1
    return lmstar.solve(grid, starts, goals, **kwargs)


def hang_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    if len(starts) == 3:
        time.sleep(120)
    return lmstar.solve(grid, starts, goals, **kwargs)


def wrong_cost_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    result = lmstar.solve(grid, starts, goals, **kwargs)
    if len(starts) == 3 and result.solved:
        assert result.soc is not None
        result = dataclasses.replace(result, soc=result.soc + 1)
    return result


def raise_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    if len(starts) == 3:
        raise lmstar.PolicyError("the test policy gave up")
    return lmstar.solve(grid, starts, goals, **kwargs)


def wrong_search_cost_at_three(grid: Any, starts: Any, goals: Any, **kwargs: Any) -> lmstar.SolveResult:
    """A search whose accumulated cost disagrees with its paths (a broken cost accounting)."""
    result = lmstar.solve(grid, starts, goals, **kwargs)
    if len(starts) == 3 and result.solved:
        assert result.search_cost is not None
        result = dataclasses.replace(result, search_cost=result.sum_of_loss - 1)
    return result

"""The expansion and memory limits of ``lmstar.solve`` (and their argument checks)."""

from __future__ import annotations

import math

import pytest

import lmstar
from lmstar.planner import DEFAULT_MEMORY_LIMIT, memory_limit_bytes, physical_memory


@pytest.fixture(scope="module")
def hard(shipped_random):
    """40 agents on random-32-32-20: far beyond what these limits allow."""
    return lmstar.load_instance(*shipped_random, 40)


def test_the_default_memory_limit_is_half_the_physical_memory():
    total = physical_memory()
    assert total is not None and total > 0  # Linux says
    assert DEFAULT_MEMORY_LIMIT == total // 2
    assert memory_limit_bytes(None) is None and memory_limit_bytes(math.inf) is None
    assert memory_limit_bytes(1 << 20) == 1 << 20 and memory_limit_bytes(2.0**30) == 1 << 30


@pytest.mark.parametrize("bad", [0, -1, 1.5, "8G", True, math.nan])
def test_bad_memory_limits_are_rejected(bad):
    with pytest.raises(lmstar.InvalidInputError, match="memory_limit"):
        memory_limit_bytes(bad)


def test_a_small_memory_limit_stops_the_search(hard):
    limit = 4 << 20
    r = lmstar.solve(*hard, planner="mstar", memory_limit=limit, time_limit=60)
    assert r.status == "memory_limit" and not r.solved and r.paths == []
    assert limit * 0.5 <= r.memory_bytes <= limit * 1.02
    # no limit (None or inf) and the default are accepted; an easy instance stays solved
    grid, starts, goals = hard
    for memory_limit in (None, math.inf, DEFAULT_MEMORY_LIMIT):
        assert lmstar.solve(grid, starts[:5], goals[:5], memory_limit=memory_limit).solved


def test_the_expansion_limit_bounds_the_work(hard):
    # (not M*: one full joint expansion of a large collision set can outlast any time limit)
    for planner in ("odrmstar", "odmstar"):
        r = lmstar.solve(*hard, planner=planner, expansion_limit=3000, time_limit=60)
        assert r.status == "expansion_limit" and r.expanded == 3000
    with pytest.raises(lmstar.InvalidInputError, match="expansion_limit"):
        lmstar.solve(*hard, expansion_limit=0)
    with pytest.raises(lmstar.InvalidInputError, match="expansion_limit"):
        lmstar.solve(*hard, expansion_limit=2.5)  # type: ignore[arg-type]


def test_anytime_passes_the_limits_on(hard, monkeypatch):
    import lmstar.anytime as anytime

    # LaCAM's first solution is the incumbent when M* runs out of memory...
    r = lmstar.solve(*hard, planner="mstar", anytime=True, memory_limit=2 << 20, time_limit=30)
    assert r.anytime and r.status == "solved" and r.planner == "lacam"
    # ... and without it the run ends with M*'s status.
    monkeypatch.setattr(anytime, "SEED_WITH_LACAM", False)
    r = lmstar.solve(*hard, planner="mstar", anytime=True, memory_limit=2 << 20, time_limit=30)
    assert r.anytime and r.status == "memory_limit"
    r = lmstar.solve(*hard, anytime=True, expansion_limit=2000, time_limit=30)
    assert r.expanded <= 2000 + 1


def test_solve_once_takes_the_limits(hard):
    from lmstar.planner import solve_once

    r = solve_once(*hard, planner="mstar", memory_limit=2 << 20, expansion_limit=10**9)
    assert r.status == "memory_limit"

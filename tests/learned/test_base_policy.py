"""``base_policy=``: the native policy whose move the agents the model (or a callable) is not
asked about take; ``"avoid"`` by default for the model, ``"optimal"`` for a callable,
``"paths"`` on request. The bound stays in tie-break and bounded mode whichever it is."""

from __future__ import annotations

import numpy as np
import pytest

import lmstar
from tests.helpers import assert_valid, brute_force_sum_of_loss

PLANNERS = ["mstar", "rmstar", "odmstar", "odrmstar"]


def tiny_instances(count):
    for seed in range(count):
        grid = np.ones((4, 4), dtype=bool)
        grid[1, 1] = grid[2, 3] = False
        starts, goals = lmstar.random_instance(grid, 3, 900 + seed)
        yield grid, [tuple(s) for s in starts], [tuple(g) for g in goals]


@pytest.fixture(scope="module")
def room20():
    return lmstar.load_instance(lmstar.data_path("room-32-32-4.map"),
                                lmstar.data_path("room-32-32-4-random-2.scen"), 20)


@pytest.mark.parametrize("mode", ["tie-break", "bounded"])
def test_the_paths_base_keeps_the_bound_in_every_variant(mode):
    for grid, starts, goals in tiny_instances(5):
        opt = brute_force_sum_of_loss(grid, starts, goals)
        for planner in PLANNERS:
            r = lmstar.solve(grid, starts, goals, planner=planner, policy="model",
                             options=lmstar.PolicyOptions(base_policy="paths", policy_mode=mode, gate_radius=0))
            assert_valid(grid, starts, goals, r)
            assert (r.sum_of_loss, r.base_policy) == (opt, "paths"), planner
            r = lmstar.solve(grid, starts, goals, planner=planner, policy="model",
                             options=lmstar.PolicyOptions(base_policy="paths", policy_mode=mode),
                             inflation=1.5)
            assert r.sum_of_loss <= 1.5 * opt, planner


def test_the_model_stands_on_the_base_policy_asked_for(room20):
    """Tie-break LM* on the ``avoid`` base (the default) and on the ``paths`` base: each reports
    the base it ran on, keeps the bound, and the two searches differ here, so the base the model
    stands on is the one asked for."""
    grid, starts, goals = room20
    runs = {}
    for base, native in ((None, "avoid"), ("paths", "paths")):
        runs[base] = lmstar.solve(grid, starts, goals, planner="odrmstar", policy="model", inflation=1.1,
                                  options=lmstar.PolicyOptions(policy_mode="tie-break", base_policy=base, race=0))
        assert_valid(grid, starts, goals, runs[base])
        assert runs[base].predictions > 0 and runs[base].base_policy == native
        assert runs[base].proven_bound is not None and runs[base].proven_bound <= 1.1
    assert runs[None].generated != runs["paths"].generated


def test_a_callable_stands_on_the_base_policy_asked_for(room20):
    """A callable is asked only about the agents the gate lets through; the others take the
    base's move: phi_i's by default, ``paths``' with ``base_policy="paths"``."""
    grid, starts, goals = room20
    asked = []

    def indifferent(agents, positions, need):
        asked.append(len(need))
        return np.zeros((len(need), 5))

    runs = {}
    for base, native in ((None, "optimal"), ("paths", "paths")):
        runs[base] = r = lmstar.solve(grid, starts, goals, planner="odrmstar", inflation=1.1, policy=indifferent,
                                      options=lmstar.PolicyOptions(policy_mode="tie-break", gate_radius=1,
                                                                   base_policy=base))
        assert r.base_policy == native
        assert_valid(grid, starts, goals, r)
        assert r.proven_bound is not None and r.proven_bound <= 1.1
    assert sum(asked) > 0
    assert runs[None].generated != runs["paths"].generated


def test_native_policies_report_no_base_policy():
    grid, starts, goals = next(tiny_instances(1))
    for policy in ("optimal", "avoid", "paths"):
        assert lmstar.solve(grid, starts, goals, policy=policy).base_policy is None


def test_bad_base_policies_are_invalid_input():
    grid, starts, goals = next(tiny_instances(1))
    for bad in ("model", "bogus", 3, ["paths"]):
        with pytest.raises(lmstar.InvalidInputError, match="base_policy must be one of optimal, avoid, paths"):
            lmstar.solve(grid, starts, goals, policy="model", options=lmstar.PolicyOptions(base_policy=bad))
    for policy in ("optimal", "avoid", "paths"):
        with pytest.raises(lmstar.InvalidInputError, match="base_policy applies to policy 'model' or a callable"):
            lmstar.solve(grid, starts, goals, policy=policy, options=lmstar.PolicyOptions(base_policy="paths"))
    with pytest.raises(lmstar.InvalidInputError, match="avoid_horizon applies"):
        lmstar.solve(grid, starts, goals, policy="model",
                     options=lmstar.PolicyOptions(base_policy="paths", avoid_horizon=3))
    r = lmstar.solve(grid, starts, goals, policy="model",
                     options=lmstar.PolicyOptions(base_policy="avoid", avoid_horizon=3))
    assert r.solved and r.base_policy == "avoid"

"""Anytime M*: a first solution fast, better ones while time remains, each with a proven bound.

``lmstar.solve(..., anytime=True, time_limit=T)`` runs one search per inflation of a decreasing
schedule (:data:`DEFAULT_SCHEDULE`: 10, 3, 2, 1.5, 1.2, 1.1, 1.05, 1, cut at the ``inflation``
asked for), each with the time, nodes and expansions that remain (and the same memory limit:
a round frees its search graph when it ends), and returns the best solution found.

The first incumbent comes from the other engine: LaCAM's first solution (``planner="lacam"``,
within the first slice; milliseconds at these sizes, where M* may take seconds), so the M*
rounds search only for cheaper solutions and a run has a solution wherever LaCAM finds one
quickly; the result then says ``planner="lacam"`` until an M* round improves on it. Where LaCAM
finds none in its slice, the rounds run as without it.

Until the first solution exists, the rounds are time-sliced: round ``k`` (from 0) gets at most
``FIRST_SLICE * time_limit * 2**k`` (:data:`FIRST_SLICE` = 0.1), and one that runs out of its
slice hands over to the next inflation instead of ending the run (the last round gets all the
time left). M*'s time to a first solution is heavy-tailed and not monotone in the inflation:
over the ODrM* policy sweep (docs/results.md) every eps-10 run that solved did so within 0.1 s
of a 10 s limit, and on maze-32-32-4 random-2, N = 40, eps 10 and 3 time out at 5 s while eps 2
solves in 1.5 s. Once a solution exists, every round gets all the time left and prunes at its
sum of loss (``solve_once(..., incumbent=)``): it finds only cheaper solutions, and an
``eps = 1`` round that finds none proves the incumbent optimal; an inflated round that finds
none hands over to the next inflation (docs/architecture.md, "The certificate").

What is proven. A search at inflation ``eps`` that completes (with the optimal or ``avoid``
policy, or an external policy in ``tie-break`` mode) proves its solution within ``eps`` of the
optimum, so the best solution so far is too; every solution is also within
``sum_of_loss / lower_bound`` of it. The lower bound is the sum of the agents' shortest paths
(``soc_lb``) until the first solution; then the run spends at most :data:`BOUND_SHARE` of the
time left on the pairwise bound (:func:`pairwise_bound`: every pair of agents whose shortest
paths meet, solved optimally alone, adds what it must lose to a matching, and the matched pairs
then grow into groups while the time lasts; docs/architecture.md, "The certificate"), which is
never below ``soc_lb``. :attr:`lmstar.SolveResult.proven_bound` is the smaller of the two
bounds, and ``1.0`` (optimal) once an ``eps = 1`` round completes (with a cheaper solution, or
with none below the incumbent) or the cost meets the lower bound;
:attr:`lmstar.SolveResult.lower_bound` is the lower bound. A round that runs out of time, nodes,
expansions or memory proves nothing and ends the run; a first round that proves the instance
infeasible ends it with that status. In ``free`` mode the eps bound does not hold and only
``sum_of_loss / lower_bound`` is claimed.

Rounds are independent searches (the distance tables are rebuilt: a few milliseconds on the
shipped maps); docs/results.md, "Anytime", measures the schedule against one-shot runs.
:func:`iter_anytime` yields every improved result, for users who want to stop early;
``on_improvement`` is the callback form.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple

from . import _lmstar
from ._lmstar import InvalidInputError
from .planner import BOUND_MODES, NATIVE_POLICIES, Search, SolveResult, proven_bound, solve_once

__all__ = ["BOUND_SHARE", "DEFAULT_SCHEDULE", "FIRST_SLICE", "SEED_WITH_LACAM", "iter_anytime", "pairwise_bound",
           "schedule_for", "solve_anytime"]

#: The inflations of an anytime run, in order (cut at the ``inflation`` asked for).
DEFAULT_SCHEDULE: Tuple[float, ...] = (10.0, 3.0, 2.0, 1.5, 1.2, 1.1, 1.05, 1.0)

#: Before the first solution, round ``k`` may use ``FIRST_SLICE * time_limit * 2**k`` seconds.
FIRST_SLICE = 0.1

#: The share of the time left, once an anytime run has a solution, that the pairwise bound may take.
BOUND_SHARE = 0.2

#: Whether a run starts from LaCAM's first solution as its incumbent (docs/architecture.md, "The
#: certificate").
SEED_WITH_LACAM = True


def pairwise_bound(grid: Any, starts: Any, goals: Any, seconds: Optional[float]) -> int:
    """The pairwise lower bound on the optimal sum of loss (``lmstar._lmstar.lower_bound``)
    within ``seconds`` (``None``: every pair, and a bounded growth into groups); pairs and groups
    left unsolved add nothing."""
    if seconds is not None and seconds <= 0:
        return 0
    return int(_lmstar.lower_bound(grid, starts, goals, time_limit=seconds)["value"])


def schedule_for(inflation: float) -> Tuple[float, ...]:
    """The inflations an anytime run tries: :data:`DEFAULT_SCHEDULE`'s entries above
    ``inflation``, then ``inflation`` itself. (A schedule of one's own was an option; it never
    beat this one: docs/results.md, "Anytime ODrM* against one-shot ODrM*".)"""
    if not (isinstance(inflation, (int, float)) and math.isfinite(inflation) and inflation >= 1.0):
        raise InvalidInputError(f"inflation must be a finite number >= 1, got {inflation!r}")
    return tuple(e for e in DEFAULT_SCHEDULE if e > inflation) + (float(inflation),)


def _keeps_bound(result: SolveResult) -> bool:
    return result.policy in NATIVE_POLICIES or result.policy_mode in BOUND_MODES


def iter_anytime(grid: Any, starts: Any, goals: Any, search: Optional[Search] = None,
                 **changes: Any) -> Iterator[SolveResult]:
    """Runs the anytime schedule of ``search`` (a :class:`lmstar.planner.Search`; ``None``: the
    defaults) with ``changes`` (its fields, :func:`lmstar.solve`'s keywords) applied, and yields
    the best result after every round that improved the cost or the proven bound (the last one
    yielded is what :func:`solve_anytime` returns, unless no round solved the instance)."""
    search = replace(Search() if search is None else search, **{"anytime": True, **changes})
    inflation, time_limit = search.inflation, search.time_limit
    node_limit, expansion_limit = search.node_limit, search.expansion_limit
    rounds = schedule_for(inflation)
    if time_limit is not None and time_limit == float("inf"):
        time_limit = None
    start = time.perf_counter()
    best: Optional[SolveResult] = None
    bound = math.inf
    lower: Optional[int] = None  # the pairwise bound, once a solution exists
    improvements: List[Tuple[float, int, float]] = []
    work: Dict[str, float] = {"expanded": 0, "generated": 0, "policy_time_s": 0.0, "model_time_s": 0.0,
                              "predictions": 0, "policy_queries": 0, "policy_asked": 0, "policy_overrides": 0,
                              "cache_hits": 0}
    last: Optional[SolveResult] = None
    # Round -1 is LaCAM's first solution (milliseconds where M* may take seconds, within the
    # first slice): the first incumbent, so that the M* rounds search only for cheaper ones.
    plan: List[Tuple[int, float]] = ([(-1, 1.0)] if SEED_WITH_LACAM else []) + list(enumerate(rounds))
    for index, eps in plan:
        left_s = None if time_limit is None else time_limit - (time.perf_counter() - start)
        left_nodes = None if node_limit is None else node_limit - int(work["generated"])
        left_expansions = None if expansion_limit is None else expansion_limit - int(work["expanded"])
        if last is not None and any(left is not None and left <= 0 for left in (left_s, left_nodes, left_expansions)):
            break  # (the first round always runs, and checks the limits)
        round_s = left_s
        if best is None and time_limit is not None and left_s is not None and index < len(rounds) - 1:
            round_s = min(left_s, FIRST_SLICE * time_limit * 2 ** max(index, 0))  # time-sliced until a first solution
        if index < 0:
            r = solve_once(grid, starts, goals, Search(planner="lacam", time_limit=round_s, node_limit=left_nodes,
                                                       expansion_limit=left_expansions,
                                                       memory_limit=search.memory_limit, seed=search.seed))
        else:
            r = solve_once(grid, starts, goals, search, inflation=eps, time_limit=round_s, node_limit=left_nodes,
                           expansion_limit=left_expansions, incumbent=None if best is None else best.sum_of_loss)
        last = r
        for k in work:
            work[k] += getattr(r, k)
        if index < 0 and r.status in ("timeout", "node_limit", "expansion_limit", "memory_limit"):
            continue  # no incumbent from LaCAM: the M* rounds as without it
        if r.status == "timeout" and best is None and round_s is not None and left_s is not None and round_s < left_s:
            continue  # its slice ran out: the next inflation gets a longer one
        if r.status == "infeasible" and best is not None:
            # Pruned at the incumbent, the round found nothing cheaper: at eps 1 (with a policy
            # that keeps the bound) a proof that the incumbent is optimal.
            if eps <= 1.0 and _keeps_bound(r):
                bound = 1.0
                improvements.append((round(time.perf_counter() - start, 6), best.sum_of_loss or 0, bound))
                yield _combined(best, last, bound, improvements, work, start, lower)
                return
            continue
        if r.status != "solved":
            break  # out of time, nodes, expansions or memory (nothing proven), or infeasible (proven)
        assert r.sum_of_loss is not None
        improved = best is None or r.sum_of_loss < (best.sum_of_loss or 0)
        if improved:
            best = r
        assert best is not None and best.sum_of_loss is not None
        keeps = eps if index >= 0 and _keeps_bound(r) else math.inf
        if lower is None:
            # The first solution, with the distances as the lower bound; then the pairwise bound,
            # with a share of the time left.
            bound = min(keeps, proven_bound(best.sum_of_loss, best.soc_lb, None) or math.inf)
            improvements.append((round(time.perf_counter() - start, 6), best.sum_of_loss, bound))
            yield _combined(best, last, bound, improvements, work, start, best.soc_lb)
            if bound <= 1.0:
                return
            left = None if time_limit is None else time_limit - (time.perf_counter() - start)
            lower = max(best.soc_lb, pairwise_bound(grid, starts, goals, None if left is None else BOUND_SHARE * left))
            improved = False
        new_bound = min(bound, keeps, proven_bound(best.sum_of_loss, lower, None) or math.inf)
        if improved or new_bound < bound:
            bound = new_bound
            improvements.append((round(time.perf_counter() - start, 6), best.sum_of_loss, bound))
            yield _combined(best, last, bound, improvements, work, start, lower)
        if bound <= 1.0:
            return  # proven optimal: nothing left to improve
    if best is None and last is not None:
        yield _combined(last, last, None, improvements, work, start, None)
    elif best is not None and last is not None and last is not best:
        # The run ended on an unsolved round: report its work too (the best solution is unchanged).
        yield _combined(best, last, bound, improvements, work, start, lower)


def _combined(best: SolveResult, last: SolveResult, bound: Optional[float],
              improvements: List[Tuple[float, int, float]], work: Dict[str, float], start: float,
              lower: Optional[int]) -> SolveResult:
    counts = {k: (type(getattr(best, k)))(v) for k, v in work.items()}
    if best.sum_of_loss is not None and bound is not None and bound <= 1.0:
        lower = best.sum_of_loss  # proven optimal
    return replace(best, anytime=True, proven_bound=bound, improvements=tuple(improvements), lower_bound=lower,
                   runtime_s=time.perf_counter() - start, memory_bytes=max(best.memory_bytes, last.memory_bytes),
                   max_collision_set=max(best.max_collision_set, last.max_collision_set), **counts)


def solve_anytime(grid: Any, starts: Any, goals: Any, search: Optional[Search] = None, *,
                  on_improvement: Optional[Callable[[float, int, float], Any]] = None,
                  **changes: Any) -> SolveResult:
    """The best result of :func:`iter_anytime` (same arguments); ``on_improvement(seconds,
    sum_of_loss, bound)`` is called after every improving round, and returning ``False`` stops
    the run there."""
    result: Optional[SolveResult] = None
    reported = 0
    for result in iter_anytime(grid, starts, goals, search, **changes):
        if on_improvement is not None and len(result.improvements) > reported:
            reported = len(result.improvements)
            if on_improvement(*result.improvements[-1]) is False:
                break
    assert result is not None  # the first round always runs and yields
    return result

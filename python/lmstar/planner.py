"""``lmstar.solve``: the M* family of planners and LaCAM* from Python.

Coordinates are ``(row, col)``; grids are numpy bool arrays of shape ``(H, W)`` indexed
``grid[row, col]`` with ``True`` = free. (MovingAI files use ``x = col, y = row``; the loaders
convert at the file boundary.) The policy rules are one object, :class:`lmstar.PolicyOptions`
(:mod:`lmstar.options`); the limits are in :mod:`lmstar.limits`, the result type in
:mod:`lmstar.result`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Dict, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _lmstar
from ._lmstar import InvalidInputError
from .limits import DEFAULT_MEMORY_LIMIT, MemoryLimit, check_seed, memory_limit_bytes, physical_memory
from .options import (DEFAULT_RACE, MAX_AVOID_HORIZON, NATIVE_POLICIES, POLICY_MODES, PolicyOptions,
                      check_applies, default_race)
from .result import Cell, CellsLike, SolveResult, proven_bound, write_result

__all__ = ["BOUND_MODES", "DEFAULT_MEMORY_LIMIT", "DEFAULT_RACE", "LACAM", "LACAM_POLICIES", "LMSTAR",
           "MAX_AVOID_HORIZON", "MSTAR_PLANNERS", "NATIVE_POLICIES", "PLANNERS", "POLICIES", "POLICY_MODES", "Cell",
           "CellsLike", "MemoryLimit", "PolicyCallable", "PolicyOptions", "Search", "SolveResult",
           "check_lacam", "check_seed", "default_race", "memory_limit_bytes", "physical_memory", "proven_bound",
           "resolve_planner", "solve", "solve_once", "write_result"]

#: The planners: the M* family, each with the optimal individual policy, ``avoid``, ``paths`` or,
#: as LM*, the learned model (``policy="model"``); and ``lacam`` (LaCAM*) with ``optimal`` or
#: ``paths`` as PIBT's order. ``planner="lmstar"`` is shorthand for ``odrmstar`` with the model.
PLANNERS: Tuple[str, ...] = ("mstar", "rmstar", "odmstar", "odrmstar", "lacam")

#: The M* family among :data:`PLANNERS` (``lacam`` is LaCAM*, the engine for hundreds of agents:
#: docs/architecture.md, "The LaCAM engine").
MSTAR_PLANNERS: Tuple[str, ...] = PLANNERS[:4]

#: The planner whose anytime mode is its own (LaCAM*'s refinement), not a schedule of searches.
LACAM = "lacam"

#: The name that stands for LM*(ODrM*), what ``lmstar demo`` and the docs call LM*: ODrM* with
#: the learned model (``planner="odrmstar", policy="model"``); LM* in M* is
#: ``planner="mstar", policy="model"``.
LMSTAR = "lmstar"

#: The named individual policies (a callable is the fifth kind).
POLICIES: Tuple[str, ...] = ("optimal", "avoid", "paths", "model")

#: The modes in which an external policy keeps M*'s guarantees (cost within ``eps`` of the
#: optimum, optimal at ``eps = 1``).
BOUND_MODES: Tuple[str, ...] = ("tie-break", "bounded")

#: The named policies LaCAM* takes as PIBT's order (and callables): all of them.
LACAM_POLICIES: Tuple[str, ...] = ("optimal", "avoid", "paths", "model")

#: A callable individual policy: ``policy(agents, positions, need) -> actions``.
#: ``agents`` is ``int64 (n,)`` global agent ids, ``positions`` ``int64 (n, 2)`` their
#: ``(row, col)``, ``need`` ``int64 (k,)`` indices into ``agents``; it returns ``(k,)`` integer
#: actions (0 wait, 1 up, 2 down, 3 left, 4 right) or ``(k, 5)`` scores.
PolicyCallable = Callable[[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]], Any]


def resolve_planner(planner: str, policy: Any = None) -> Tuple[str, Any]:
    """``(planner, policy)`` with the ``"lmstar"`` shorthand resolved to
    ``("odrmstar", "model")``, LM*(ODrM*) (the one place it is:
    :func:`solve`, the command line and eval configs call this). ``policy=None`` means none was
    given (``"optimal"`` for the other planners).

    Raises :class:`lmstar.InvalidInputError` when ``"lmstar"`` comes with a policy other than
    ``"model"``."""
    if planner != LMSTAR:
        return planner, "optimal" if policy is None else policy
    if policy is not None and policy != "model":
        raise InvalidInputError(f"planner 'lmstar' is ODrM* with the learned model (LM*(ODrM*)); it takes no "
                                f"policy {policy!r} (use planner 'odrmstar' for that policy)")
    return "odrmstar", "model"


@dataclass(frozen=True)
class Search:
    """One run of :func:`solve` without its instance: its keywords but ``on_improvement``
    (the same names and defaults). :func:`solve_once` and the anytime rounds
    (:mod:`lmstar.anytime`) take it; the rounds change only the inflation and the limits."""

    planner: str = "odrmstar"
    policy: Union[str, PolicyCallable] = "optimal"
    model: Any = None
    inflation: float = 1.0
    time_limit: Optional[float] = 60.0
    node_limit: Optional[int] = None
    expansion_limit: Optional[int] = None
    memory_limit: MemoryLimit = DEFAULT_MEMORY_LIMIT
    anytime: bool = False
    seed: int = 0
    options: PolicyOptions = field(default_factory=PolicyOptions)


def solve(
    grid: npt.NDArray[np.bool_],
    starts: CellsLike,
    goals: CellsLike,
    *,
    planner: str = "odrmstar",
    policy: Union[str, PolicyCallable] = "optimal",
    model: Any = None,
    inflation: float = 1.0,
    time_limit: Optional[float] = 60.0,
    node_limit: Optional[int] = None,
    expansion_limit: Optional[int] = None,
    memory_limit: MemoryLimit = DEFAULT_MEMORY_LIMIT,
    anytime: bool = False,
    seed: int = 0,
    options: Optional[PolicyOptions] = None,
    on_improvement: Optional[Callable[[float, int, float], Any]] = None,
) -> SolveResult:
    """Solves a MAPF instance with an M*-family planner or LaCAM*.

    Args:
        grid: ``(H, W)`` numpy bool array indexed ``grid[row, col]``, ``True`` = free.
        starts: ``(N, 2)`` integer array or sequence of ``(row, col)``, pairwise distinct.
        goals: ``(N, 2)`` integer array or sequence of ``(row, col)``, pairwise distinct.
        planner: ``"mstar"``, ``"rmstar"``, ``"odmstar"`` or ``"odrmstar"`` (the default), the M*
            family; ``"lacam"``, LaCAM* (docs/architecture.md, "The LaCAM engine"), for hundreds
            of agents: ``policy`` ``"optimal"`` or ``"paths"`` as PIBT's order, no inflation, no
            race; ``"lmstar"``, LM*(ODrM*): ``"odrmstar"`` with ``policy="model"``.
        policy: the individual policy of the uncoupled agents (docs/architecture.md,
            "Individual policies"): ``"optimal"`` (``phi_i``), ``"avoid"`` (a shortest move
            that meets the other agents least, looking ahead; keeps every guarantee),
            ``"paths"`` (each agent's shortest path chosen before the search to meet the others'
            least; keeps every guarantee), ``"model"`` (LM*: the learned model, see
            :mod:`lmstar.learned.policy`, asked only about agents near another; the others take
            ``avoid``'s move) or a callable ``policy(agents, positions, need)`` (see
            :data:`PolicyCallable`; the others take ``phi_i``'s move). An exception raised by the
            callable is re-raised unchanged; an unusable return value raises
            :class:`lmstar.PolicyError`.
        model: for ``policy="model"``: an ONNX file exported by ``lmstar export`` (path), the
            file name of a model shipped in the package
            (:func:`lmstar.learned.policy.shipped_models` lists them) or an
            :class:`lmstar.learned.onnx.OnnxModel`; ``None`` is the default shipped model.
        inflation: heuristic inflation ``eps >= 1``; ``1`` is optimal in sum of loss, ``eps > 1``
            bounds the cost by ``eps`` times the optimum.
        time_limit: wall-clock limit in seconds (``None`` or ``inf``: none). Running out is a status.
        node_limit: limit on generated nodes, each counted once however often it is expanded
            (``None``: none). Running out is a status.
        expansion_limit: limit on expansions, every one counted (re-expansions after
            back-propagation and in later sub-planner queries included, all sub-planners
            together: ``expanded``), so it bounds the work where ``node_limit`` bounds the graph
            (``None``: none). Running out is the status ``"expansion_limit"``.
        memory_limit: limit in bytes on the search graph's memory as ``memory_bytes`` counts it
            (all sub-planners together); the default, :data:`DEFAULT_MEMORY_LIMIT`, is half the
            machine's physical memory; ``None`` or ``math.inf``: no limit. The search stops with
            the status ``"memory_limit"`` before a growth that would pass it, and also where the
            system refuses the graph an allocation. Outside that count: the distance tables, the
            model and the learned policy's caches, each bounded.
        anytime: ``planner="lacam"``: refine the first solution until ``time_limit`` or a proven
            optimum (one search; ``improvements`` lists every better solution). The M* family:
            return the best of a schedule of searches with decreasing inflation
            (10, 3, 2, 1.5, 1.2, 1.1, 1.05, cut at ``inflation``), run until ``time_limit`` / ``node_limit`` /
            ``expansion_limit`` or until one proves its solution optimal (see
            :mod:`lmstar.anytime`); ``inflation`` is then the last (smallest) eps tried.
            ``memory_limit`` applies to each round.
        seed: for ``planner="lacam"``: the seed of PIBT's tie-break (an integer ``0..2**64-1``);
            the same seed gives the same solution. The M* family is deterministic without one.
        options: the policy and search rules, an :class:`lmstar.PolicyOptions` (``None``: every
            rule at its default; docs/usage.md, "Policy options", lists them with the planners
            and policies each applies to).
        on_improvement: for ``anytime`` in the M* family: called as ``on_improvement(seconds,
            sum_of_loss, proven_bound)`` after every round that improved either; returning
            ``False`` stops.

    Raises:
        InvalidInputError: bad grid/starts/goals, an unknown planner, ``eps < 1``, an option
            that does not apply to the planner or policy, ...
        PolicyError: the callable policy returned the wrong shape, dtype or values (an action
            outside 0..4, a non-finite score: the message names the agent and the value).
    """
    search = Search(planner, policy, model, inflation, time_limit, node_limit, expansion_limit, memory_limit,
                    anytime, seed, PolicyOptions() if options is None else options)
    if planner == LACAM and on_improvement is not None:
        raise InvalidInputError("on_improvement= is for the M* family's anytime rounds; planner 'lacam' refines one "
                                "search (its improvements are in the result)")
    if anytime and planner != LACAM:
        from .anytime import solve_anytime

        return solve_anytime(grid, starts, goals, search, on_improvement=on_improvement)
    if on_improvement is not None:
        raise InvalidInputError("on_improvement= is used with anytime=True")
    return solve_once(grid, starts, goals, search)


def solve_once(grid: npt.NDArray[np.bool_], starts: CellsLike, goals: CellsLike, search: Optional[Search] = None,
               *, incumbent: Optional[int] = None, **changes: Any) -> SolveResult:
    """One search: :func:`solve` without the M* family's anytime rounds, for ``search`` (a
    :class:`Search`; ``None``: the defaults) with ``changes`` (:class:`Search` fields, the
    keywords of :func:`solve`) applied. ``anytime`` applies to ``planner="lacam"`` only, whose
    refinement is one search. ``incumbent`` (the M* family): a known solution's sum of loss; the
    search then drops every node whose ``g + h`` reaches it, finds only cheaper solutions, and
    reports ``"infeasible"`` where there is none (docs/architecture.md, "The certificate")."""
    s = Search(**changes) if search is None else replace(search, **changes)
    o = s.options
    if not isinstance(o, PolicyOptions):
        raise InvalidInputError(f"options must be an lmstar.PolicyOptions or None, got {type(o).__name__}")
    # (The API cannot tell a default policy from an explicit "optimal": both mean "none given".)
    planner, policy = resolve_planner(s.planner, None if isinstance(s.policy, str) and s.policy == "optimal"
                                      else s.policy)
    if planner == LACAM:
        check_lacam(policy, s.inflation)
    if isinstance(policy, str):
        if policy not in POLICIES:
            raise InvalidInputError(f"policy must be one of {', '.join(POLICIES)} or a callable, got {policy!r}")
        kind = policy
    elif callable(policy):
        kind = "callable"
    else:
        raise InvalidInputError(f"policy must be one of {', '.join(POLICIES)} or a callable, "
                                f"got {type(policy).__name__}")
    if kind != "model" and s.model is not None:
        raise InvalidInputError("model= is only used with policy='model' (LM*)")
    external = kind in ("model", "callable")
    if external:
        base = o.base_policy or ("avoid" if kind == "model" and planner != LACAM else "optimal")
    else:
        base = kind if kind in ("avoid", "paths") else "optimal"
    why = check_applies(o.given(), planner=planner, policy=kind, base=base)
    if why is not None:
        raise InvalidInputError(f"{why[0]} {why[1]}")
    learned: Any = None
    native: Any = None
    callable_policy: Optional[PolicyCallable] = None
    prior = 0.0
    mode, gate, slack = o.policy_mode, o.gate_radius, o.fallback_slack
    if kind == "model":
        from .learned.policy import (DEFAULT_GATE_RADIUS, DEFAULT_MODE, DEFAULT_NATIVE_PHI_PRIOR, DEFAULT_PHI_PRIOR,
                                     ModelPolicy, load_policy_model)

        if planner not in PLANNERS:
            raise InvalidInputError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)} or lmstar")
        handle = load_policy_model(s.model)
        if o.phi_prior is not None:
            prior = o.phi_prior
        else:
            prior = DEFAULT_NATIVE_PHI_PRIOR if isinstance(handle, _lmstar.NativeModel) else DEFAULT_PHI_PRIOR
        if isinstance(handle, _lmstar.NativeModel):
            native = handle
        else:
            learned = ModelPolicy(np.asarray(grid), goals, handle, phi_prior=prior)
            callable_policy = learned
        # In lacam the model breaks the distance's ties: cheaper first solutions than its scores
        # first (docs/results.md, "LaCAM*").
        mode = (DEFAULT_MODE if planner != LACAM else "tie-break") if mode is None else mode
        gate = DEFAULT_GATE_RADIUS if gate is None else gate
    elif kind == "callable":
        callable_policy = policy
    if external:
        mode = "free" if mode is None else mode
        gate = gate or None  # 0: no gate
    race = int(default_race(policy) if o.race is None else o.race) or None
    if learned is not None and slack is None:
        # A model run in Python (the paper observation) takes the learned policy's defaults,
        # as the model run in the core does.
        slack = _lmstar.learned_fallback_slack(mode or "free")
    time_limit = s.time_limit
    if isinstance(time_limit, (int, float)) and not isinstance(time_limit, bool) and time_limit == float("inf"):
        time_limit = None  # no limit
    bound_s: Optional[float] = None  # LaCAM*'s anytime runs keep a share of the time for the pairwise bound
    if planner == LACAM and s.anytime and time_limit is not None:
        from .anytime import BOUND_SHARE

        bound_s = BOUND_SHARE * float(time_limit)
        time_limit = float(time_limit) - bound_s
    began = time.perf_counter()
    native_search = replace(s, planner=planner, time_limit=time_limit, memory_limit=memory_limit_bytes(s.memory_limit),
                            seed=check_seed(s.seed), anytime=bool(s.anytime) and planner == LACAM)
    rules = replace(o, base_policy=base, policy_mode=mode or "free", gate_radius=gate, race=race,
                    fallback_slack=None if slack is None else float(slack), phi_prior=float(prior))
    if incumbent is not None and not (isinstance(incumbent, int) and incumbent >= 0):
        raise InvalidInputError(f"incumbent must be a sum of loss (an integer >= 0) or None, got {incumbent!r}")
    raw = _lmstar.solve(grid, starts, goals, native_search, rules, policy=callable_policy, model=native,
                        cost_bound=None if planner == LACAM else incumbent)
    fields: Dict[str, Any] = dict(raw)
    engine_improvements = fields.pop("engine_improvements")
    proven_optimal = fields.pop("proven_optimal")
    races = kind != "optimal" and planner != LACAM
    ran = replace(o, phi_prior=prior if kind == "model" else None, policy_mode=mode if external else None,
                  gate_radius=gate if external else None,
                  base_policy=base if external else None, fallback_slack=slack, race=(race or 0) if races else None)
    extra: Dict[str, Any] = {"policy": kind, "options": ran}
    if external:
        extra.update(policy_mode=mode, gate_radius=gate, base_policy=base)
    if learned is not None:
        extra.update(model_time_s=learned.model_s, predictions=learned.predicted)
    if raw["status"] == "solved":
        keeps_bound = planner != LACAM and (not external or mode in BOUND_MODES)
        extra["proven_bound"] = proven_bound(raw["sum_of_loss"], raw["soc_lb"], s.inflation if keeps_bound else None)
    if planner == LACAM:
        # LaCAM* proves optimality only by exhausting its search; otherwise the bound is the ratio
        # to the sum of individual shortest paths.
        extra["anytime"] = bool(s.anytime)
        extra["seed"] = int(s.seed)
        if proven_optimal and raw["status"] == "solved":
            extra["proven_bound"] = 1.0
        if s.anytime:
            extra["improvements"] = tuple((t, c, proven_bound(c, raw["soc_lb"], None)) for t, c in engine_improvements)
            if proven_optimal and extra["improvements"]:
                t, c, _ = extra["improvements"][-1]
                extra["improvements"] = extra["improvements"][:-1] + ((t, c, 1.0),)
            if raw["status"] == "solved" and not proven_optimal:
                from .anytime import pairwise_bound

                left = (None if bound_s is None or time_limit is None
                        else bound_s + float(time_limit) - (time.perf_counter() - began))
                lower = max(raw["soc_lb"], pairwise_bound(grid, starts, goals, left))
                tight = proven_bound(raw["sum_of_loss"], lower, None)
                if tight is not None and tight < extra["proven_bound"]:
                    extra["proven_bound"] = tight
                    extra["improvements"] += ((round(time.perf_counter() - began, 6), raw["sum_of_loss"], tight),)
                extra["lower_bound"] = lower
                fields["runtime_s"] = time.perf_counter() - began
    if raw["status"] == "solved" and "lower_bound" not in extra:
        extra["lower_bound"] = raw["sum_of_loss"] if extra["proven_bound"] == 1.0 else raw["soc_lb"]
    return SolveResult(**fields, **extra)


def check_lacam(policy: Any, inflation: Any) -> None:
    """Rejects what ``planner="lacam"`` does not take: a policy other than :data:`LACAM_POLICIES`
    or a callable, or an inflation other than 1 (LaCAM* is anytime toward the optimum, not eps-bounded). The
    M* family's options (a race among them) are :func:`lmstar.options.check_applies`'s."""
    if isinstance(policy, str) and policy not in LACAM_POLICIES:
        raise InvalidInputError(f"planner 'lacam' takes policy {', '.join(LACAM_POLICIES)} or a callable as PIBT's "
                                f"order, not {policy!r} ({policy!r} runs in the M* family: mstar, rmstar, odmstar, "
                                "odrmstar)")
    if isinstance(inflation, (int, float)) and not isinstance(inflation, bool) and inflation != 1:
        raise InvalidInputError(f"planner 'lacam' takes no inflation (got {inflation!r}): its first solution has no "
                                "eps bound, and anytime=True refines it toward the optimum")

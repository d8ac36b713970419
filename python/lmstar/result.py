"""The result of :func:`lmstar.solve`: :class:`SolveResult`, its proven bound, and the
LaCAM-style ``result.txt`` writer."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _lmstar
from .options import PolicyOptions

__all__ = ["Cell", "CellsLike", "SolveResult", "proven_bound", "write_result"]


Cell = Tuple[int, int]
CellsLike = Union[npt.ArrayLike, Sequence[Tuple[int, int]]]


@dataclass(frozen=True)
class SolveResult:
    """The result of :func:`solve`.

    ``status`` is ``"solved"``, ``"timeout"``, ``"node_limit"``, ``"expansion_limit"``,
    ``"memory_limit"`` or ``"infeasible"`` (proven: the open list was exhausted).
    ``paths[i]`` is agent ``i``'s list of ``(row, col)`` cells
    from ``t = 0`` to the makespan (empty unless solved). The costs ``soc`` (MovingAI sum of
    costs), ``sum_of_loss`` (the M* objective: staying on the goal is free) and ``makespan``
    are ``None`` unless solved; ``soc_lb`` (sum of individual shortest-path lengths) is always
    known. ``conflict_cells`` lists ``(row, col, count)`` of the cells where conflicts were
    detected. ``policy`` is ``"optimal"``, ``"avoid"``, ``"paths"``, ``"model"`` (LM*) or
    ``"callable"``.
    With an external policy (the model, a callable): ``policy_queries`` counts the agent moves
    asked of the policy, ``policy_asked`` those passed to the external policy (the rest were
    answered by the base policy: gated out, or a single shortest move in tie-break mode),
    ``policy_overrides`` the answers the search could not take as given and replaced (a move
    into a wall or off the map; in tie-break mode also a move off every shortest path; with
    scores, whenever the top-scored action was not allowed, and in free mode a scored move the
    collision shield replaced),
    ``policy_time_s`` is the time spent in it (for LM*: building observations and running the
    model), ``model_time_s`` the part inside the model, and ``predictions`` the number of agents
    the model scored (cache misses), ``cache_hits`` the queries its observation cache answered;
    ``policy_mode``, ``gate_radius`` and ``base_policy`` are the rules it ran
    under.

    ``race_winner`` is ``"policy"`` or ``"base"`` for a raced run (``PolicyOptions.race``; which of the two
    searches returned the result; the work counts are both searches'), else ``None``; also
    ``None`` when both searches stopped on a limit.

    ``coupled`` (solved results only) lists, per time step of ``paths``, the agents in the
    collision set of the search node the step came from: the agents M* had coupled there
    (``lmstar.viz`` draws them).

    ``search_cost`` is the sum of loss the search itself accumulated (its goal node's ``g``),
    not recomputed from the paths: it equals ``sum_of_loss`` for a correct search, an
    independent check that the evaluation harness and the tests make.

    ``expanded`` counts every expansion, ``generated`` every node created once: a node is
    expanded again when its collision set grows (back-propagation) and, in the recursive
    variants, in each later query of a sub-planner, which reuses the nodes it stored, so
    ``expanded`` may exceed ``generated`` (ODrM* often does). For ``planner="lacam"``,
    ``expanded`` counts the configurations LaCAM* asked PIBT to extend (revisits included) and
    ``generated`` the distinct configurations; it has no collision sets (``max_collision_set``,
    ``conflicts`` 0) and ``seed`` is the seed it ran with.

    ``proven_bound`` (solved results only) is what the run proves about ``sum_of_loss``: it is at
    most ``proven_bound`` times the optimum; ``1.0`` means proven optimal. It is the smaller of the
    inflation (where the eps bound holds: the optimal and ``avoid`` policies, and external
    policies in ``tie-break`` mode) and ``sum_of_loss / lower_bound``. ``lower_bound`` (solved
    results only) is the run's proven lower bound on the optimal sum of loss: ``soc_lb``, the
    solution's own cost once proven optimal, and for anytime runs the pairwise bound (each pair
    of agents whose shortest paths meet solved alone; docs/architecture.md, "The certificate")
    where it is higher. An anytime run
    (``anytime=True``, see :mod:`lmstar.anytime`) lists in ``improvements`` the
    ``(seconds since the start, sum_of_loss, proven bound)`` after every round that improved
    either, and reports the work (``expanded``, ``generated``, ``runtime_s``) of all its rounds.
    """

    status: str
    paths: List[List[Cell]]
    soc: Optional[int]
    sum_of_loss: Optional[int]
    makespan: Optional[int]
    soc_lb: int
    runtime_s: float
    expanded: int
    generated: int
    max_collision_set: int
    conflicts: int
    conflict_cells: List[Tuple[int, int, int]]
    policy_time_s: float
    policy_queries: int
    policy_asked: int
    policy_overrides: int
    subplanners: int
    memory_bytes: int
    planner: str
    inflation: float
    policy: str = "optimal"
    search_cost: Optional[int] = None
    coupled: List[List[int]] = field(default_factory=list)
    model_time_s: float = 0.0
    predictions: int = 0
    cache_hits: int = 0
    policy_mode: Optional[str] = None
    gate_radius: Optional[int] = None
    base_policy: Optional[str] = None
    proven_bound: Optional[float] = None
    lower_bound: Optional[int] = None
    race_winner: Optional[str] = None
    anytime: bool = False
    improvements: Tuple[Tuple[float, int, float], ...] = ()
    #: ``planner="lacam"``: the seed of PIBT's tie-break (``None`` for the M* family).
    seed: Optional[int] = None
    #: The :class:`lmstar.PolicyOptions` the run ran under: those given, with the defaults the
    #: policy resolves in Python filled in (the model's ``phi_prior``, an external policy's
    #: ``policy_mode``, ``gate_radius`` and ``base_policy``, the race);
    #: ``None`` in a field that is left to the core's default or does not apply.
    options: Optional[PolicyOptions] = None

    @property
    def solved(self) -> bool:
        """Whether a solution was found."""
        return self.status == "solved"

    @property
    def optimal(self) -> bool:
        """Whether the solution is proven optimal in sum of loss (``proven_bound == 1``)."""
        return self.proven_bound is not None and self.proven_bound <= 1.0

    def __repr__(self) -> str:
        """A one-line summary (the paths and conflict cells are in the fields, not printed)."""
        solved = (f"agents={len(self.paths)}, soc={self.soc}, sum_of_loss={self.sum_of_loss}, "
                  f"makespan={self.makespan}, ") if self.solved else ""
        return (f"SolveResult(status={self.status!r}, planner={self.planner!r}, policy={self.policy!r}, "
                f"eps={self.inflation:g}, {solved}soc_lb={self.soc_lb}, runtime_s={self.runtime_s:.4g}, "
                f"expanded={self.expanded}, generated={self.generated}, max_collision_set={self.max_collision_set})")

    def to_dict(self) -> Dict[str, Any]:
        """A JSON-ready dict of every field (cells as ``[row, col]`` lists)."""
        d = asdict(self)
        d["paths"] = [[[r, c] for r, c in path] for path in self.paths]
        d["conflict_cells"] = [[r, c, n] for r, c, n in self.conflict_cells]
        d["improvements"] = [list(i) for i in self.improvements]
        return d


def proven_bound(sum_of_loss: Optional[int], soc_lb: int, eps: Optional[float]) -> Optional[float]:
    """What a solution's cost proves: ``min(eps, sum_of_loss / soc_lb)`` (``eps=None`` where the
    eps bound does not hold; ``soc_lb`` may be any lower bound on the optimum, such as
    :attr:`SolveResult.lower_bound`); ``None`` without a solution."""
    if sum_of_loss is None:
        return None
    ratio = 1.0 if sum_of_loss <= soc_lb else (sum_of_loss / soc_lb if soc_lb > 0 else float("inf"))
    return min(ratio, float("inf") if eps is None else float(eps))


def write_result(path: Union[str, "os.PathLike[str]"], map_file: Union[str, "os.PathLike[str]"],
                 grid: npt.NDArray[np.bool_], starts: CellsLike, goals: CellsLike,
                 paths: Union["SolveResult", Sequence[CellsLike]], solver: Optional[str] = None,
                 comp_time_ms: Optional[float] = None) -> None:
    """Writes a LaCAM-style ``result.txt`` (what mapf-visualizer reads; ``(x,y)`` = ``(col,row)``
    in the file). ``map_file`` (a ``str`` or an ``os.PathLike``) is written as its text as the
    file's ``map_file=`` (``lmstar validate`` and ``viz`` look for it next to the result, then from
    the working directory, then among the shipped maps by name). ``paths`` is a
    :class:`SolveResult` or the paths themselves; with a result,
    ``solver`` defaults to ``lmstar-<planner>`` and ``comp_time_ms`` to its runtime (an unsolved
    result writes a file with no paths, which ``lmstar validate`` reports as such)."""
    result: Optional[SolveResult] = None
    if isinstance(paths, SolveResult):
        result = paths
        solver = f"lmstar-{result.planner}" if solver is None else solver
        comp_time_ms = result.runtime_s * 1000.0 if comp_time_ms is None else comp_time_ms
        paths = result.paths
    # lmstar's own keys (readers of the format ignore unknown keys): the proven bound and, for
    # anytime runs, every improvement as seconds:sum_of_loss:bound.
    _lmstar.write_result(path, os.fspath(map_file), grid, starts, goals, paths, solver=solver or "lmstar",
                         comp_time_ms=0.0 if comp_time_ms is None else comp_time_ms,
                         proven_bound=None if result is None else result.proven_bound,
                         improvements=() if result is None else tuple(result.improvements))

"""``lmstar.solve``: the M* family of planners from Python.

Coordinates are ``(row, col)``; grids are numpy bool arrays of shape ``(H, W)`` indexed
``grid[row, col]`` with ``True`` = free. (MovingAI files use ``x = col, y = row``; the loaders
convert at the file boundary.)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _lmstar
from ._lmstar import InvalidInputError

__all__ = ["PLANNERS", "SolveResult", "solve", "PolicyCallable"]

#: The planners; each runs with the optimal individual policy or, as LM*, with the learned
#: model (``policy="model"``). ``planner="lmstar"`` is shorthand for ``mstar`` with the model.
PLANNERS: Tuple[str, ...] = ("mstar", "rmstar", "odmstar", "odrmstar")

#: A callable individual policy: ``policy(agents, positions, need) -> actions``.
#: ``agents`` is ``int64 (n,)`` global agent ids, ``positions`` ``int64 (n, 2)`` their
#: ``(row, col)``, ``need`` ``int64 (k,)`` indices into ``agents``; it returns ``(k,)`` integer
#: actions (0 wait, 1 up, 2 down, 3 left, 4 right) or ``(k, 5)`` scores.
PolicyCallable = Callable[[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]], Any]

Cell = Tuple[int, int]
CellsLike = Union[npt.ArrayLike, Sequence[Tuple[int, int]]]


@dataclass(frozen=True)
class SolveResult:
    """The result of :func:`solve`.

    ``status`` is ``"solved"``, ``"timeout"``, ``"node_limit"`` or ``"infeasible"`` (proven:
    the open list was exhausted). ``paths[i]`` is agent ``i``'s list of ``(row, col)`` cells
    from ``t = 0`` to the makespan (empty unless solved). The costs ``soc`` (MovingAI sum of
    costs), ``sum_of_loss`` (the M* objective: staying on the goal is free) and ``makespan``
    are ``None`` unless solved; ``soc_lb`` (sum of individual shortest-path lengths) is always
    known. ``conflict_cells`` lists ``(row, col, count)`` of the cells where conflicts were
    detected. ``policy`` is ``"optimal"``, ``"model"`` (LM*) or ``"callable"``;
    ``policy_time_s`` is the time the search spent in the policy (for LM*: building
    observations and running the model), ``model_time_s`` the part inside the model, and
    ``predictions`` the number of observations the model scored.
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
    subplanners: int
    memory_bytes: int
    planner: str
    inflation: float
    policy: str = "optimal"
    model_time_s: float = 0.0
    predictions: int = 0

    @property
    def solved(self) -> bool:
        """Whether a solution was found."""
        return self.status == "solved"

    def to_dict(self) -> Dict[str, Any]:
        """A JSON-ready dict of every field (cells as ``[row, col]`` lists)."""
        d = asdict(self)
        d["paths"] = [[[r, c] for r, c in path] for path in self.paths]
        d["conflict_cells"] = [[r, c, n] for r, c, n in self.conflict_cells]
        return d


def solve(
    grid: npt.NDArray[np.bool_],
    starts: CellsLike,
    goals: CellsLike,
    *,
    planner: str = "odrmstar",
    inflation: float = 1.0,
    time_limit: Optional[float] = 60.0,
    node_limit: Optional[int] = None,
    policy: Union[str, PolicyCallable] = "optimal",
    model: Any = None,
    phi_prior: Optional[float] = None,
) -> SolveResult:
    """Solves a MAPF instance with an M*-family planner.

    Args:
        grid: ``(H, W)`` numpy bool array indexed ``grid[row, col]``, ``True`` = free.
        starts: ``(N, 2)`` integer array or sequence of ``(row, col)``, pairwise distinct.
        goals: ``(N, 2)`` integer array or sequence of ``(row, col)``, pairwise distinct.
        planner: ``"mstar"``, ``"rmstar"``, ``"odmstar"`` or ``"odrmstar"`` (the default).
        inflation: heuristic inflation ``eps >= 1``; ``1`` is optimal in sum of loss, ``eps > 1``
            bounds the cost by ``eps`` times the optimum.
        time_limit: wall-clock limit in seconds (``None``: none). Running out is a status.
        node_limit: limit on generated nodes (``None``: none). Running out is a status.
        policy: ``"optimal"`` (the individual optimal policies), ``"model"`` (LM*: the
            learned model, see :mod:`lmstar.learned`; maps up to 32 x 32) or a callable
            ``policy(agents, positions, need)`` (see :data:`PolicyCallable`). Where its moves
            differ from the optimal policy's, the search also expands the node with the optimal
            policy once the node's ``f + policy.fallback_slack`` is the best open ``f`` (an
            optional attribute of the callable; default 1.0; ``None``: only when the open list
            is empty). The search stays complete either way. An exception
            raised by the callable is re-raised unchanged; an unusable return value raises
            :class:`lmstar.PolicyError`.
        model: for ``policy="model"``: an ONNX file exported by ``lmstar export`` (path) or an
            :class:`lmstar.inference.OnnxModel`; ``None`` is the model shipped in the package.
        phi_prior: for ``policy="model"``: the log-probability bonus of the optimal policy's
            action (``0``: the model's top action, the paper's LM*; ``None``: the default of
            :mod:`lmstar.learned`).

    Raises:
        InvalidInputError: bad grid/starts/goals, an unknown planner, ``eps < 1``, ...
        PolicyError: the callable policy returned the wrong shape, dtype or values.
    """
    if planner == "lmstar":
        if policy not in ("optimal", "model"):
            raise InvalidInputError("planner='lmstar' is M* with the learned model; it takes no other policy")
        planner, policy = "mstar", "model"
    learned = None
    if isinstance(policy, str):
        if policy not in ("optimal", "model"):
            raise InvalidInputError(f"policy must be 'optimal', 'model' or a callable, got {policy!r}")
        if policy == "optimal" and (model is not None or phi_prior is not None):
            raise InvalidInputError("model= and phi_prior= are only used with policy='model' (LM*)")
        callable_policy: Optional[PolicyCallable] = None
        if policy == "model":
            from .learned import DEFAULT_PHI_PRIOR, ModelPolicy

            if planner not in PLANNERS:
                raise InvalidInputError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)} or lmstar")
            learned = ModelPolicy(np.asarray(grid), goals, model,
                                  phi_prior=DEFAULT_PHI_PRIOR if phi_prior is None else phi_prior)
            callable_policy = learned
        kind = policy
    elif callable(policy):
        callable_policy = policy
        kind = "callable"
    else:
        raise InvalidInputError(f"policy must be 'optimal', 'model' or a callable, got {type(policy).__name__}")
    raw = _lmstar.solve(
        grid,
        starts,
        goals,
        planner=planner,
        inflation=inflation,
        time_limit=time_limit,
        node_limit=node_limit,
        policy=callable_policy,
    )
    extra: Dict[str, Any] = {"policy": kind}
    if learned is not None:
        extra.update(model_time_s=learned.model_s, predictions=learned.predicted)
    return SolveResult(**raw, **extra)

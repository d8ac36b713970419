"""Type stubs of the private extension module ``lmstar._lmstar`` (hand-written).

Coordinates are ``(row, col)``; grids are ``(H, W)`` bool arrays indexed ``grid[row, col]``,
``True`` = free. MovingAI files use ``x = col, y = row``; the functions convert at the file
boundary.
"""

import os
from typing import Any, Callable, Dict, List, Optional, Protocol, Sequence, Tuple, TypedDict, Union, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "InvalidInputError",
    "LmstarError",
    "LmstarIOError",
    "MAX_AVOID_HORIZON",
    "NativeModel",
    "ObservationBuilder",
    "PolicyError",
    "SampleBuilder",
    "__version__",
    "dataset_instance",
    "derive_seed",
    "learned_fallback_slack",
    "lower_bound",
    "load_instance",
    "local_observations",
    "native_kernel",
    "observations",
    "parse_map",
    "parse_scen",
    "random_instance",
    "random_map",
    "read_map",
    "read_result",
    "read_scen",
    "solve",
    "training_map",
    "unseen_map",
    "validate",
    "write_map",
    "write_result",
    "write_scen",
]

__version__: str
#: The largest ``avoid_horizon`` the core accepts.
MAX_AVOID_HORIZON: int

_Grid = npt.NDArray[np.bool_]
_Pairs = npt.NDArray[np.int64]
_CellsLike = Union[npt.ArrayLike, Sequence[Tuple[int, int]]]
_PathsLike = Sequence[_CellsLike]
_StrPath = Union[str, "os.PathLike[str]"]

class _SolveOutputBase(TypedDict):
    status: str
    paths: List[List[Tuple[int, int]]]
    soc: Optional[int]
    sum_of_loss: Optional[int]
    makespan: Optional[int]
    soc_lb: int
    search_cost: Optional[int]
    coupled: List[List[int]]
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
    race_winner: Optional[str]
    engine_improvements: List[Tuple[float, int]]
    proven_optimal: bool

class _SolveOutput(_SolveOutputBase, total=False):
    """What :func:`solve` returns: the fields of ``lmstar.SolveResult`` that the core knows
    (``predictions``, ``cache_hits`` and ``model_time_s`` only when a ``NativeModel`` ran)."""

    predictions: int
    cache_hits: int
    model_time_s: float

class LmstarError(Exception):
    """Base class of every error raised by lmstar."""

class InvalidInputError(LmstarError, ValueError):
    """Bad input: a malformed file, an invalid instance, an argument out of range, a wrong shape."""

class PolicyError(LmstarError, RuntimeError):
    """An individual policy failed or returned something unusable."""

class LmstarIOError(LmstarError, OSError):
    """A file could not be read or written."""

class _SearchArgs(Protocol):
    """What :func:`solve` reads of its ``search`` (``lmstar.Search``, resolved)."""

    @property
    def planner(self) -> str: ...
    @property
    def inflation(self) -> float: ...
    @property
    def time_limit(self) -> Optional[float]: ...
    @property
    def node_limit(self) -> Optional[int]: ...
    @property
    def expansion_limit(self) -> Optional[int]: ...
    @property
    def memory_limit(self) -> Optional[float]: ...  # bytes, an integer
    @property
    def anytime(self) -> bool: ...
    @property
    def seed(self) -> int: ...

class _RuleArgs(Protocol):
    """What :func:`solve` reads of its ``rules`` (``lmstar.PolicyOptions``, resolved)."""

    @property
    def base_policy(self) -> Optional[str]: ...
    @property
    def policy_mode(self) -> Optional[str]: ...
    @property
    def gate_radius(self) -> Optional[int]: ...
    @property
    def fallback_slack(self) -> Optional[float]: ...
    @property
    def phi_prior(self) -> Optional[float]: ...
    @property
    def avoid_horizon(self) -> Optional[int]: ...
    @property
    def race(self) -> Optional[int]: ...
    @property
    def race_parallel(self) -> bool: ...
    @property
    def learn_heuristic(self) -> bool: ...

def solve(
    grid: _Grid,
    starts: _CellsLike,
    goals: _CellsLike,
    search: _SearchArgs,
    rules: _RuleArgs,
    policy: Optional[Callable[[_Pairs, _Pairs, _Pairs], Any]] = None,
    model: Optional["NativeModel"] = None,
    cost_bound: Optional[int] = None,
) -> _SolveOutput:
    """Solves an instance; returns the fields of ``lmstar.SolveResult`` as a dict.

    ``search`` carries the planner (resolved: ``mstar``, ``rmstar``, ``odmstar``, ``odrmstar`` or
    ``lacam``), the inflation, the limits (``time_limit`` ``None`` for none, ``memory_limit`` in
    bytes), ``anytime`` and ``seed``; ``rules`` the policy rules with their defaults resolved:
    ``base_policy`` (``optimal``, ``avoid`` or ``paths``; ``None``: ``optimal``) answers every
    query the callable is not asked; ``policy_mode`` (``free``, ``tie-break`` or ``bounded``;
    ``None``: ``free``), ``gate_radius``, ``fallback_slack`` (``None``: 1.0; with a ``model``,
    infinity, or 20 in ``bounded`` mode), ``phi_prior`` (the native model's bonus on
    ``phi_i``'s action), ``avoid_horizon`` (steps ``avoid`` looks ahead, 1..32; ``None``: 5),
    ``learn_heuristic``. ``race`` (``k >= 1``; ``None`` or 0: none) races the plain planner
    against the policy search at one expansion in ``k + 1`` (by turns, or at once on two cores
    with ``race_parallel``, to the same result); the result's ``race_winner`` is then
    ``"policy"`` or ``"base"``.

    ``policy(agents (n,), positions (n, 2), need (k,))`` returns ``(k,)`` integer actions
    (0 wait, 1 up, 2 down, 3 left, 4 right) or ``(k, 5)`` scores. ``planner="lacam"`` runs
    LaCAM*: ``seed`` drives its random choices, ``anytime`` refines its first solution until
    proven optimal or a limit (``engine_improvements``: ``(seconds, sum_of_loss)`` per
    improvement; ``proven_optimal``: the search was exhausted with its solution).
    ``cost_bound`` (the M* family; LaCAM ignores it): an incumbent's sum of loss; the search
    drops every node whose ``g + h`` reaches it and so finds only cheaper solutions, its status
    ``infeasible`` where none is left (at inflation 1, with a policy that keeps the bound, a
    proof that the incumbent is optimal).
    """

class _LowerBound(TypedDict):
    """What :func:`lower_bound` returns."""

    value: int
    soc_lb: int
    candidates: int
    solved: int
    matched: int
    pairs_value: int
    groups: int
    complete: bool
    infeasible: bool

def lower_bound(
    grid: _Grid, starts: _CellsLike, goals: _CellsLike, time_limit: Optional[float] = None
) -> _LowerBound:
    """The pairwise lower bound on the optimal sum of loss, its matched pairs grown into groups while
    ``time_limit`` lasts (docs/architecture.md, "The certificate")."""

def validate(grid: _Grid, starts: _CellsLike, goals: _CellsLike, paths: _PathsLike) -> Dict[str, Any]:
    """``{"valid": bool, "violations": [str], "costs": {soc, sum_of_loss, makespan, soc_lb} | None}``."""

def random_map(height: int, width: int, p: float, seed: int, exact: bool = False) -> _Grid: ...
def random_instance(grid: _Grid, n: int, seed: int) -> Tuple[_Pairs, _Pairs]: ...
def derive_seed(seed: int, stream: int) -> int: ...
def read_map(path: _StrPath) -> _Grid: ...
def parse_map(text: str) -> _Grid: ...
def write_map(path: _StrPath, grid: _Grid) -> None: ...
def read_scen(path: _StrPath) -> List[Dict[str, Any]]: ...
def parse_scen(text: str) -> List[Dict[str, Any]]: ...
def load_instance(
    map_path: _StrPath, scen_path: _StrPath, n: int, check_map: bool = True
) -> Tuple[_Grid, _Pairs, _Pairs]:
    """The first ``n`` agents of a scenario on a map; with ``check_map``, the scenario's map
    (its file name) must be the map file's name."""
def write_scen(path: _StrPath, map_name: str, grid: _Grid, starts: _CellsLike, goals: _CellsLike) -> None: ...
def write_result(
    path: _StrPath,
    map_file: str,
    grid: _Grid,
    starts: _CellsLike,
    goals: _CellsLike,
    paths: _PathsLike,
    solver: str = "lmstar",
    comp_time_ms: float = 0.0,
    proven_bound: Optional[float] = None,
    improvements: Sequence[Tuple[float, int, float]] = ...,
) -> None: ...
class _ResultFile(TypedDict):
    """What :func:`read_result` returns: only ``agents`` and the solution are required of the
    file; the keys it lacks are ``None`` (``starts`` / ``goals``: its first / last solution line)."""

    map_file: Optional[str]
    agents: int
    solver: Optional[str]
    solved: bool
    soc: Optional[int]
    soc_lb: Optional[int]
    makespan: Optional[int]
    sum_of_loss: Optional[int]
    comp_time_ms: Optional[float]
    proven_bound: Optional[float]
    improvements: List[Tuple[float, int, float]]
    starts: _Pairs
    goals: _Pairs
    paths: List[List[Tuple[int, int]]]

def read_result(path: _StrPath) -> _ResultFile: ...

_Obs = npt.NDArray[np.float32]
_Indices = Union[Sequence[int], npt.NDArray[np.integer[Any]]]

def observations(
    grid: _Grid, positions: _CellsLike, goals: _CellsLike, agents: Optional[_Indices] = None
) -> _Obs:
    """``(len(agents), 10, 32, 32)`` float32 observations (docs/architecture.md, "Observations and the expert data")."""

@final
class ObservationBuilder:
    """Observation tables of one instance; builds observations of any joint configuration."""

    def __new__(cls, grid: _Grid, goals: _CellsLike) -> "ObservationBuilder": ...
    @property
    def num_agents(self) -> int: ...
    def build(
        self,
        positions: _CellsLike,
        agents: Optional[_Indices] = None,
        members: Optional[_Indices] = None,
    ) -> _Obs: ...
    def optimal_actions(self, positions: _CellsLike, members: Optional[_Indices] = None) -> npt.NDArray[np.int64]: ...

@final
class SampleBuilder:
    """Training samples ``(instance, t, agent)`` rebuilt from solved instances."""

    def __new__(cls, capacity: int = 1024, observation: str = "paper") -> "SampleBuilder": ...
    def __len__(self) -> int: ...
    def add(self, grid: _Grid, goals: _CellsLike, paths: npt.NDArray[np.int64]) -> int: ...
    def fill(
        self,
        instance: npt.NDArray[np.int64],
        t: npt.NDArray[np.int64],
        agent: npt.NDArray[np.int64],
    ) -> Tuple[_Obs, npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
    def fill_local(
        self,
        instance: npt.NDArray[np.int64],
        t: npt.NDArray[np.int64],
        agent: npt.NDArray[np.int64],
        radius: int = 2,
    ) -> Tuple[_Obs, npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64],
               npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """``(obs (B, 8, 11, 11), expert, optimal, avoid, shortest (B, 5), interacting)``."""
    def lookahead_targets(
        self,
        instance: npt.NDArray[np.int64],
        t: npt.NDArray[np.int64],
        agent: npt.NDArray[np.int64],
        horizon: int = 3,
    ) -> npt.NDArray[np.int64]:
        """Look-ahead training targets ``(B,)`` (local builders only)."""

@final
class NativeModel:
    """An agent-centred ONNX model (``obs (B, 8, 11, 11) -> logits (B, 5)``) loaded in the core."""

    def __new__(cls, path: _StrPath) -> "NativeModel": ...
    @property
    def path(self) -> str: ...
    @property
    def native(self) -> bool: ...
    @property
    def kernel(self) -> Optional[str]:
        """The native evaluator's instruction set (``"avx512"``, ``"avx2"``, ``"portable"``), ``None`` on tract."""
    def predict_logits(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]: ...

def native_kernel() -> str:
    """The native MLP evaluator's kernel on this CPU: ``"avx512"``, ``"avx2"`` or ``"portable"``
    (every kernel gives the same bits; only the speed differs)."""

def learned_fallback_slack(policy_mode: str) -> float:
    """The learned policy's default fallback slack in ``policy_mode``: 20 in ``"bounded"`` (the
    base expansion's key ``min(f + 20, eps * (g + h))``), infinity in ``"tie-break"`` and
    ``"free"`` (only when the open list runs dry). Raises ``InvalidInputError`` for another mode."""
    ...

def local_observations(
    grid: _Grid, positions: _CellsLike, goals: _CellsLike, agents: Optional[_Indices] = None
) -> _Obs:
    """``(len(agents), 8, 11, 11)`` float32 agent-centred observations (any map size)."""

def training_map(seed: int, index: int, kind: str = "random", height: Optional[int] = None,
                 width: Optional[int] = None) -> Tuple[float, _Grid]: ...
def unseen_map(seed: int, index: int) -> _Grid: ...
def dataset_instance(kind: str, seed: int, index: int, grid: _Grid, n: int) -> Tuple[_Pairs, _Pairs]: ...

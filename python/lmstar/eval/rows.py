"""One row of ``results.jsonl``, defined once: :class:`EvalRow`.

The worker fills the outcome and measurement fields, the runner the identity and the run's
settings, :mod:`lmstar.eval.results` checks rows read back against the same definition, and the
report aggregates them. Each field's ``role`` (field metadata) says which group it is in:
``key`` (the resume key, in order), ``outcome``, ``measure`` (``None`` where a run produced no
value), ``rules`` (the policy rules the run reports it ran under, defaults included: a row says
what ran even after a default changes; ``None`` where they do not apply), ``run`` (the sweep's
settings and provenance). The rules are one row field per option of :class:`lmstar.PolicyOptions`
(:func:`lmstar.options.row_fields`, the one options table): :attr:`EvalRow.rules` holds them and
:meth:`EvalRow.to_json` writes each as its own field.
"""

from __future__ import annotations

import dataclasses
import datetime
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from ..options import row_fields

__all__ = ["EvalRow", "KEY_FIELDS", "MEASURES", "REPORTED", "REQUIRED_FIELDS", "RULES", "STATUSES", "row_key"]

#: Row statuses: the planner's four, plus the harness's own.
STATUSES = ("solved", "timeout", "node_limit", "expansion_limit", "memory_limit", "infeasible", "invalid", "error",
            "memory", "crashed", "skipped")


def _f(role: str, default: Any = None) -> Any:
    if isinstance(default, list):
        return field(default_factory=list, metadata={"role": role})
    return field(default=default, metadata={"role": role})


@dataclass
class EvalRow:
    """One instance's result. ``eps`` is a float, ``agents`` an integer; ``map_file`` and
    ``scen_file`` are bare names for the shipped data, paths otherwise."""

    test_set: str = _f("key", "")
    map: str = _f("key", "")
    scen: str = _f("key", "")
    agents: int = _f("key", 0)
    planner: str = _f("key", "")
    policy: str = _f("key", "optimal")
    model: Optional[str] = _f("key")
    label: str = _f("key", "")
    eps: float = _f("key", 1.0)
    map_file: str = _f("run", "")
    scen_file: str = _f("run", "")
    status: str = _f("outcome", "error")
    message: str = _f("outcome", "")
    valid: Optional[bool] = _f("outcome")
    violations: List[str] = _f("outcome", [])
    soc: Optional[int] = _f("measure")
    sum_of_loss: Optional[int] = _f("measure")
    makespan: Optional[int] = _f("measure")
    soc_lb: Optional[int] = _f("measure")
    search_cost: Optional[int] = _f("measure")
    runtime_s: Optional[float] = _f("measure")
    #: A peer solver's time to its first solution (s; LaCAM3's ``comp_time_initial_solution``),
    #: where its result file gives one; ``None`` otherwise.
    first_solution_s: Optional[float] = _f("measure")
    expanded: Optional[int] = _f("measure")
    generated: Optional[int] = _f("measure")
    max_collision_set: Optional[int] = _f("measure")
    conflicts: Optional[int] = _f("measure")
    conflict_cells: Optional[List[Tuple[int, int, int]]] = _f("measure")
    policy_time_s: Optional[float] = _f("measure")
    model_time_s: Optional[float] = _f("measure")
    predictions: Optional[int] = _f("measure")
    cache_hits: Optional[int] = _f("measure")
    policy_queries: Optional[int] = _f("measure")
    policy_asked: Optional[int] = _f("measure")
    policy_overrides: Optional[int] = _f("measure")
    subplanners: Optional[int] = _f("measure")
    memory_bytes: Optional[int] = _f("measure")
    proven_bound: Optional[float] = _f("measure")
    #: The proven lower bound on the optimal sum of loss (solved rows; `SolveResult.lower_bound`).
    lower_bound: Optional[int] = _f("measure")
    improvements: Optional[List[List[float]]] = _f("measure")
    anytime: Optional[bool] = _f("measure")
    race_winner: Optional[str] = _f("measure")
    #: The policy rules the run ran under: option name -> value (:data:`RULES`), written as
    #: one field each.
    rules: Dict[str, Any] = field(default_factory=dict, metadata={"role": "rules"})
    wall_s: Optional[float] = _f("run")
    time_limit: Optional[float] = _f("run")
    node_limit: Optional[int] = _f("run")
    expansion_limit: Optional[int] = _f("run")
    memory_limit_bytes: Optional[int] = _f("run")
    search_memory_limit_bytes: Optional[int] = _f("run")
    config: str = _f("run", "")
    config_file: str = _f("run", "")
    config_hash: str = _f("run", "")
    seed: int = _f("run", 0)
    workers: Optional[int] = _f("run")
    lmstar_version: str = _f("run", "")
    machine: Optional[Dict[str, Any]] = _f("run")
    finished_at: str = _f("run", "")

    def key(self) -> Tuple[Any, ...]:
        """The resume key (the ``key`` fields in order, ``eps`` as a float)."""
        return row_key(dataclasses.asdict(self))

    def stamp(self) -> "EvalRow":
        """Sets ``finished_at`` to now (UTC, seconds); returns the row."""
        self.finished_at = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        return self

    def to_json(self) -> Dict[str, Any]:
        """The row as written to ``results.jsonl`` (fields in definition order, :attr:`rules` as
        one field per option of :data:`RULES`)."""
        out: Dict[str, Any] = {}
        for name, value in dataclasses.asdict(self).items():
            if name == "rules":
                out.update({k: value.get(k) for k in RULES})
            else:
                out[name] = value
        return out


def _role(role: str) -> Tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(EvalRow) if f.metadata["role"] == role)


#: The resume key's fields, in order.
KEY_FIELDS: Tuple[str, ...] = _role("key")
#: What the worker measures (``None`` where a run produced no value).
MEASURES: Tuple[str, ...] = _role("measure")
#: The policy rules the worker records from the result (``None`` where they do not apply): one
#: field per option of :class:`lmstar.PolicyOptions`.
RULES: Tuple[str, ...] = row_fields()
#: Everything the worker copies from a result: its measures and its rules.
REPORTED: Tuple[str, ...] = MEASURES + RULES
#: What every row read back must have.
REQUIRED_FIELDS: Tuple[str, ...] = KEY_FIELDS + ("status",)


def row_key(row: Dict[str, Any]) -> Tuple[Any, ...]:
    """The resume key of a row read from a results file (raises ``KeyError`` on a missing field)."""
    values = [row[f] for f in KEY_FIELDS]
    values[-1] = float(values[-1])
    return tuple(values)

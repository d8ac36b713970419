"""Evaluation configs (``configs/eval/*.toml``): parsing and validation.

A config names the test sets, planners, inflations and agent counts of a sweep::

    name = "quick"
    time_limit = 10.0                      # seconds per instance
    eps = [1.1, 10.0]
    agents = { start = 5, stop = 40, step = 5 }   # or a list: [5, 10, 20]
    planners = ["mstar", "odrmstar", "lmstar", { planner = "odrmstar", policy = "model" }]
    stop_after_failure = true              # a failure at N skips larger N of that chain
    memory_limit_gb = 8.0                  # RLIMIT_AS of every worker process (0: none)

    [[test_sets]]
    name = "movingai"
    source = "movingai"                    # the shipped maps, or a folder of .map/.scen pairs
    scenarios = 1                          # optional: the first K scenarios of each map

Unknown keys and wrong types raise :class:`lmstar.InvalidInputError` naming the key and the
file. Folder paths are taken relative to the working directory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

from .._lmstar import InvalidInputError
from ..planner import PLANNERS

from .._config import read_toml

__all__ = ["EvalConfig", "PlannerSpec", "TestSetSpec", "load_config", "parse_config"]

_POLICIES = ("optimal", "avoid", "model")
_MODEL_OPTIONS = ("policy_mode", "gate_radius", "phi_prior")


@dataclass(frozen=True)
class PlannerSpec:
    """One planner row of a sweep: an M*-family planner and its individual policy.

    ``policy = "avoid"`` is the variant with the collision-aware optimal policy,
    ``policy = "model"`` is LM* in that variant; ``model`` (a path to an ``.onnx`` file) is
    passed to :func:`lmstar.solve` as ``model=`` only when set.
    """

    planner: str
    policy: str = "optimal"
    model: Optional[str] = None
    label: str = ""
    #: LM*'s rules where set (``policy_mode``, ``gate_radius``, ``phi_prior``), as sorted pairs.
    options: Tuple[Tuple[str, Any], ...] = ()

    def solve_kwargs(self) -> Dict[str, Any]:
        """The keyword arguments this spec adds to :func:`lmstar.solve`."""
        kwargs: Dict[str, Any] = {"planner": self.planner, "policy": self.policy}
        if self.model is not None:
            kwargs["model"] = self.model
        kwargs.update(self.options)
        return kwargs


@dataclass(frozen=True)
class TestSetSpec:
    """A test set: the shipped MovingAI maps (``source = "movingai"``) or a folder of MovingAI
    ``.map``/``.scen`` pairs (each scenario's map is the file named in its map column, next to it)."""

    __test__ = False  # not a pytest class

    name: str
    source: str
    maps: Optional[Tuple[str, ...]] = None
    scenarios: Optional[int] = None


@dataclass(frozen=True)
class EvalConfig:
    """A parsed evaluation config (see the module docstring for the file format)."""

    name: str
    path: str
    test_sets: Tuple[TestSetSpec, ...]
    planners: Tuple[PlannerSpec, ...]
    eps: Tuple[float, ...]
    agents: Tuple[int, ...]
    time_limit: float = 60.0
    node_limit: Optional[int] = None
    stop_after_failure: bool = True
    memory_limit_gb: float = 8.0
    grace_s: float = 30.0
    seed: int = 0
    workers: Optional[int] = None
    description: str = ""

    @property
    def memory_limit_bytes(self) -> Optional[int]:
        """The per-worker address-space cap in bytes (``None``: no cap)."""
        return None if self.memory_limit_gb <= 0 else int(self.memory_limit_gb * (1 << 30))


class _Checker:
    """Type checks that name the key and the file in their errors."""

    def __init__(self, path: str):
        self.path = path

    def fail(self, key: str, what: str) -> InvalidInputError:
        return InvalidInputError(f"{self.path}: key '{key}': {what}")

    def table(self, value: Any, key: str, allowed: Sequence[str], required: Sequence[str] = ()) -> Dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {_type(value)}")
        for k in value:
            if k not in allowed:
                raise self.fail(f"{key}.{k}" if key else k, f"unknown key (allowed: {', '.join(allowed)})")
        for k in required:
            if k not in value:
                raise self.fail(f"{key}.{k}" if key else k, "missing")
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"expected a non-empty string, got {_type(value)}")
        return value

    def number(self, value: Any, key: str, minimum: float, strict: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {_type(value)}")
        if value < minimum or (strict and value == minimum):
            raise self.fail(key, f"must be {'>' if strict else '>='} {minimum:g}, got {value}")
        return float(value)

    def integer(self, value: Any, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {_type(value)}")
        if value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {_type(value)}")
        return value

    def array(self, value: Any, key: str) -> List[Any]:
        if not isinstance(value, list) or not value:
            raise self.fail(key, f"expected a non-empty array, got {_type(value)}")
        return value


def _type(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__) + f" ({value!r})"


_TOP_KEYS = ("name", "description", "test_sets", "planners", "eps", "agents", "time_limit", "node_limit",
             "stop_after_failure", "memory_limit_gb", "grace_s", "seed", "workers")


def _planner(c: _Checker, value: Any, key: str) -> PlannerSpec:
    if isinstance(value, str):
        value = {"planner": value}
    t = c.table(value, key, ("planner", "policy", "model", "label") + _MODEL_OPTIONS, ("planner",))
    planner = c.string(t["planner"], f"{key}.planner")
    policy = c.string(t.get("policy", "optimal"), f"{key}.policy")
    if planner == "lmstar":  # the paper's LM*: M* with the learned policy
        if "policy" in t and policy != "model":
            raise c.fail(f"{key}.policy", "planner 'lmstar' is M* with policy 'model'")
        planner, policy = "mstar", "model"
    if planner not in PLANNERS:
        raise c.fail(f"{key}.planner", f"unknown planner {planner!r} (known: {', '.join(PLANNERS + ('lmstar',))})")
    if policy not in _POLICIES:
        raise c.fail(f"{key}.policy", f"expected 'optimal', 'avoid' or 'model', got {policy!r}")
    model = t.get("model")
    if model is not None:
        model = c.string(model, f"{key}.model")
        if policy != "model":
            raise c.fail(f"{key}.model", "a model file needs policy = 'model'")
    options = []
    for name in _MODEL_OPTIONS:
        if name not in t:
            continue
        if policy != "model":
            raise c.fail(f"{key}.{name}", f"{name} needs policy = 'model'")
        v = t[name]
        if name == "policy_mode":
            v = c.string(v, f"{key}.{name}")
            if v not in ("tie-break", "free"):
                raise c.fail(f"{key}.{name}", f"expected 'tie-break' or 'free', got {v!r}")
        elif name == "gate_radius":
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise c.fail(f"{key}.{name}", f"expected an integer >= 0 (0: no gate), got {v!r}")
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0:
            raise c.fail(f"{key}.{name}", f"expected a number >= 0, got {v!r}")
        options.append((name, v))
    if "label" in t:
        label = c.string(t["label"], f"{key}.label")
    elif policy == "optimal":
        label = planner
    elif policy == "avoid":
        label = f"{planner}+avoid"
    else:
        label = "lmstar" if planner == "mstar" else f"lm-{planner}"
        if model is not None:
            label += f"[{Path(model).stem}]"
        for name, v in options:
            label += f"[{name.split('_')[0]}={v}]"
    return PlannerSpec(planner, policy, model, label, tuple(sorted(options)))


def _test_set(c: _Checker, value: Any, key: str) -> TestSetSpec:
    if isinstance(value, str):
        value = {"source": value}
    t = c.table(value, key, ("name", "source", "maps", "scenarios"), ("source",))
    source = c.string(t["source"], f"{key}.source")
    name = c.string(t["name"], f"{key}.name") if "name" in t else Path(source).name
    maps = None
    if "maps" in t:
        maps = tuple(c.string(m, f"{key}.maps") for m in c.array(t["maps"], f"{key}.maps"))
    scenarios = c.integer(t["scenarios"], f"{key}.scenarios", 1) if "scenarios" in t else None
    return TestSetSpec(name, source, maps, scenarios)


def _agents(c: _Checker, value: Any) -> Tuple[int, ...]:
    if isinstance(value, dict):
        t = c.table(value, "agents", ("start", "stop", "step"), ("start", "stop"))
        start = c.integer(t["start"], "agents.start", 1)
        stop = c.integer(t["stop"], "agents.stop", start)
        step = c.integer(t.get("step", 1), "agents.step", 1)
        return tuple(range(start, stop + 1, step))
    values = [c.integer(v, "agents", 1) for v in c.array(value, "agents")]
    if len(set(values)) != len(values):
        raise c.fail("agents", "values must be distinct")
    return tuple(sorted(values))


def parse_config(data: Dict[str, Any], path: str) -> EvalConfig:
    """Validates a config already read from TOML; ``path`` names the file in errors."""
    c = _Checker(path)
    c.table(data, "", _TOP_KEYS, ("test_sets", "planners", "eps", "agents"))
    test_sets = tuple(_test_set(c, v, f"test_sets[{i}]") for i, v in enumerate(c.array(data["test_sets"], "test_sets")))
    names = [t.name for t in test_sets]
    if len(set(names)) != len(names):
        raise c.fail("test_sets", f"test set names must be distinct, got {names}")
    planners = tuple(_planner(c, v, f"planners[{i}]") for i, v in enumerate(c.array(data["planners"], "planners")))
    labels = [p.label for p in planners]
    if len(set(labels)) != len(labels):
        raise c.fail("planners", f"planner labels must be distinct (set 'label'), got {labels}")
    eps = tuple(c.number(v, "eps", 1.0) for v in c.array(data["eps"], "eps"))
    if len(set(eps)) != len(eps):
        raise c.fail("eps", "values must be distinct")
    node_limit = c.integer(data["node_limit"], "node_limit", 1) if "node_limit" in data else None
    workers = c.integer(data["workers"], "workers", 1) if "workers" in data else None
    return EvalConfig(
        name=c.string(data["name"], "name") if "name" in data else Path(path).stem,
        path=path,
        test_sets=test_sets,
        planners=planners,
        eps=eps,
        agents=_agents(c, data["agents"]),
        time_limit=c.number(data.get("time_limit", 60.0), "time_limit", 0.0, strict=True),
        node_limit=node_limit,
        stop_after_failure=c.boolean(data.get("stop_after_failure", True), "stop_after_failure"),
        memory_limit_gb=c.number(data.get("memory_limit_gb", 8.0), "memory_limit_gb", 0.0),
        grace_s=c.number(data.get("grace_s", 30.0), "grace_s", 0.0),
        seed=c.integer(data.get("seed", 0), "seed", 0),
        workers=workers,
        description=c.string(data["description"], "description") if "description" in data else "",
    )


def load_config(path: Union[str, Path]) -> EvalConfig:
    """Reads and validates an evaluation config file (TOML)."""
    p = Path(path)
    return parse_config(read_toml(p), str(p))

"""Evaluation configs (``configs/eval/*.toml``): parsing and validation.

A config names the test sets, planners, inflations and agent counts of a sweep::

    name = "quick"
    time_limit = 10.0                      # seconds per instance
    eps = [1.1, 10.0]
    agents = { start = 5, stop = 40, step = 5 }   # or a list: [5, 10, 20]
    planners = ["mstar", "odrmstar", "lmstar",              # lmstar: LM*(ODrM*), label lm-odrmstar
                { planner = "mstar", policy = "model" },      # LM* in M*, label lmstar
                { planner = "odrmstar", anytime = true, eps = [1.0] },   # anytime, its own eps
                { planner = "lacam", anytime = true },     # LaCAM*, always at eps 1, seeded by seed
                { name = "lacam3", command = "lacam3 -m {map} -i {scen} -N {n} -t {time_limit} -o {out}" }]
    stop_after_failure = true              # a failure at N skips larger N of that chain
    pairs = [["odrmstar", "lm-odrmstar"]]  # optional: the report's Tables I-III (default: each
                                           # avoid / LM* row against its own base planner)
    memory_limit_gb = 8.0                  # RLIMIT_AS of every worker process (0: none)
    node_limit = 1000000                   # optional: generated nodes per search (default: none)
    expansion_limit = 5000000              # optional: expansions per search, re-expansions
                                           # included (default: none)
    search_memory_gb = 6.0                 # optional: lmstar.solve's memory_limit per search
                                           # (default: 3/4 of memory_limit_gb, or solve's own
                                           # default, half the physical memory, without a cap;
                                           # 0: none); reaching it is a memory_limit row

    [[test_sets]]
    name = "movingai"
    source = "movingai"                    # the shipped maps, a folder of .map/.scen pairs, a
                                           # .scen file or a shipped scenario's name
    scenarios = 1                          # optional: the first K scenarios of each map

A planner row may also set any option of :class:`lmstar.PolicyOptions` by its name
(``race = 0``, ``policy_mode = "free"``; docs/usage.md, "Policy options"): the options table
checks it, rejects it where it does not apply to the row's planner and policy, and names it in
the row's label (``lm-odrmstar[race=0]``).

Unknown keys and wrong types raise :class:`lmstar.InvalidInputError` naming the key and the
file. Folder paths are taken relative to the working directory.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

from .._lmstar import InvalidInputError
from ..options import OptionSpec, PolicyOptions, check_applies, config_keys
from ..options import check_value as check_option
from ..planner import LACAM, LACAM_POLICIES, LMSTAR, PLANNERS, POLICIES, resolve_planner

from .._config import check_value, config_error, describe, read_table, read_toml, setting

__all__ = ["EvalConfig", "PlannerSpec", "TestSetSpec", "load_config", "parse_config"]

#: The policy rules a planner row may set: one key per option of :class:`lmstar.PolicyOptions`
#: (the one options table: its checks, bounds and label words).
_POLICY_OPTIONS: Dict[str, OptionSpec] = config_keys()


@dataclass(frozen=True)
class PlannerSpec:
    """One planner row of a sweep: a planner (the M* family or ``lacam``) and its individual policy.

    ``policy = "avoid"`` and ``"paths"`` are the variant with a collision-aware optimal policy,
    ``policy = "model"`` is LM* in that variant; ``model`` (a path to an ``.onnx`` file) is
    passed to :func:`lmstar.solve` as ``model=`` only when set.
    """

    planner: str
    policy: str = "optimal"
    model: Optional[str] = None
    label: str = ""
    #: The policy rules where set (fields of :class:`lmstar.PolicyOptions`), as sorted pairs.
    options: Tuple[Tuple[str, Any], ...] = ()
    #: Anytime M* (:mod:`lmstar.anytime`): the row's eps is the schedule's last inflation.
    anytime: bool = False
    #: This planner's own inflations (``None``: the sweep's ``eps``).
    eps: Optional[Tuple[float, ...]] = None
    #: A peer solver (``planner = policy = "external"``, ``label`` its name): the shell command
    #: template that runs it on one instance, with the fields of :data:`COMMAND_FIELDS`
    #: (``{map}``, ``{scen}``, ``{n}``, ``{time_limit}``, ``{eps}``, ``{seed}``, ``{out}``: where
    #: it must write a LaCAM-format result.txt).
    command: Optional[str] = None

    def solve_kwargs(self) -> Dict[str, Any]:
        """The keyword arguments this spec adds to :func:`lmstar.solve`."""
        kwargs: Dict[str, Any] = {"planner": self.planner, "policy": self.policy}
        if self.model is not None:
            kwargs["model"] = self.model
        if self.options:
            kwargs["options"] = PolicyOptions(**dict(self.options))
        if self.anytime:
            kwargs["anytime"] = True
        if self.command is not None:
            return {"command": self.command}
        return kwargs


@dataclass(frozen=True)
class TestSetSpec:
    """A test set: the shipped MovingAI maps (``source = "movingai"``) or a folder of MovingAI
    ``.map``/``.scen`` pairs (each scenario's map is the file named in its map column, next to it)."""

    __test__ = False  # not a pytest class

    name: str
    source: str
    maps: Optional[Tuple[str, ...]] = None
    scenarios: Optional[int] = setting(None, minimum=1)


@dataclass(frozen=True)
class EvalConfig:
    """A parsed evaluation config (see the module docstring for the file format)."""

    name: str
    path: str
    test_sets: Tuple[TestSetSpec, ...]
    planners: Tuple[PlannerSpec, ...]
    eps: Tuple[float, ...]
    agents: Tuple[int, ...]
    time_limit: float = setting(60.0, above=0.0)
    node_limit: Optional[int] = setting(None, minimum=1)
    expansion_limit: Optional[int] = setting(None, minimum=1)
    search_memory_gb: Optional[float] = setting(None, minimum=0.0)
    stop_after_failure: bool = True
    memory_limit_gb: float = setting(8.0, minimum=0.0)
    grace_s: float = setting(30.0, minimum=0.0)
    seed: int = setting(0, minimum=0)
    workers: Optional[int] = setting(None, minimum=1)
    description: str = ""
    #: The (A, B) planner labels the report compares (Tables I-III); empty: its defaults.
    pairs: Tuple[Tuple[str, str], ...] = ()

    def effective(self) -> Dict[str, Any]:
        """What decides the rows (JSON-ready): test sets, planners, eps, agents and limits; not
        the name, description, file, workers or grace period."""
        import dataclasses

        d = dataclasses.asdict(self)
        for k in ("name", "path", "description", "workers", "grace_s"):
            d.pop(k)
        for k in ("expansion_limit", "search_memory_gb"):  # newer keys: unset, the hash stays as it was
            if d[k] is None:
                d.pop(k)
        out: Dict[str, Any] = json.loads(json.dumps(d))
        return out

    def digest(self) -> str:
        """A short hash of :meth:`effective` (rows record it as ``config_hash``)."""
        text = json.dumps(self.effective(), sort_keys=True)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    @property
    def memory_limit_bytes(self) -> Optional[int]:
        """The per-worker address-space cap in bytes (``None``: no cap)."""
        return None if self.memory_limit_gb <= 0 else int(self.memory_limit_gb * (1 << 30))

    @property
    def search_memory_limit_bytes(self) -> Optional[int]:
        """``lmstar.solve``'s ``memory_limit`` of every search in bytes: ``search_memory_gb``, or
        3/4 of the worker cap when only that is set; ``0`` for none; ``None`` for solve's own
        default (half the physical memory of the machine the worker runs on)."""
        if self.search_memory_gb is not None:
            return int(self.search_memory_gb * (1 << 30))
        cap = self.memory_limit_bytes
        return None if cap is None else cap * 3 // 4


def _fail(path: str, key: str, what: str) -> InvalidInputError:
    return config_error(path, key, what)


def _string(path: str, value: Any, key: str) -> str:
    text: str = check_value(value, str, key, path)
    if not text:
        raise config_error(path, key, "must be a non-empty string")
    return text


def _array(path: str, value: Any, key: str) -> List[Any]:
    if not isinstance(value, list) or not value:
        raise config_error(path, key, f"must be a non-empty array, got {describe(value)}")
    return value


def _table(path: str, value: Any, key: str, allowed: Sequence[str], required: Sequence[str] = ()) -> Dict[str, Any]:
    if not isinstance(value, dict):
        raise config_error(path, key, f"must be a table, got {describe(value)}")
    for k in value:
        if k not in allowed:
            raise config_error(path, f"{key}.{k}" if key else k,
                               f"unknown key (allowed: {', '.join(sorted(set(allowed)))})")
    for k in required:
        if k not in value:
            raise config_error(path, f"{key}.{k}" if key else k, "missing")
    return value


#: The fields a peer solver's command template may use (see :class:`PlannerSpec`).
COMMAND_FIELDS = ("map", "scen", "n", "time_limit", "eps", "seed", "out")


def _external(path: str, value: Dict[str, Any], key: str) -> PlannerSpec:
    t = _table(path, value, key, ("name", "command", "eps"), ("name", "command"))
    name = _string(path, t["name"], f"{key}.name")
    if name in PLANNERS + (LMSTAR,):
        raise _fail(path, f"{key}.name", f"{name!r} is one of lmstar's planners; give the peer solver its own name")
    command = _string(path, t["command"], f"{key}.command")
    try:
        command.format(**{f: "" for f in COMMAND_FIELDS})
    except (KeyError, IndexError, ValueError) as e:
        raise _fail(path, f"{key}.command", f"unknown or malformed field {e} (fields: "
                    + ", ".join("{" + f + "}" for f in COMMAND_FIELDS) + ")") from None
    if "{out}" not in command:
        raise _fail(path, f"{key}.command", "must write its result.txt to {out}")
    eps = None
    if "eps" in t:
        eps = tuple(check_value(v, float, f"{key}.eps", path, {"minimum": 1.0})
                    for v in _array(path, t["eps"], f"{key}.eps"))
    return PlannerSpec("external", "external", None, name, (), False, eps, command)


def _planner(path: str, value: Any, key: str) -> PlannerSpec:
    if isinstance(value, str):
        value = {"planner": value}
    if isinstance(value, dict) and "command" in value:
        return _external(path, value, key)
    t = _table(path, value, key, ("planner", "policy", "model", "label", "anytime", "eps") + tuple(_POLICY_OPTIONS),
               ("planner",))
    planner = _string(path, t["planner"], f"{key}.planner")
    given = _string(path, t["policy"], f"{key}.policy") if "policy" in t else None
    try:
        planner, policy = resolve_planner(planner, given)
    except InvalidInputError as e:
        raise _fail(path, f"{key}.policy", str(e)) from None
    if planner not in PLANNERS:
        raise _fail(path, f"{key}.planner", f"unknown planner {planner!r} (known: {', '.join(PLANNERS + (LMSTAR,))})")
    if policy not in POLICIES:
        expected = ", ".join(f"'{p}'" for p in POLICIES[:-1]) + f" or '{POLICIES[-1]}'"
        raise _fail(path, f"{key}.policy", f"expected {expected}, got {policy!r}")
    if planner == LACAM:
        if policy not in LACAM_POLICIES:
            raise _fail(path, f"{key}.policy", f"planner 'lacam' takes policy "
                        f"{', '.join(map(repr, LACAM_POLICIES))} (PIBT's order)")
        if "eps" in t and [float(e) for e in _array(path, t["eps"], f"{key}.eps")] != [1.0]:
            raise _fail(path, f"{key}.eps", "planner 'lacam' runs at eps 1 only (no inflation): eps = [1.0] or no eps")
    model = t.get("model")
    if model is not None:
        model = _string(path, model, f"{key}.model")
        if policy != "model":
            raise _fail(path, f"{key}.model", "a model file needs policy = 'model'")
    anytime = check_value(t.get("anytime", False), bool, f"{key}.anytime", path)
    options = []
    for name, spec in _POLICY_OPTIONS.items():
        if name in t:
            value = t[name]
            try:
                value = _option_value(spec, value)
            except InvalidInputError as e:
                raise _fail(path, f"{key}.{name}", str(e).split(" ", 1)[1]) from None
            options.append((name, value))
    base = policy if policy in ("avoid", "paths") else "optimal"
    if policy == "model":
        base = dict(options).get("base_policy") or "avoid"
    why = check_applies(dict(options), planner=planner, policy=policy, base=base)
    if why is not None:
        raise _fail(path, f"{key}.{why[0]}", f"{why[0]} {why[1]}")
    rules = "".join(f"[{_POLICY_OPTIONS[name].label or name}={_word(v)}]" for name, v in options)
    if "label" in t:
        label = _string(path, t["label"], f"{key}.label")
    elif policy == "optimal":
        label = planner
    elif policy in ("avoid", "paths"):
        label = f"{planner}+{policy}{rules}"
    else:
        label = "lmstar" if planner == "mstar" else f"lm-{planner}"
        if model is not None:
            label += f"[{Path(model).stem}]"
        label += rules
    if anytime and "label" not in t:
        label += "[anytime]"
    eps = (1.0,) if planner == LACAM else None  # LaCAM* has no inflation: its rows are at eps 1
    if "eps" in t:
        eps = tuple(check_value(v, float, f"{key}.eps", path, {"minimum": 1.0})
                    for v in _array(path, t["eps"], f"{key}.eps"))
        if len(set(eps)) != len(eps):
            raise _fail(path, f"{key}.eps", "values must be distinct")
    return PlannerSpec(planner, policy, model, label, tuple(sorted(options)), anytime, eps)


def _option_value(spec: OptionSpec, value: Any) -> Any:
    """A planner row's value of an option, checked by the options table."""
    return check_option(spec, value)


def _word(value: Any) -> str:
    """An option's value in a row's label (``[race=1]``)."""
    return str(value)


def _test_set(path: str, value: Any, key: str) -> TestSetSpec:
    if isinstance(value, str):
        value = {"source": value}
    t = read_table(TestSetSpec, value, path, f"{key}.", skip=("name",))
    t["source"] = _string(path, t["source"], f"{key}.source")
    name = _string(path, value["name"], f"{key}.name") if "name" in value else Path(t["source"]).name
    if t.get("maps") is not None and not t["maps"]:
        raise _fail(path, f"{key}.maps", "must be a non-empty array")
    return TestSetSpec(name=name, **t)


def _agents(path: str, value: Any) -> Tuple[int, ...]:
    if isinstance(value, dict):
        t = _table(path, value, "agents", ("start", "stop", "step"), ("start", "stop"))
        start = check_value(t["start"], int, "agents.start", path, {"minimum": 1})
        stop = check_value(t["stop"], int, "agents.stop", path, {"minimum": start})
        step = check_value(t.get("step", 1), int, "agents.step", path, {"minimum": 1})
        return tuple(range(start, stop + 1, step))
    values = [check_value(v, int, "agents", path, {"minimum": 1}) for v in _array(path, value, "agents")]
    if len(set(values)) != len(values):
        raise _fail(path, "agents", "values must be distinct")
    return tuple(sorted(values))


def parse_config(data: Dict[str, Any], path: str) -> EvalConfig:
    """Validates a config already read from TOML; ``path`` names the file in errors."""
    structured = ("name", "test_sets", "planners", "eps", "agents", "pairs")
    scalars = read_table(EvalConfig, data, path, skip=structured, exclude=("path",))
    for key in structured[1:5]:
        if key not in data:
            raise _fail(path, key, "missing")
    test_sets = tuple(_test_set(path, v, f"test_sets[{i}]")
                      for i, v in enumerate(_array(path, data["test_sets"], "test_sets")))
    names = [t.name for t in test_sets]
    if len(set(names)) != len(names):
        raise _fail(path, "test_sets", f"test set names must be distinct, got {names}")
    planners = tuple(_planner(path, v, f"planners[{i}]")
                     for i, v in enumerate(_array(path, data["planners"], "planners")))
    labels = [p.label for p in planners]
    if len(set(labels)) != len(labels):
        raise _fail(path, "planners", f"planner labels must be distinct (set 'label'), got {labels}")
    eps = tuple(check_value(v, float, "eps", path, {"minimum": 1.0}) for v in _array(path, data["eps"], "eps"))
    if len(set(eps)) != len(eps):
        raise _fail(path, "eps", "values must be distinct")
    name = _string(path, data["name"], "name") if "name" in data else Path(path).stem
    pairs = []
    for i, pair in enumerate(_array(path, data["pairs"], "pairs") if "pairs" in data else []):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, str) for x in pair)):
            raise _fail(path, f"pairs[{i}]", f"must be two planner labels [A, B], got {describe(pair)}")
        for x in pair:
            if x not in labels:
                raise _fail(path, f"pairs[{i}]", f"no planner labelled {x!r} (labels: {', '.join(labels)})")
        pairs.append((pair[0], pair[1]))
    return EvalConfig(name=name, path=path, test_sets=test_sets, planners=planners, eps=eps,
                      agents=_agents(path, data["agents"]), pairs=tuple(pairs), **scalars)


def load_config(path: Union[str, Path]) -> EvalConfig:
    """Reads and validates an evaluation config file (TOML)."""
    p = Path(path)
    return parse_config(read_toml(p), str(p))

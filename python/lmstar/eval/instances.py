"""The instances of a sweep: test sets resolved to ``(map, scenario, N)`` triples, and chains.

An instance is ``(test set, map, scenario, first N agents)`` run by one planner at one
inflation. A *chain* is one (test set, map, scenario, planner, eps) over increasing N: with
``stop_after_failure`` a failure at N skips the larger N of its chain.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Tuple

from .. import _lmstar
from .._lmstar import InvalidInputError, LmstarError
from ..shipped import data_path, find_input, shipped_map, shipped_maps, shipped_scenarios
from .config import EvalConfig, PlannerSpec, TestSetSpec
from .rows import row_key

__all__ = ["Instance", "Scenario", "instance_key", "resolve_test_set", "sweep_instances"]

#: The fields that identify a result row (the resume key).


@dataclass(frozen=True)
class Scenario:
    """One scenario file of a test set and its map. ``map`` is the map's name (no ``.map``),
    ``scen`` the scenario's path relative to the test set (its file name for shipped data)."""

    test_set: str
    map: str
    scen: str
    map_path: str
    scen_path: str
    size: int
    shipped: bool = False

    def files(self) -> Dict[str, str]:
        """The map and scenario as recorded in a row: bare file names for the shipped data
        (found again with :func:`lmstar.data_path`), the paths otherwise."""
        if self.shipped:
            return {"map_file": Path(self.map_path).name, "scen_file": Path(self.scen_path).name}
        return {"map_file": self.map_path, "scen_file": self.scen_path}


@dataclass(frozen=True)
class Instance:
    """One run of a sweep: a scenario's first ``agents`` agents, one planner, one inflation."""

    scenario: Scenario
    agents: int
    spec: PlannerSpec
    eps: float

    def key(self) -> Tuple[Any, ...]:
        """The resume key (:data:`lmstar.eval.rows.KEY_FIELDS` of :meth:`fields`)."""
        return row_key(self.fields())

    def chain(self) -> Tuple[Any, ...]:
        """The chain this instance belongs to (its key without N)."""
        k = self.key()
        return k[:3] + k[4:]

    def fields(self) -> Dict[str, Any]:
        """The identifying fields of this instance's result row."""
        s = self.scenario
        return {"test_set": s.test_set, "map": s.map, "scen": s.scen, "agents": self.agents,
                "planner": self.spec.planner, "policy": self.spec.policy, "model": self.spec.model,
                "label": self.spec.label, "eps": float(self.eps), **s.files()}


#: The resume key of a result row (see :func:`lmstar.eval.rows.row_key`).
instance_key = row_key


def _natural(text: str) -> List[Any]:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


def _scenario(test_set: str, map_name: str, scen: str, map_path: Path, scen_path: Path,
              shipped: bool = False) -> Scenario:
    try:
        size = len(_lmstar.read_scen(str(scen_path)))
        _lmstar.read_map(str(map_path))
    except LmstarError as e:
        raise InvalidInputError(f"test set '{test_set}': {e}") from None
    return Scenario(test_set, map_name, scen, str(map_path), str(scen_path), size, shipped)


def _folder_scenarios(spec: TestSetSpec) -> List[Scenario]:
    """The scenarios under a folder (any depth) or of one ``.scen`` file. A scenario's map is
    the file its map column names, relative to the scenario's folder (as written, then its file
    name alone), then anywhere under the folder (the MovingAI layout keeps maps in ``mapf-map/``
    and scenarios in ``scen-random/`` and ``scen-even/``), then the ``.map`` of the scenario's
    own name, then in ``../mapf-map/`` or ``..`` of the scenario (a loose scenario file of that
    layout), then the shipped map of that name (a scenario ``lmstar gen --scen-for`` wrote for a
    shipped map, anywhere)."""
    root = Path(spec.source)
    if not root.exists():  # the name of a shipped scenario (lmstar maps lists them)
        root = find_input(spec.source, "scenario") or root
    loose = root.is_file() and root.suffix == ".scen"
    if loose:
        scens, root = [root], root.parent
    elif root.is_dir():
        scens = sorted(root.rglob("*.scen"), key=lambda p: _natural(p.relative_to(root).as_posix()))
    else:
        raise InvalidInputError(
            f"test set '{spec.name}': no folder or .scen file {spec.source!r} (relative paths are taken from the "
            "working directory, else a shipped scenario of that name, 'lmstar maps'; write a test set with "
            "'lmstar gen' or 'lmstar data testsets')")
    if not scens:
        raise InvalidInputError(f"test set '{spec.name}': no .scen files under {spec.source!r}")
    maps: Dict[str, List[Path]] = {}
    for m in sorted(root.glob("*.map") if loose else root.rglob("*.map")):
        maps.setdefault(m.name, []).append(m)
    out: List[Scenario] = []
    for scen_path in scens:
        try:
            entries = _lmstar.read_scen(str(scen_path))
        except LmstarError as e:
            raise InvalidInputError(f"test set '{spec.name}': {e}") from None
        written = str(entries[0]["map"]) if entries else ""
        column = Path(written).name
        candidates = [scen_path.parent / written] if written and written != column else []
        candidates += [scen_path.parent / column] if column else []
        found = maps.get(column, []) if column else []
        if len(found) > 1 and not any(c.is_file() for c in candidates):
            raise InvalidInputError(f"test set '{spec.name}': {scen_path}: map {column!r} is ambiguous, found at "
                                    f"{', '.join(str(m) for m in found)}")
        candidates += found[:1] + [scen_path.with_suffix(".map")]
        if column:  # a scenario of the MovingAI layout beside its maps' folder
            candidates += [scen_path.parent.parent / "mapf-map" / column, scen_path.parent.parent / column]
        map_path = next((c for c in candidates if c.is_file()), None) or (shipped_map(column) if column else None)
        if map_path is None:
            raise InvalidInputError(f"test set '{spec.name}': {scen_path}: map {written!r} not found next to it, "
                                    f"under {root} or among the shipped maps")
        out.append(_scenario(spec.name, map_path.stem, scen_path.relative_to(root).as_posix(), map_path, scen_path))
    return out


def _movingai_scenarios(spec: TestSetSpec) -> List[Scenario]:
    out: List[Scenario] = []
    for m in shipped_maps():
        for scen in sorted(shipped_scenarios(m), key=_natural):
            out.append(_scenario(spec.name, m, scen, data_path(m + ".map"), data_path(scen), shipped=True))
    return out


def resolve_test_set(spec: TestSetSpec) -> List[Scenario]:
    """The scenarios of a test set, filtered by its ``maps`` and ``scenarios`` keys.

    Raises :class:`lmstar.InvalidInputError` for a missing folder, unreadable files or a
    ``maps`` entry that matches nothing.
    """
    scenarios = _movingai_scenarios(spec) if spec.source == "movingai" else _folder_scenarios(spec)
    if spec.maps is not None:
        known = sorted({s.map for s in scenarios})
        missing = [m for m in spec.maps if m not in known]
        if missing:
            raise InvalidInputError(f"test set '{spec.name}': no map(s) {missing} (maps: {', '.join(known)})")
        scenarios = [s for s in scenarios if s.map in spec.maps]
    if spec.scenarios is not None:
        per_map: Dict[str, int] = {}
        kept = []
        for s in scenarios:
            per_map[s.map] = per_map.get(s.map, 0) + 1
            if per_map[s.map] <= spec.scenarios:
                kept.append(s)
        scenarios = kept
    return scenarios


def sweep_instances(config: EvalConfig) -> List[Instance]:
    """Every instance of a sweep, chain by chain, N ascending within a chain.

    Raises :class:`lmstar.InvalidInputError` when an agent count is larger than a scenario's
    number of entries (naming the scenario, the N and its agent count), before anything runs:
    such an N would have no instances there, and a sweep that silently runs none of them reads
    as done.
    """
    out: List[Instance] = []
    for ts in config.test_sets:
        scenarios = resolve_test_set(ts)
        _check_agents(config, ts, scenarios)
        for scenario in scenarios:
            for spec in config.planners:
                for eps in spec.eps if spec.eps is not None else config.eps:
                    out.extend(Instance(scenario, n, spec, eps) for n in config.agents)
    return out


def _check_agents(config: EvalConfig, ts: TestSetSpec, scenarios: List[Scenario]) -> None:
    """Refuses agent counts above a scenario's size (the smallest such scenario is named)."""
    largest = max(config.agents)
    short = [s for s in scenarios if s.size < largest]
    if not short:
        return
    worst = min(short, key=lambda s: (s.size, s.scen_path))
    too_many = [n for n in config.agents if n > worst.size]
    others = (f"; {len(short) - 1} other scenario(s) of this test set have fewer than {largest} too"
              if len(short) > 1 else "")
    raise InvalidInputError(
        f"{config.path}: agents: N = {', '.join(map(str, too_many))} but scenario {worst.scen_path} (test set "
        f"'{ts.name}') has {worst.size} agent{'s' if worst.size != 1 else ''}{others}; keep agents at most "
        f"{min(s.size for s in scenarios)} or choose larger scenarios")

"""``lmstar data testsets``: the seen and unseen test sets of docs/architecture.md, "Evaluation", as MovingAI
``.map`` / ``.scen`` folders.

- ``seen/``: the first ``maps`` training maps of the data set with seed ``seed``, with new starts
  and goals (a stream independent of the training instances);
- ``unseen/``: ``maps`` new random 32 x 32 maps with exactly 20 % blocked cells.

Each map gets one scenario of ``agents`` entries (default 60); as in the MovingAI benchmarks
the first ``N`` entries form the ``N``-agent instance (N = 5, 10, ..., 60). Where a map cannot
hold ``agents`` agents (dense training maps), its scenario has the largest multiple of 5 it
can. Files: ``seen/seen-000.map`` + ``seen/seen-000.scen``, and so on; ``testsets.json``
records the settings and the number of agents of every scenario.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable, Dict, Tuple

from .. import _lmstar
from .._lmstar import InvalidInputError, LmstarIOError

__all__ = ["write_testsets"]


def _largest_instance(kind: str, seed: int, index: int, grid: Any, agents: int) -> Tuple[Any, Any, int]:
    n = agents
    while n >= 1:
        try:
            starts, goals = _lmstar.dataset_instance(kind, seed, index, grid, n)
            return starts, goals, n
        except InvalidInputError:
            n = n - 5 if n > 5 else n - 1
    raise InvalidInputError(f"{kind} map {index} has no valid instance at all")


def _write_set(out: Path, kind: str, maps: int, agents: int, grid_of: Callable[[int], Any], seed: int,
               progress: bool) -> Dict[str, int]:
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    sizes: Dict[str, int] = {}
    for m in tqdm(range(maps), desc=f"{kind} test set", unit="map", disable=not progress):
        grid = grid_of(m)
        starts, goals, n = _largest_instance("seen" if kind == "seen" else "unseen", seed, m, grid, agents)
        name = f"{kind}-{m:03d}"
        _lmstar.write_map(str(out / f"{name}.map"), grid)
        _lmstar.write_scen(str(out / f"{name}.scen"), f"{name}.map", grid, starts, goals)
        sizes[name] = n
    return sizes


def write_testsets(out: Path, *, seed: int = 0, maps: int = 100, agents: int = 60,
                   which: Tuple[str, ...] = ("seen", "unseen"), progress: bool = True) -> Dict[str, Any]:
    """Writes the test sets to ``out/seen`` and ``out/unseen``; returns the summary that is
    also written to ``out/testsets.json``."""
    if maps < 1 or agents < 1:
        raise InvalidInputError(f"maps and agents must be >= 1, got {maps} and {agents}")
    unknown = set(which) - {"seen", "unseen"}
    if unknown:
        raise InvalidInputError(f"unknown test set {sorted(unknown)[0]!r} (choose seen, unseen)")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise LmstarIOError(f"cannot create {out}: {e.strerror or e}") from None
    summary: Dict[str, Any] = {"seed": seed, "maps": maps, "agents": agents, "lmstar_version": _lmstar.__version__}
    if "seen" in which:
        summary["seen"] = _write_set(out / "seen", "seen", maps, agents, lambda m: _lmstar.training_map(seed, m)[1],
                                     seed, progress)
    if "unseen" in which:
        summary["unseen"] = _write_set(out / "unseen", "unseen", maps, agents, lambda m: _lmstar.unseen_map(seed, m),
                                       seed, progress)
    tmp = out / f".testsets.json.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(summary, indent=1) + "\n")
    os.replace(tmp, out / "testsets.json")
    return summary

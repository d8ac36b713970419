"""``lmstar data generate``: the expert data set of docs/data.md.

Training map ``m`` of a data set with seed ``S`` depends only on ``(S, m)``, and its instance
with ``N`` agents only on ``(S, m, N)`` (see ``lmstar-core``'s ``gen`` module), so maps can be
generated in any order, on any worker. Each map is one task: instances ``N = lo..hi`` solved
by the expert (ODrM*, eps = 1.1 by default) in increasing ``N``; after the first failure the
larger ``N`` of that map are recorded as ``skipped`` (unless ``stop_after_failure`` is off).

``map_kind`` picks the generated maps: ``"random"`` (the paper's: every cell blocked with a
probability ``p`` drawn per map), ``"room"`` (square rooms joined by one-cell doors) or ``"maze"``
(corridors 1-4 cells wide), of ``map_height x map_width`` cells (32 x 32 by default; see
``lmstar-core``'s ``gen`` module and docs/data.md).

With ``maps_from`` (``lmstar data generate --maps-from DIR_OR_FILES``) the maps are a user's
own MovingAI ``.map`` files of any size instead: map ``m`` is file ``m mod len(maps_from)``
(sorted), its instances are drawn as for the random maps (seeded by ``(S, m, N)``) and ``p`` is
the map's blocked fraction.

Maps are grouped into shards of ``maps_per_shard`` maps, written atomically once all their
maps are done. A rerun in the same folder keeps the finished shards and redoes only the
others, so a killed run resumes with no duplicate and no lost instance. With a time limit the
expert's result can depend on the machine's speed; ``node_limit`` or ``expansion_limit`` (and no
time limit) makes a data set bit-for-bit reproducible. ``memory_limit`` is the expert's
:func:`lmstar.solve` memory limit in bytes (``None``: solve's default, half the physical
memory; ``0``: none); an instance that reaches it is unsolved like one that runs out of time.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

from .. import _lmstar
from .._ray import connect
from .._lmstar import InvalidInputError, LmstarIOError
from .shards import list_shards, read_shard, shard_name, write_shard

__all__ = ["GenerateConfig", "generate", "solve_map", "load_manifest", "resolve_map_files", "MANIFEST", "MAP_KINDS",
           "EXPERT_POLICIES"]

#: The manifest file of a data-set folder.
MANIFEST = "manifest.json"

#: The kinds of generated maps (``GenerateConfig.map_kind``).
MAP_KINDS = ("random", "room", "maze")
#: The expert's policies for its uncoupled agents (``GenerateConfig.expert_policy``).
EXPERT_POLICIES = ("optimal", "avoid")


@dataclass(frozen=True)
class GenerateConfig:
    """What to generate. These values are the data set's identity: a rerun in the same folder
    must use the same ones, except that ``maps`` may grow when every existing shard is full
    (the old ``maps`` is a multiple of ``maps_per_shard``)."""

    maps: int = 10
    agents_min: int = 2
    agents_max: int = 50
    seed: int = 0
    time_limit: Optional[float] = 300.0
    node_limit: Optional[int] = None
    expansion_limit: Optional[int] = None
    memory_limit: Optional[int] = None
    planner: str = "odrmstar"
    inflation: float = 1.1
    #: The expert's individual policy for its uncoupled agents: ``"optimal"`` (``phi_i``, the
    #: paper's expert) or ``"avoid"`` (the collision-aware optimal policy; the same costs and
    #: bound, other ties among shortest moves).
    expert_policy: str = "optimal"
    maps_per_shard: int = 10
    stop_after_failure: bool = True
    #: MovingAI ``.map`` files (absolute paths, sorted) used instead of generated maps.
    maps_from: Tuple[str, ...] = ()
    #: The generated maps: ``"random"``, ``"room"`` or ``"maze"``, ``map_height x map_width`` cells.
    map_kind: str = "random"
    map_height: int = 32
    map_width: int = 32

    def validate(self) -> None:
        """Raises InvalidInputError for values out of range."""
        if self.maps < 1:
            raise InvalidInputError(f"maps must be >= 1, got {self.maps}")
        if not 1 <= self.agents_min <= self.agents_max:
            raise InvalidInputError(f"agents must be LO:HI with 1 <= LO <= HI, got {self.agents_min}:{self.agents_max}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise InvalidInputError(f"time_limit must be positive, got {self.time_limit}")
        if self.time_limit is None and self.node_limit is None and self.expansion_limit is None:
            raise InvalidInputError("set a time_limit, node_limit or expansion_limit: the expert needs a limit")
        if self.node_limit is not None and self.node_limit < 1:
            raise InvalidInputError(f"node_limit must be >= 1, got {self.node_limit}")
        if self.expansion_limit is not None and self.expansion_limit < 1:
            raise InvalidInputError(f"expansion_limit must be >= 1, got {self.expansion_limit}")
        if self.memory_limit is not None and self.memory_limit < 0:
            raise InvalidInputError(f"memory_limit must be >= 0 bytes (0: none), got {self.memory_limit}")
        if self.maps_per_shard < 1:
            raise InvalidInputError(f"maps_per_shard must be >= 1, got {self.maps_per_shard}")
        if not 0 <= self.seed < 2**64:
            raise InvalidInputError(f"seed must be in [0, 2^64), got {self.seed}")
        if self.expert_policy not in EXPERT_POLICIES:
            raise InvalidInputError(f"expert_policy must be one of {', '.join(EXPERT_POLICIES)}, "
                                    f"got {self.expert_policy!r}")
        if self.map_kind not in MAP_KINDS:
            raise InvalidInputError(f"map_kind must be one of {', '.join(MAP_KINDS)}, got {self.map_kind!r}")
        if not (1 <= self.map_height <= 4096 and 1 <= self.map_width <= 4096):
            raise InvalidInputError("map size must be 1..4096 x 1..4096 cells, "
                                    f"got {self.map_height} x {self.map_width}")
        if self.maps_from and (self.map_kind, self.map_height, self.map_width) != ("random", 32, 32):
            raise InvalidInputError("maps_from uses the given map files: leave map_kind and the map size unset")
        for f in self.maps_from:
            if not Path(f).is_file():
                raise InvalidInputError(f"maps_from: {f}: no such map file")

    @property
    def num_shards(self) -> int:
        return -(-self.maps // self.maps_per_shard)

    def shard_maps(self, shard: int) -> range:
        """The map indices of shard ``shard``."""
        return range(shard * self.maps_per_shard, min(self.maps, (shard + 1) * self.maps_per_shard))


def resolve_map_files(items: Sequence[str]) -> Tuple[str, ...]:
    """The ``.map`` files named by ``items`` (files, or folders searched for ``*.map``), as
    sorted absolute paths. Raises InvalidInputError when an item is missing or none is found."""
    files: List[str] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(str(p.resolve()) for p in path.rglob("*.map"))
            if not found:
                raise InvalidInputError(f"--maps-from: no .map file in {path}")
            files.extend(found)
        elif path.is_file():
            files.append(str(path.resolve()))
        else:
            raise InvalidInputError(f"--maps-from: {path}: no such file or folder")
    if not files:
        raise InvalidInputError("--maps-from: no map files given")
    return tuple(sorted(set(files)))


def _map_of(cfg: GenerateConfig, map_index: int) -> Tuple[float, Any]:
    """``(p, grid)`` of map ``map_index``: a seeded generated map, or a user's map file."""
    if not cfg.maps_from:
        return _lmstar.training_map(cfg.seed, map_index, cfg.map_kind, cfg.map_height, cfg.map_width)
    grid = _lmstar.read_map(cfg.maps_from[map_index % len(cfg.maps_from)])
    return round(1.0 - float(grid.mean()), 2), grid


def _pairs(cells: Any) -> List[int]:
    return [int(v) for rc in cells for v in rc]


def solve_map(cfg: GenerateConfig, map_index: int) -> List[Dict[str, Any]]:
    """The rows of one map: one per ``N`` in ``agents_min..agents_max``."""
    import numpy as np

    from ..planner import DEFAULT_MEMORY_LIMIT, solve

    p, grid = _map_of(cfg, map_index)
    h, w = grid.shape
    base = {"map_index": map_index, "p": p, "height": h, "width": w, "map": grid.astype(np.uint8).tobytes()}
    rows: List[Dict[str, Any]] = []
    failed = False
    for n in range(cfg.agents_min, cfg.agents_max + 1):
        row: Dict[str, Any] = dict(base, n=n, starts=[], goals=[], steps=0, paths=[], runtime_s=0.0)
        if failed and cfg.stop_after_failure:
            rows.append(dict(row, status="skipped"))
            continue
        try:
            starts, goals = _lmstar.dataset_instance("training", cfg.seed, map_index, grid, n)
        except InvalidInputError:
            rows.append(dict(row, status="no_instance"))
            failed = True
            continue
        res = solve(grid, starts, goals, planner=cfg.planner, inflation=cfg.inflation, policy=cfg.expert_policy,
                    time_limit=cfg.time_limit, node_limit=cfg.node_limit, expansion_limit=cfg.expansion_limit,
                    memory_limit=DEFAULT_MEMORY_LIMIT if cfg.memory_limit is None else (cfg.memory_limit or None))
        row.update(status=res.status, starts=_pairs(starts), goals=_pairs(goals), runtime_s=res.runtime_s,
                   soc=res.soc, sum_of_loss=res.sum_of_loss, makespan=res.makespan, soc_lb=res.soc_lb,
                   expanded=res.expanded, generated=res.generated,
                   max_collision_set=res.max_collision_set, conflicts=res.conflicts)
        if res.solved:
            steps = (res.makespan or 0) + 1
            padded = [list(path) + [path[-1]] * (steps - len(path)) for path in res.paths]
            row["steps"] = steps
            row["paths"] = [int(v) for t in range(steps) for path in padded for v in path[t]]
        else:
            failed = True
        rows.append(row)
    return rows


# ----------------------------------------------------------------------------------------------
# The manifest


def _count(rows: List[Dict[str, Any]]) -> Dict[str, Dict[str, int]]:
    counts: Dict[str, Dict[str, int]] = {}
    for r in rows:
        c = counts.setdefault(f"{r['n']},{r['p']:.1f}", {"generated": 0, "solved": 0, "unsolved": 0, "skipped": 0})
        status = r["status"]
        if status in ("skipped", "no_instance"):
            c["skipped"] += 1
        else:
            c["generated"] += 1
            c["solved" if status == "solved" else "unsolved"] += 1
    return counts


def _merge(total: Dict[str, Dict[str, int]], part: Dict[str, Dict[str, int]]) -> None:
    for key, c in part.items():
        t = total.setdefault(key, {k: 0 for k in c})
        for k, v in c.items():
            t[k] += v


def load_manifest(out: Path) -> Optional[Dict[str, Any]]:
    """The manifest of a data-set folder, or None if there is none."""
    path = Path(out) / MANIFEST
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    try:
        manifest: Dict[str, Any] = json.loads(text)
        manifest["config"]
    except (ValueError, KeyError, TypeError):
        raise LmstarIOError(f"{path}: not a valid lmstar manifest (invalid JSON or no 'config')") from None
    return manifest


def _write_manifest(out: Path, cfg: GenerateConfig, shard_counts: Dict[str, Any], started: float) -> Dict[str, Any]:
    totals: Dict[str, Dict[str, int]] = {}
    for c in shard_counts.values():
        _merge(totals, c)
    summary = {k: sum(c[k] for c in totals.values()) for k in ("generated", "solved", "unsolved", "skipped")}
    manifest = {
        "format": "lmstar-expert-1",
        "lmstar_version": _lmstar.__version__,
        "config": asdict(cfg),
        "complete": len(shard_counts) == cfg.num_shards,
        "shards_done": len(shard_counts),
        "shards_total": cfg.num_shards,
        "totals": summary,
        "counts_by_n_p": dict(sorted(totals.items(), key=lambda kv: (int(kv[0].split(",")[0]), kv[0]))),
        "shard_counts": dict(sorted(shard_counts.items())),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "last_run_seconds": round(time.time() - started, 3),
    }
    tmp = out / f".{MANIFEST}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(manifest, indent=1) + "\n")
    os.replace(tmp, out / MANIFEST)
    return manifest


def _existing(out: Path, cfg: GenerateConfig) -> Dict[str, Any]:
    """Counts of the shards already in ``out`` (checks that they belong to this config)."""
    manifest = load_manifest(out)
    if manifest is not None:
        old = dict(manifest["config"])
        old["maps_from"] = tuple(old.get("maps_from", ()))
        new = asdict(cfg)
        for k, default in asdict(GenerateConfig()).items():  # keys newer than the data set
            old.setdefault(k, default)
        diff = [k for k in new if old.get(k) != new[k]]
        # Growing a data set keeps its shards when they are all full: shard k always holds maps
        # [k * maps_per_shard, (k + 1) * maps_per_shard).
        if diff == ["maps"] and isinstance(old.get("maps"), int) and new["maps"] > old["maps"] \
                and old["maps"] % cfg.maps_per_shard == 0:
            diff = []
        if diff:
            k = diff[0]
            raise InvalidInputError(
                f"{out} holds a data set generated with {k} = {old.get(k)!r}, not {new[k]!r}; "
                "use another --out folder or the same settings to resume")
    known: Dict[str, Any] = dict(manifest.get("shard_counts", {})) if manifest else {}
    counts: Dict[str, Any] = {}
    for path in list_shards(out):
        index = int(path.stem.split("-")[1])
        if index >= cfg.num_shards:
            raise InvalidInputError(f"{path} is not a shard of a {cfg.maps}-map data set")
        if path.name in known:
            counts[path.name] = known[path.name]
        else:  # written, but the run stopped before the manifest was updated
            table = read_shard(path, columns=["n", "p", "status"])
            counts[path.name] = _count(table.to_pylist())
    return counts


# ----------------------------------------------------------------------------------------------
# Running


def _local_results(cfg: GenerateConfig, maps: List[int], workers: int) -> Iterator[Tuple[int, List[Dict[str, Any]]]]:
    import multiprocessing as mp

    if workers <= 1:
        for m in maps:
            yield m, solve_map(cfg, m)
        return
    # Spawned, not forked: the workers start clean, whatever threads the parent holds.
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        yield from pool.imap_unordered(_solve_task, [(cfg, m) for m in maps])


def _solve_task(args: Tuple[GenerateConfig, int]) -> Tuple[int, List[Dict[str, Any]]]:
    cfg, m = args
    return m, solve_map(cfg, m)


def _ray_results(cfg: GenerateConfig, maps: List[int], address: str) -> Iterator[Tuple[int, List[Dict[str, Any]]]]:
    ray = connect(address)
    task = ray.remote(num_cpus=1)(_solve_task)
    pending = [task.remote((cfg, m)) for m in maps]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            yield ray.get(ref)


def generate(cfg: GenerateConfig, out: Path, *, workers: Optional[int] = None, ray_address: Optional[str] = None,
             progress: bool = True) -> Dict[str, Any]:
    """Generates (or resumes) the data set ``cfg`` in ``out``; returns the manifest."""
    from tqdm import tqdm

    cfg.validate()
    started = time.time()
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise LmstarIOError(f"cannot create {out}: {e.strerror or e}") from None
    shard_counts = _existing(out, cfg)
    # A shard, or the manifest, being written when a run was killed.
    for stale in [*out.glob(".shard-*.tmp-*"), *out.glob(f".{MANIFEST}.tmp-*")]:
        stale.unlink()
    manifest = _write_manifest(out, cfg, shard_counts, started)
    todo = [s for s in range(cfg.num_shards) if shard_name(s) not in shard_counts]
    maps = [m for s in todo for m in cfg.shard_maps(s)]
    if not maps:
        return manifest
    buffered: Dict[int, Dict[int, List[Dict[str, Any]]]] = {s: {} for s in todo}
    workers = workers or os.cpu_count() or 1
    results = _ray_results(cfg, maps, ray_address) if ray_address else _local_results(cfg, maps, workers)
    solved = attempted = 0
    with tqdm(total=len(maps), unit="map", desc="expert data", disable=not progress) as bar:
        for m, rows in results:
            shard = m // cfg.maps_per_shard
            buffered[shard][m] = rows
            solved += sum(r["status"] == "solved" for r in rows)
            attempted += sum(r["status"] not in ("skipped", "no_instance") for r in rows)
            bar.set_postfix(solved=f"{solved}/{attempted}", refresh=False)
            bar.update(1)
            if len(buffered[shard]) == len(cfg.shard_maps(shard)):
                shard_rows = [r for _, rs in sorted(buffered.pop(shard).items()) for r in rs]
                write_shard(out / shard_name(shard), shard_rows)
                shard_counts[shard_name(shard)] = _count(shard_rows)
                manifest = _write_manifest(out, cfg, shard_counts, started)
    return manifest

"""Training samples from an expert data set (SPEC section 5).

A sample is ``(instance, t, agent)``; its observation is rebuilt on the fly by the Rust
builder. For each solved instance with makespan ``T`` (transitions ``t = 0 .. T-1``) we take
``max(1, round(0.3 T))`` time steps and, at each, ``max(1, round(0.3 N))`` agents, drawn
without replacement from a generator seeded by ``(seed, map_index, N)`` -- so the samples do
not depend on the order in which instances are read. The split into training and held-out
data is by map.

:class:`ExpertSamples` is a ``SampleSource`` for the trainer: ``len()`` and
``batch(indices) -> (obs (B, 10, 32, 32) float32, expert action (B,), optimal action (B,))``.
It pickles without its Rust tables (DataLoader workers rebuild them on first use). Torch is
not needed here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, List, Optional, Sequence, Set, Tuple

import numpy as np
import numpy.typing as npt

from . import _lmstar
from ._lmstar import InvalidInputError, LmstarIOError
from .shards import grid_array, list_shards, paths_array, read_shard

__all__ = ["ExpertSamples", "SolvedInstance", "open_splits", "read_solved", "split_maps", "sample_indices",
           "STEP_FRACTION", "AGENT_FRACTION"]

#: Share of an instance's time steps that become samples (at least one).
STEP_FRACTION = 0.3
#: Share of the agents sampled at each chosen time step (at least one).
AGENT_FRACTION = 0.3

_COLUMNS = ["map_index", "p", "n", "status", "height", "width", "map", "goals", "steps", "paths"]


@dataclass(frozen=True)
class SolvedInstance:
    """A solved instance of the data set (cells ``(row, col)``)."""

    map_index: int
    p: float
    grid: npt.NDArray[np.bool_]
    goals: npt.NDArray[np.int64]
    paths: npt.NDArray[np.int64]  # (T + 1, N, 2), time-major

    @property
    def num_agents(self) -> int:
        return int(self.goals.shape[0])


def _shards(directory: Path) -> List[Path]:
    directory = Path(directory)
    if not directory.is_dir():
        raise LmstarIOError(f"{directory}: no such data-set folder")
    shards = list_shards(directory)
    if not shards:
        raise InvalidInputError(f"{directory}: no shard-*.parquet files (generate them with 'lmstar data generate')")
    return shards


def read_solved(directory: Path, maps: Optional[Set[int]] = None) -> List[SolvedInstance]:
    """The solved instances of a data-set folder (only maps in ``maps`` if given), in
    ``(map_index, N)`` order."""
    out: List[SolvedInstance] = []
    for path in _shards(directory):
        table = read_shard(path, columns=_COLUMNS)
        for row in table.to_pylist():
            if row["status"] != "solved" or (maps is not None and row["map_index"] not in maps):
                continue
            n = row["n"]
            try:
                grid = grid_array(row["map"], row["height"], row["width"])
                goals = np.asarray(row["goals"], dtype=np.int64).reshape(n, 2)
                paths = paths_array(row["paths"], row["steps"], n)
            except ValueError:
                raise LmstarIOError(f"{path}: map {row['map_index']}, N = {n}: inconsistent array sizes") from None
            out.append(SolvedInstance(row["map_index"], row["p"], grid, goals, paths))
    out.sort(key=lambda s: (s.map_index, s.num_agents))
    return out


def map_indices(directory: Path) -> List[int]:
    """Every map index present in a data-set folder, sorted."""
    found: Set[int] = set()
    for path in _shards(directory):
        found.update(read_shard(path, columns=["map_index"]).column("map_index").to_pylist())
    return sorted(found)


def split_maps(maps: Sequence[int], test_fraction: float, seed: int) -> Tuple[List[int], List[int]]:
    """Splits map indices into ``(train, test)``: ``max(1, round(fraction * M))`` test maps
    drawn with ``seed`` (at least one map stays for training)."""
    if not 0 < test_fraction < 1:
        raise InvalidInputError(f"test_fraction must be in (0, 1), got {test_fraction}")
    maps = sorted(maps)
    if len(maps) < 2:
        raise InvalidInputError(f"a split by map needs at least 2 maps, the data set has {len(maps)}")
    k = min(len(maps) - 1, max(1, round(test_fraction * len(maps))))
    order = np.random.default_rng([seed, 0x73706C74]).permutation(len(maps))
    test = sorted(maps[i] for i in order[:k])
    chosen = set(test)
    return [m for m in maps if m not in chosen], test


def sample_indices(instances: Sequence[SolvedInstance], seed: int) -> npt.NDArray[np.int64]:
    """The ``(S, 3)`` array of samples ``(instance, t, agent)`` of the 30 % / 30 % rule."""
    parts: List[npt.NDArray[np.int64]] = []
    for k, inst in enumerate(instances):
        n, transitions = inst.num_agents, inst.paths.shape[0] - 1
        rng = np.random.default_rng([seed, inst.map_index, n])
        ts = np.sort(rng.choice(transitions, size=max(1, round(STEP_FRACTION * transitions)), replace=False))
        per_t = max(1, round(AGENT_FRACTION * n))
        for t in ts:
            agents = np.sort(rng.choice(n, size=per_t, replace=False))
            block = np.empty((per_t, 3), dtype=np.int64)
            block[:, 0], block[:, 1], block[:, 2] = k, t, agents
            parts.append(block)
    return np.concatenate(parts) if parts else np.zeros((0, 3), dtype=np.int64)


class ExpertSamples:
    """The samples of some solved instances, as a ``SampleSource``."""

    def __init__(self, instances: Sequence[SolvedInstance], seed: int = 0, cache: Optional[int] = None) -> None:
        self.instances = list(instances)
        self.seed = seed
        # Observation tables of up to `cache` instances stay in memory (about 2 KB per agent
        # each); by default all of them, up to 8192 instances.
        self.cache = cache if cache is not None else max(1, min(len(self.instances), 8192))
        self.samples = sample_indices(self.instances, seed)
        self._builder: Any = None

    def __len__(self) -> int:
        return int(self.samples.shape[0])

    def __getstate__(self) -> Any:
        state = dict(self.__dict__)
        state["_builder"] = None  # the Rust tables are rebuilt in the receiving process
        return state

    def _rust(self) -> Any:
        if self._builder is None:
            builder = _lmstar.SampleBuilder(self.cache)
            for inst in self.instances:
                builder.add(inst.grid, inst.goals, inst.paths)
            self._builder = builder
        return self._builder

    def batch(self, indices: Iterable[int]) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """``(obs (B, 10, 32, 32), expert action (B,), optimal-policy action (B,))``."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise InvalidInputError(f"sample indices must be in [0, {len(self)}), got {idx.min()}..{idx.max()}")
        rows = self.samples[idx]
        obs, expert, optimal = self._rust().fill(
            np.ascontiguousarray(rows[:, 0]), np.ascontiguousarray(rows[:, 1]), np.ascontiguousarray(rows[:, 2]))
        return obs, expert, optimal

    def labels(self) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """``(expert actions, optimal-policy actions)`` of every sample, computed from the
        paths and the distance tables (no observations)."""
        expert = np.empty(len(self), dtype=np.int64)
        optimal = np.empty(len(self), dtype=np.int64)
        # The samples are grouped by instance, in instance order (see sample_indices).
        bounds = np.searchsorted(self.samples[:, 0], np.arange(len(self.instances) + 1))
        for k, inst in enumerate(self.instances):
            sel = np.arange(bounds[k], bounds[k + 1])
            if not sel.size:
                continue
            t, a = self.samples[sel, 1], self.samples[sel, 2]
            d = inst.paths[t + 1, a] - inst.paths[t, a]
            expert[sel] = _ACTION_OF_DELTA[d[:, 0] + 1, d[:, 1] + 1]
            obs = _lmstar.ObservationBuilder(inst.grid, inst.goals)
            for tt in np.unique(t):
                at = t == tt
                optimal[sel[at]] = obs.optimal_actions(inst.paths[tt])[a[at]]
        return expert, optimal


# Action of a (d_row, d_col) move, indexed [d_row + 1, d_col + 1] (-1 where not a move).
_ACTION_OF_DELTA = np.array([[-1, 1, -1], [3, 0, 4], [-1, 2, -1]], dtype=np.int64)


def open_splits(data_dir: Path, *, test_fraction: float = 0.1, seed: int = 0,
                cache: Optional[int] = None) -> Tuple[ExpertSamples, ExpertSamples]:
    """``(train, test)`` sample sources of a data-set folder, split by map."""
    train_maps, test_maps = split_maps(map_indices(Path(data_dir)), test_fraction, seed)
    train = read_solved(Path(data_dir), set(train_maps))
    test = read_solved(Path(data_dir), set(test_maps))
    if not train or not test:
        raise InvalidInputError(f"{data_dir}: the split by map left no solved instance in the "
                                f"{'training' if not train else 'held-out'} part; generate more maps")
    return ExpertSamples(train, seed, cache), ExpertSamples(test, seed, cache)

"""Training samples from an expert data set (docs/data.md).

A sample is ``(instance, t, agent)``; its observation is rebuilt on the fly by the Rust
builder. For each solved instance with makespan ``T`` (transitions ``t = 0 .. T-1``) we take
``max(1, round(0.3 T))`` time steps and, at each, ``max(1, round(0.3 N))`` agents, drawn
without replacement from a generator seeded by ``(seed, map_index, N)`` -- so the samples do
not depend on the order in which instances are read. The split into training and held-out
data is by map.

:class:`ExpertSamples` is a ``SampleSource`` for the trainer: ``len()`` and
``batch(indices) -> (obs float32, expert action (B,), optimal action (B,))``.
It pickles without its Rust tables (DataLoader workers rebuild them on first use). Torch is
not needed here.

Two observation kinds (``observation=``):

- ``"paper"`` (default): the whole-map ``(B, 10, 32, 32)`` observation of docs/architecture.md,
  "Observations and the expert data", on every sample of the 30 % / 30 % rule;
- ``"local"``: the agent-centred ``(B, 8, 11, 11)`` window (any map size), by default only on
  the *interacting* samples -- those with another agent within ``radius`` (Manhattan) steps of
  the sampled agent at ``t``. The expert's uncoupled agents follow ``phi_i``, so the other
  samples teach nothing the planner does not already do (and LM* asks its model only about
  agents within its gate radius, 2 by default). The filter is one pass over the 30 % / 30 %
  candidates, in instance order and chunks, when the source is built: the result depends only
  on the instances, ``seed`` and ``radius``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Set, Tuple

import numpy as np
import numpy.typing as npt

from .. import _lmstar
from .._lmstar import InvalidInputError, LmstarIOError
from .shards import grid_array, list_shards, paths_array, read_shard

__all__ = ["ExpertSamples", "SolvedInstance", "open_splits", "read_solved", "split_maps", "sample_indices",
           "map_indices", "split_instances", "OBSERVATION_KINDS", "STEP_FRACTION", "AGENT_FRACTION", "DEFAULT_RADIUS"]

#: Share of an instance's time steps that become samples (at least one).
STEP_FRACTION = 0.3
#: Share of the agents sampled at each chosen time step (at least one).
AGENT_FRACTION = 0.3

#: The observation kinds of :class:`ExpertSamples`.
OBSERVATION_KINDS = ("paper", "local")
#: Default "interacting" radius of the local kind: another agent within this many steps.
DEFAULT_RADIUS = 2
#: Training targets of local samples: the expert's move, or the look-ahead target (see ExpertSamples).
LABELS = ("expert", "lookahead")
# Samples per fill_local call of the interacting filter.
_FILTER_CHUNK = 4096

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
    """The samples of some solved instances, as a ``SampleSource``.

    ``observation`` is ``"paper"`` (``batch`` returns ``(B, 10, 32, 32)``, maps up to 32 x 32)
    or ``"local"`` (``(B, 8, 11, 11)``, any map size). ``interacting_only`` (default: True for
    the local kind, False for the paper kind) keeps only the samples whose agent has another
    agent within ``radius`` Manhattan steps at ``t``; ``candidates`` is then the number of
    30 % / 30 % samples before the filter.
    """

    def __init__(self, instances: Sequence[SolvedInstance], seed: int = 0, cache: Optional[int] = None, *,
                 observation: str = "paper", interacting_only: Optional[bool] = None,
                 radius: int = DEFAULT_RADIUS, label: str = "expert", horizon: int = 3) -> None:
        if label not in LABELS or (label != "expert" and observation != "local"):
            raise InvalidInputError(f"label must be one of {', '.join(LABELS)} (lookahead: local observation only), "
                                    f"got {label!r}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise InvalidInputError(f"horizon must be an integer >= 1, got {horizon!r}")
        self.label, self.horizon = label, int(horizon)
        if observation not in OBSERVATION_KINDS:
            raise InvalidInputError(f"observation must be one of {', '.join(OBSERVATION_KINDS)}, got {observation!r}")
        if isinstance(radius, bool) or not isinstance(radius, (int, np.integer)) or radius < 0:
            raise InvalidInputError(f"radius must be an integer >= 0, got {radius!r}")
        self.instances = list(instances)
        self.seed = seed
        self.observation = observation
        self.interacting_only = bool(observation == "local" if interacting_only is None else interacting_only)
        self.radius = int(radius)
        # Observation tables of up to `cache` instances stay in memory (about 2 KB per agent
        # each); by default all of them, up to 8192 instances.
        self.cache = cache if cache is not None else max(1, min(len(self.instances), 8192))
        self.samples = sample_indices(self.instances, seed)
        self.candidates = int(self.samples.shape[0])
        self._builder: Any = None
        if self.interacting_only:
            self.samples = self.samples[self._interacting_mask(self.samples)]

    def __len__(self) -> int:
        return int(self.samples.shape[0])

    def __getstate__(self) -> Any:
        state = dict(self.__dict__)
        state["_builder"] = None  # the Rust tables are rebuilt in the receiving process
        return state

    def _new_builder(self, observation: str, capacity: int) -> Any:
        builder = _lmstar.SampleBuilder(capacity, observation=observation)
        for inst in self.instances:
            builder.add(inst.grid, inst.goals, inst.paths)
        return builder

    def _rust(self) -> Any:
        if self._builder is None:
            self._builder = self._new_builder(self.observation, self.cache)
        return self._builder

    def _interacting_mask(self, rows: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """Whether each sample ``(instance, t, agent)`` of ``rows`` has another agent within
        ``radius`` steps. One pass in chunks, with a builder of its own: the rows are in instance
        order, so a small table cache suffices and the source's own cache stays empty."""
        mask = np.zeros(len(rows), dtype=bool)
        if not len(rows):
            return mask
        builder = self._new_builder("local", 64)
        for start in range(0, len(rows), _FILTER_CHUNK):
            chunk = rows[start:start + _FILTER_CHUNK]
            mask[start:start + len(chunk)] = builder.fill_local(
                np.ascontiguousarray(chunk[:, 0]), np.ascontiguousarray(chunk[:, 1]),
                np.ascontiguousarray(chunk[:, 2]), radius=self.radius)[5]
        return mask

    def _rows(self, indices: Iterable[int]) -> npt.NDArray[np.int64]:
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise InvalidInputError(f"sample indices must be in [0, {len(self)}), got {idx.min()}..{idx.max()}")
        return self.samples[idx]

    def batch(self, indices: Iterable[int]) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int64],
                                                     npt.NDArray[np.int64]]:
        """``(obs, expert action (B,), optimal-policy action (B,))``; ``obs`` is
        ``(B, 10, 32, 32)`` (paper) or ``(B, 8, 11, 11)`` (local)."""
        rows = self._rows(indices)
        inst, t, agent = (np.ascontiguousarray(rows[:, k]) for k in range(3))
        if self.observation == "local":
            obs, expert, optimal = self._rust().fill_local(inst, t, agent, radius=self.radius)[:3]
            if self.label == "lookahead":
                expert = self._lookahead(inst, t, agent)
        else:
            obs, expert, optimal = self._rust().fill(inst, t, agent)
        return obs, expert, optimal

    def _lookahead(self, inst: npt.NDArray[np.int64], t: npt.NDArray[np.int64],
                   agent: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        out: npt.NDArray[np.int64] = np.asarray(
            self._rust().lookahead_targets(inst, t, agent, horizon=self.horizon), dtype=np.int64)
        return out

    def targets(self, indices: Iterable[int]) -> npt.NDArray[np.int64]:
        """The training targets of these samples, as :meth:`batch` labels them, without building
        observations: the expert's action (``label="expert"``, from the paths) or the look-ahead
        target (``label="lookahead"``)."""
        rows = self._rows(indices)
        if self.label == "lookahead":
            return self._lookahead(*(np.ascontiguousarray(rows[:, k]) for k in range(3)))
        expert = np.empty(len(rows), dtype=np.int64)
        for k in np.unique(rows[:, 0]):
            sel = np.flatnonzero(rows[:, 0] == k)
            expert[sel] = _expert_actions(self.instances[int(k)].paths, rows[sel, 1], rows[sel, 2])
        return expert

    def local_batch(self, indices: Iterable[int]) -> Tuple[npt.NDArray[Any], ...]:
        """Everything the local builder gives for these samples (local kind only):
        ``(obs (B, 8, 11, 11), expert, optimal, avoid, shortest (B, 5) bool, interacting (B,) bool)``,
        see :meth:`lmstar._lmstar.SampleBuilder.fill_local`."""
        if self.observation != "local":
            raise InvalidInputError("local_batch needs ExpertSamples(..., observation='local')")
        rows = self._rows(indices)
        out: Tuple[npt.NDArray[Any], ...] = self._rust().fill_local(
            *(np.ascontiguousarray(rows[:, k]) for k in range(3)), radius=self.radius)
        return out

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
            expert[sel] = _expert_actions(inst.paths, t, a)
            if max(inst.grid.shape) > 32:  # beyond the paper observation's tables: the local builder
                local = _lmstar.SampleBuilder(1, "local")
                local.add(inst.grid, inst.goals, inst.paths)
                zeros = np.zeros(sel.size, np.int64)
                optimal[sel] = local.fill_local(zeros, t.astype(np.int64), a.astype(np.int64))[2]
                continue
            obs = _lmstar.ObservationBuilder(inst.grid, inst.goals)
            for tt in np.unique(t):
                at = t == tt
                optimal[sel[at]] = obs.optimal_actions(inst.paths[tt])[a[at]]
        return expert, optimal


# Action of a (d_row, d_col) move, indexed [d_row + 1, d_col + 1] (-1 where not a move).
_ACTION_OF_DELTA = np.array([[-1, 1, -1], [3, 0, 4], [-1, 2, -1]], dtype=np.int64)


def _expert_actions(paths: npt.NDArray[Any], t: npt.NDArray[np.int64],
                    agent: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """The expert's actions ``t -> t + 1`` of ``agent`` in one instance's ``(T, N, 2)`` paths."""
    d = paths[t + 1, agent] - paths[t, agent]
    out: npt.NDArray[np.int64] = _ACTION_OF_DELTA[d[:, 0] + 1, d[:, 1] + 1]
    return out


def split_instances(data_dir: "Path | str | Sequence[Path | str]", *, test_fraction: float = 0.1,
                    seed: int = 0) -> Tuple[List[SolvedInstance], List[SolvedInstance]]:
    """The solved instances of the ``(train, test)`` maps of a data-set folder (the split of
    :func:`open_splits`). Given several folders (a training mix, e.g. random maps, rooms and
    mazes), each is split by map on its own with the same fraction and seed and the parts are
    concatenated in the order given."""
    if not isinstance(data_dir, (str, Path)):
        train_all: List[SolvedInstance] = []
        test_all: List[SolvedInstance] = []
        for d in data_dir:
            tr, te = split_instances(d, test_fraction=test_fraction, seed=seed)
            train_all.extend(tr)
            test_all.extend(te)
        if not train_all:
            raise InvalidInputError("no data-set folder given")
        return train_all, test_all
    train_maps, test_maps = split_maps(map_indices(Path(data_dir)), test_fraction, seed)
    train = read_solved(Path(data_dir), set(train_maps))
    test = read_solved(Path(data_dir), set(test_maps))
    if not train or not test:
        raise InvalidInputError(f"{data_dir}: the split by map left no solved instance in the "
                                f"{'training' if not train else 'held-out'} part; generate more maps")
    return train, test


def open_splits(data_dir: "Path | str | Sequence[Path | str]", *, test_fraction: float = 0.1, seed: int = 0,
                cache: Optional[int] = None,
                observation: str = "paper", interacting_only: Optional[bool] = None,
                radius: int = DEFAULT_RADIUS, label: str = "expert",
                horizon: int = 3) -> Tuple[ExpertSamples, ExpertSamples]:
    """``(train, test)`` sample sources of a data-set folder (or of several, see
    :func:`split_instances`), split by map (the observation kind and the interacting filter as
    for :class:`ExpertSamples`, on both parts)."""
    train, test = split_instances(data_dir, test_fraction=test_fraction, seed=seed)
    kw: Dict[str, Any] = {"observation": observation, "interacting_only": interacting_only, "radius": radius,
                          "label": label, "horizon": horizon}
    return ExpertSamples(train, seed, cache, **kw), ExpertSamples(test, seed, cache, **kw)

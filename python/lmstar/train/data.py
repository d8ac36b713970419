"""Data plumbing for training: the :class:`SampleSource` protocol, batch-level datasets and
samplers, and held-out evaluation.

A batch is one ``source.batch(indices)`` call, made inside DataLoader workers (a SampleSource
must pickle). The order of an epoch is a pure function of ``(seed, epoch, rank, world)``, so a
run resumed mid-epoch replays exactly the batches it had not seen.
"""

from __future__ import annotations

from typing import Any, Iterator, List, Protocol, Tuple

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset, Sampler

__all__ = ["SampleSource", "SubsetSource", "SourceBatches", "EpochBatches", "make_loader", "shard_batches",
           "evaluate"]


class SampleSource(Protocol):
    """Samples by index: ``batch(indices) -> (obs (B,10,32,32) float32, expert action (B,) int64,
    optimal-policy action (B,) int64)``; actions ``0 wait, 1 up, 2 down, 3 left, 4 right``."""

    def __len__(self) -> int: ...

    def batch(self, indices: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]: ...


class SubsetSource:
    """A random subset of ``size`` samples of ``source`` (drawn with ``seed``, kept in order)."""

    def __init__(self, source: SampleSource, size: int, seed: int) -> None:
        self.source = source
        rng = np.random.default_rng([seed, 0x5EB5E7])
        self.indices = np.sort(rng.choice(len(source), size=min(size, len(source)), replace=False))

    def __len__(self) -> int:
        return len(self.indices)

    def batch(self, indices: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.source.batch(self.indices[np.asarray(indices, dtype=np.int64)])


class SourceBatches(Dataset[Tuple[torch.Tensor, torch.Tensor, torch.Tensor]]):
    """A map-style dataset whose items are whole batches: ``ds[indices] = source.batch(indices)``."""

    def __init__(self, source: SampleSource) -> None:
        self.source = source

    def __len__(self) -> int:
        return len(self.source)

    def __getitem__(self, indices: Any) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        obs, expert, optimal = self.source.batch(np.asarray(indices, dtype=np.int64))
        return torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)), \
            torch.from_numpy(np.asarray(expert, dtype=np.int64)), torch.from_numpy(np.asarray(optimal, dtype=np.int64))


class EpochBatches(Sampler[np.ndarray]):
    """This process's batches of one epoch (int64 index arrays); ``skip`` drops the first
    batches (resuming mid-epoch).

    The order is :class:`torch.utils.data.DistributedSampler`'s: a ``torch.randperm`` seeded
    with ``seed + epoch``, padded with its own head to a multiple of ``world``, then every
    ``world``-th index from ``rank``; every process gets the same number of batches. It is
    kept as one numpy array rather than a list of Python ints, so 23 M samples cost 184 MB,
    not gigabytes.
    """

    def __init__(self, n: int, batch_size: int, *, rank: int, world: int, seed: int, epoch: int,
                 skip: int = 0, shuffle: bool = True) -> None:
        self.n, self.batch_size, self.rank, self.world, self.seed, self.shuffle = \
            n, batch_size, rank, world, seed, shuffle
        self.set_epoch(epoch, skip)

    def set_epoch(self, epoch: int, skip: int = 0) -> None:
        """Switches to another epoch (the DataLoader, and its workers, stay)."""
        n, world = self.n, self.world
        if self.shuffle:
            gen = torch.Generator()
            gen.manual_seed(self.seed + epoch)
            order = torch.randperm(n, generator=gen).numpy()
        else:
            order = np.arange(n, dtype=np.int64)
        per_rank = -(-n // world)
        if per_rank * world > n:
            order = np.concatenate([order, np.resize(order, per_rank * world - n)])
        self.order = order[self.rank::world]
        self.skip = skip

    def __len__(self) -> int:
        return max(0, -(-len(self.order) // self.batch_size) - self.skip)

    def __iter__(self) -> Iterator[np.ndarray]:
        for start in range(self.skip * self.batch_size, len(self.order), self.batch_size):
            yield self.order[start:start + self.batch_size]

    @property
    def batches(self) -> List[List[int]]:
        """The remaining batches as lists (for tests and inspection)."""
        return [b.tolist() for b in self]


def make_loader(source: SampleSource, sampler: Any, workers: int, seed: int,
                device: torch.device) -> DataLoader[Any]:
    """A DataLoader of whole batches. Workers persist across epochs (so a SampleSource keeps
    its per-instance caches warm); iterate it again after changing the sampler's epoch."""
    # A private generator: creating the iterator must not consume the global torch RNG, or a
    # resumed run would diverge from an uninterrupted one.
    gen = torch.Generator()
    gen.manual_seed(seed)
    return DataLoader(SourceBatches(source), sampler=sampler, batch_size=None, num_workers=workers,
                      generator=gen, pin_memory=device.type == "cuda", persistent_workers=workers > 0)


def shard_batches(n: int, batch_size: int, *, rank: int, world: int) -> List[np.ndarray]:
    """This process's share of ``n`` held-out samples, in order, as batches."""
    mine = np.arange(n, dtype=np.int64)[rank::world]
    return [mine[i:i + batch_size] for i in range(0, len(mine), batch_size)]


@torch.no_grad()
def evaluate(model: nn.Module, loader: DataLoader[Any], *, device: torch.device, majority: int = 0,
             autocast: bool = False) -> List[float]:
    """Summed counts over the batches of ``loader`` (this process's share of the held-out
    samples, see :func:`shard_batches`): ``[samples, model correct, loss sum, optimal-policy
    correct, majority-class correct]`` (reduce them across processes)."""
    model.eval()
    counts = [0.0] * 5
    for obs, expert, optimal in loader:
        obs, expert_d = obs.to(device, non_blocking=True), expert.to(device, non_blocking=True)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=autocast):
            logits = model(obs)
        counts[0] += len(expert)
        counts[1] += float((logits.argmax(1) == expert_d).sum())
        counts[2] += float(nn.functional.cross_entropy(logits.float(), expert_d, reduction="sum"))
        counts[3] += float((optimal == expert).sum())
        counts[4] += float((expert == majority).sum())
    model.train()
    return counts



"""A small synthetic :class:`lmstar.train.data.SampleSource` for the training tests.

Each sample's expert action is encoded in its observation: channel 3 (the cost-to-go field)
is a ramp that falls towards the action's direction (flat for "wait"), under noise, and the
other channels are random clutter. The classes are imbalanced (wait 40 %, each move 15 %), so
the majority-class baseline is 0.4, and the "optimal-policy action" agrees with the expert on
about 70 % of samples plus chance. Samples are a pure function of (seed, index), so a source
pickles into DataLoader workers and a batch is the same wherever it is built.

:class:`SyntheticLocalSource` is the same for the agent-centred ``(B, 8, 11, 11)`` observation
(channel 1 is the ramp); ``open_splits(..., observation="local")`` returns it.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

_PROBS = np.array([0.4, 0.15, 0.15, 0.15, 0.15])
_RAMP = np.linspace(-1.0, 1.0, 32, dtype=np.float32)
# Direction each action descends: up = towards row 0, down = towards row 31, left/right on columns.
_FIELDS = np.stack([
    np.zeros((32, 32), np.float32),
    np.repeat(_RAMP[:, None], 32, 1),
    -np.repeat(_RAMP[:, None], 32, 1),
    np.repeat(_RAMP[None, :], 32, 0),
    -np.repeat(_RAMP[None, :], 32, 0),
])


class SyntheticSource:
    """``n`` samples; ``batch(indices) -> (obs, expert, optimal)`` as the training loop expects."""

    def __init__(self, n: int, seed: int) -> None:
        self.n = n
        self.seed = seed

    def __len__(self) -> int:
        return self.n

    def batch(self, indices: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs = np.empty((len(indices), 10, 32, 32), np.float32)
        expert = np.empty(len(indices), np.int64)
        optimal = np.empty(len(indices), np.int64)
        for k, i in enumerate(np.asarray(indices)):
            if not 0 <= i < self.n:
                raise IndexError(i)
            rng = np.random.default_rng([self.seed, int(i)])
            label = int(rng.choice(5, p=_PROBS))
            obs[k] = (rng.random((10, 32, 32), dtype=np.float32) < 0.1).astype(np.float32)
            obs[k, 3] = 0.5 + 0.4 * _FIELDS[label] + 0.2 * rng.standard_normal((32, 32), dtype=np.float32)
            expert[k] = label
            optimal[k] = label if rng.random() < 0.7 else int(rng.integers(5))
        return obs, expert, optimal


_LOCAL_RAMP = np.linspace(-1.0, 1.0, 11, dtype=np.float32)
_LOCAL_FIELDS = np.stack([
    np.zeros((11, 11), np.float32),
    np.repeat(_LOCAL_RAMP[:, None], 11, 1),
    -np.repeat(_LOCAL_RAMP[:, None], 11, 1),
    np.repeat(_LOCAL_RAMP[None, :], 11, 0),
    -np.repeat(_LOCAL_RAMP[None, :], 11, 0),
])


class SyntheticLocalSource(SyntheticSource):
    """Like :class:`SyntheticSource`, with ``(B, 8, 11, 11)`` observations."""

    def batch(self, indices: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs = np.empty((len(indices), 8, 11, 11), np.float32)
        expert = np.empty(len(indices), np.int64)
        optimal = np.empty(len(indices), np.int64)
        for k, i in enumerate(np.asarray(indices)):
            if not 0 <= i < self.n:
                raise IndexError(i)
            rng = np.random.default_rng([self.seed, int(i), 8])
            label = int(rng.choice(5, p=_PROBS))
            obs[k] = (rng.random((8, 11, 11), dtype=np.float32) < 0.1).astype(np.float32)
            obs[k, 1] = 0.4 * _LOCAL_FIELDS[label] + 0.2 * rng.standard_normal((11, 11), dtype=np.float32)
            expert[k] = label
            optimal[k] = label if rng.random() < 0.7 else int(rng.integers(5))
        return obs, expert, optimal


def open_splits(data_dir: str, *, test_fraction: float, seed: int, observation: str = "paper",
                interacting_only: bool = True, radius: int = 2) -> Tuple[SyntheticSource, SyntheticSource]:
    """The ``[data] source`` hook for tests: ``data_dir`` is ``"<n>"``, the total sample count;
    ``observation="local"`` gives agent-centred observations (the filter arguments are ignored)."""
    n = int(data_dir)
    n_test = max(1, int(round(n * test_fraction)))
    kind = SyntheticLocalSource if observation == "local" else SyntheticSource
    return kind(n - n_test, seed), kind(n_test, seed + 1)


def open_paper_splits(data_dir: str, *, test_fraction: float, seed: int) -> Tuple[SyntheticSource, SyntheticSource]:
    """A source hook that knows only the paper observation (no ``observation=`` argument)."""
    return open_splits(data_dir, test_fraction=test_fraction, seed=seed)

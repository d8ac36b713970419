"""The training loop's counters and position, as a checkpoint stores them (no torch)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List

__all__ = ["EpochCounts", "RunState"]


@dataclass
class EpochCounts:
    """Sums over an epoch's training samples so far (all processes' after an all-reduce).
    A checkpoint stores them as ``running`` in the order of :meth:`to_list`."""

    samples: float = 0.0
    correct: float = 0.0
    loss_sum: float = 0.0
    optimal_correct: float = 0.0
    labels: List[float] = field(default_factory=lambda: [0.0] * 5)

    def to_list(self) -> List[float]:
        return [self.samples, self.correct, self.loss_sum, self.optimal_correct, *self.labels]

    @classmethod
    def from_list(cls, values: List[float]) -> "EpochCounts":
        v = [float(x) for x in values]
        return cls(v[0], v[1], v[2], v[3], v[4:9])

    def add(self, n: int, correct: float, loss: float, optimal_correct: float, labels: Any) -> None:
        self.samples += n
        self.correct += correct
        self.loss_sum += loss * n
        self.optimal_correct += optimal_correct
        for k, v in enumerate(labels[:5]):
            self.labels[k] += float(v)


@dataclass
class RunState:
    """Where a run is: optimizer steps, epochs done, batches done in the current epoch, the
    loss window of the next step record, and the epoch records so far. A checkpoint stores it
    as a table with these keys (``window`` as ``[loss sum, steps]``)."""

    step: int = 0
    epoch: int = 0
    batch_in_epoch: int = 0
    window_loss: float = 0.0
    window_steps: int = 0
    history: List[Dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> Dict[str, Any]:
        return {"step": self.step, "epoch": self.epoch, "batch_in_epoch": self.batch_in_epoch,
                "window": [self.window_loss, self.window_steps], "history": list(self.history)}

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "RunState":
        return cls(int(d["step"]), int(d["epoch"]), int(d["batch_in_epoch"]), float(d["window"][0]),
                   int(d["window"][1]), list(d["history"]))

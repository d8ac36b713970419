"""Training reports: the JSONL metrics log and the PNG of loss and accuracy curves."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List

from .checkpoint import write_atomic

__all__ = ["MetricsLog", "plot_curves"]


class MetricsLog:
    """``metrics.jsonl``: one JSON object per line, each with ``kind`` (``step`` or ``epoch``)
    and ``step``. Only the writing process (rank 0) appends."""

    def __init__(self, path: Path, *, enabled: bool = True) -> None:
        self.path = path
        self.enabled = enabled

    def truncate_after(self, step: int) -> None:
        """Drops records past ``step`` (left by a run that stopped after its last checkpoint),
        so a resumed run's log reads as if it had never stopped."""
        if not self.enabled or not self.path.exists():
            return
        keep = [line for line in self.read_lines() if json.loads(line).get("step", 0) <= step]
        write_atomic(self.path, "".join(line + "\n" for line in keep).encode())

    def reset(self) -> None:
        """Starts an empty log (a new run)."""
        if self.enabled:
            write_atomic(self.path, b"")

    def read_lines(self) -> List[str]:
        return [line for line in self.path.read_text().splitlines() if line.strip()]

    def records(self) -> List[Dict[str, Any]]:
        """All records so far."""
        return [json.loads(line) for line in self.read_lines()] if self.path.exists() else []

    def write(self, record: Dict[str, Any]) -> None:
        """Appends one record."""
        if self.enabled:
            with open(self.path, "a") as f:
                f.write(json.dumps(record, sort_keys=True) + "\n")


def plot_curves(records: List[Dict[str, Any]], path: Path, title: str = "") -> None:
    """Writes a PNG: training loss against step (left), accuracies against epoch (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r for r in records if r.get("kind") == "step"]
    epochs = [r for r in records if r.get("kind") == "epoch"]
    fig, (ax_loss, ax_acc) = plt.subplots(1, 2, figsize=(10, 4))
    if steps:
        ax_loss.plot([r["step"] for r in steps], [r["loss"] for r in steps], label="train (running)")
    if epochs:
        ax_loss.plot([r["step"] for r in epochs], [r["test_loss"] for r in epochs], "o-", label="held-out maps")
        xs = [r["epoch"] for r in epochs]
        for key, label in (("train_acc", "train"), ("test_acc", "held-out maps"),
                           ("optimal_policy_acc", "optimal policy (held-out)"),
                           ("majority_acc", "majority class (held-out)")):
            ax_acc.plot(xs, [r[key] for r in epochs], "o-", label=label)
    ax_loss.set(xlabel="step", ylabel="cross-entropy", title="loss")
    ax_acc.set(xlabel="epoch", ylabel="top-1 accuracy", title="accuracy", ylim=(0, 1))
    for ax in (ax_loss, ax_acc):
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)

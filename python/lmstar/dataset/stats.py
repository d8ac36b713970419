"""``lmstar data stats``: a summary of an expert data set, and the paper's Fig. 3 (solved
instances against N for each obstacle probability)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

from .samples import ExpertSamples, read_solved
from .shards import list_shards, read_shard

__all__ = ["dataset_stats", "plot_solved_by_n", "format_stats"]

ACTION_NAMES = ("wait", "up", "down", "left", "right")


def dataset_stats(directory: Path, seed: int = 0) -> Dict[str, Any]:
    """Counts of instances by status, N and p, the samples of the 30 % / 30 % rule and their
    action histogram (expert and optimal policy), and the agreement of the two."""
    from .samples import _shards

    rows: List[Dict[str, Any]] = []
    for path in _shards(Path(directory)):
        rows.extend(read_shard(path, columns=["map_index", "p", "n", "status", "runtime_s"]).to_pylist())
    status = Counter(r["status"] for r in rows)
    p_of_map = {r["map_index"]: r["p"] for r in rows}
    solved_by: Dict[str, Dict[str, int]] = {}
    for r in rows:
        if r["status"] == "solved":
            by_p = solved_by.setdefault(f"{r['p']:.1f}", {})
            by_p[str(r["n"])] = by_p.get(str(r["n"]), 0) + 1
    samples = ExpertSamples(read_solved(Path(directory)), seed)
    expert, optimal = samples.labels() if len(samples) else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    hist = np.bincount(expert, minlength=5)
    opt_hist = np.bincount(optimal, minlength=5)
    attempted = sum(v for k, v in status.items() if k not in ("skipped", "no_instance"))
    return {
        "folder": str(directory),
        "shards": len(list_shards(Path(directory))),
        "maps": len(p_of_map),
        "instances": len(rows),
        "attempted": attempted,
        "status": dict(sorted(status.items())),
        "solve_rate": status.get("solved", 0) / attempted if attempted else 0.0,
        "expert_seconds": round(sum(r["runtime_s"] or 0.0 for r in rows), 3),
        "maps_by_p": {f"{p:.1f}": c for p, c in sorted(Counter(p_of_map.values()).items())},
        "solved_by_n": dict(sorted(Counter(str(r["n"]) for r in rows if r["status"] == "solved").items(),
                                   key=lambda kv: int(kv[0]))),
        "solved_by_p_n": dict(sorted(solved_by.items())),
        "samples": len(samples),
        "sample_seed": seed,
        "actions": {name: int(c) for name, c in zip(ACTION_NAMES, hist)},
        "optimal_actions": {name: int(c) for name, c in zip(ACTION_NAMES, opt_hist)},
        "optimal_policy_agreement": float((expert == optimal).mean()) if len(samples) else 0.0,
    }


def format_stats(s: Dict[str, Any]) -> str:
    """The summary as text."""
    lines = [
        f"data set        {s['folder']} ({s['shards']} shards, {s['maps']} maps)",
        f"instances       {s['instances']} ({s['attempted']} attempted)",
        "status          " + ", ".join(f"{k} {v}" for k, v in s["status"].items()),
        f"solve rate      {100 * s['solve_rate']:.1f} %  (expert time {s['expert_seconds']:.1f} s)",
        "maps by p       " + ", ".join(f"{p}: {c}" for p, c in s["maps_by_p"].items()),
        "solved by N     " + ", ".join(f"{n}: {c}" for n, c in s["solved_by_n"].items()),
        f"samples         {s['samples']} (30 % of time steps x 30 % of agents, seed {s['sample_seed']})",
    ]
    total = max(1, s["samples"])
    lines.append("expert actions  " + ", ".join(f"{a} {100 * c / total:.1f} %" for a, c in s["actions"].items()))
    lines.append(f"optimal policy  agrees with the expert on {100 * s['optimal_policy_agreement']:.1f} % "
                 "of the samples")
    return "\n".join(lines)


def plot_solved_by_n(s: Dict[str, Any], path: Path, title: Optional[str] = None) -> None:
    """Solved instances against N, one line per obstacle probability (the paper's Fig. 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    top = 0
    for p, by_n in s["solved_by_p_n"].items():
        ns = sorted(int(n) for n in by_n)
        counts = [by_n[str(n)] for n in ns]
        top = max([top, *counts])
        ax.plot(ns, counts, marker="o", markersize=3, label=f"p = {p}")
    # Counts and agent numbers are integers; the y axis starts at 0 so that a flat line at a
    # small count (a toy data set) is not drawn as a band around it.
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(0, max(1, top) * 1.08)
    ax.set_xlabel("number of agents N")
    ax.set_ylabel("solved instances")
    ax.set_title(title or f"Expert (ODrM*) solved instances, {s['maps']} maps")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)

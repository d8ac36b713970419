"""The report's anytime section: anytime rows against one-shot rows of the same planner.

For every anytime label (rows with ``anytime`` true) and every one-shot label of the same
planner and policy, per test set and N, over the (map, scenario) instances both kinds ran:

- **first**: the anytime run's first solution time (mean, ms) and the one-shot rows' mean
  runtime per eps (the runtime of a solved instance; the time limit of an unsolved one);
- **ratio**: ``sum_of_loss / soc_lb`` of the final anytime solution and of each one-shot eps
  (mean over the instances that run solved);
- **bound**: the mean proven bound of the anytime rows, and how many were proven optimal;
- **at least as good**: the instances where the anytime solution's sum of loss is at most the
  best one-shot eps's (over the eps that solved the instance).

Peer solvers (external rows, ``planner = "external"``) on the same instances get their own
columns (solved, ratio, time) and appear in the figure as squares.

The figure draws, per test set and N, the mean best ratio of the anytime rows against time
(solved instances only) with the one-shot eps as points at (mean runtime, mean ratio).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from .exports import save_figure

__all__ = ["anytime_section"]

Key = Tuple[str, str, str, int]  # test set, map, scenario, N


def _key(r: Dict[str, Any]) -> Key:
    return (r["test_set"], r["map"], r["scen"], int(r["agents"]))


def _ratio(r: Dict[str, Any]) -> Optional[float]:
    if r["status"] != "solved" or not r.get("soc_lb"):
        return None
    return float(r["sum_of_loss"]) / float(r["soc_lb"])


def _mean(xs: Sequence[float]) -> Optional[float]:
    return sum(xs) / len(xs) if xs else None


def _f(x: Optional[float], fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def _groups(rows: Sequence[Dict[str, Any]]) -> List[Tuple[str, List[Dict[str, Any]],
                                                          Dict[float, List[Dict[str, Any]]]]]:
    """``(anytime label, its rows, {eps: one-shot rows of the same planner and policy})``."""
    out = []
    for label in sorted({r["label"] for r in rows if r.get("anytime")}):
        mine = [r for r in rows if r["label"] == label]
        planner, policy = mine[0]["planner"], mine[0]["policy"]
        peers: Dict[float, List[Dict[str, Any]]] = {}
        for r in rows:
            if not r.get("anytime") and r["planner"] == planner and r["policy"] == policy and r["status"] != "skipped":
                peers.setdefault(float(r["eps"]), []).append(r)
        out.append((label, mine, peers))
    return out


def _externals(rows: Sequence[Dict[str, Any]]) -> Dict[str, List[Dict[str, Any]]]:
    """``{label: rows}`` of the peer solvers (skipped rows left out)."""
    out: Dict[str, List[Dict[str, Any]]] = {}
    for r in rows:
        if r["planner"] == "external" and r["status"] != "skipped":
            out.setdefault(r["label"], []).append(r)
    return out


def _summary(peer: Sequence[Dict[str, Any]]) -> str:
    """``solved/run, mean ratio, mean time (ms)`` of rows (a timeout counts the time limit)."""
    ok = [p for p in peer if p["status"] == "solved"]
    times = [float(p["runtime_s"]) if p["status"] == "solved" else float(p.get("time_limit") or math.nan)
             for p in peer if p.get("runtime_s") is not None or p.get("time_limit") is not None]
    return (f"{len(ok)}/{len(peer)}, {_f(_mean([x for x in map(_ratio, ok) if x is not None]), '.3f')}, "
            f"{_f(_mean([1000.0 * t for t in times]), '.1f')}")


def _table(label: str, mine: List[Dict[str, Any]], peers: Dict[float, List[Dict[str, Any]]],
           externals: Dict[str, List[Dict[str, Any]]]) -> List[str]:
    eps_values = sorted(peers, reverse=True)
    names = sorted(externals)
    head = ("| test set | N | instances | anytime first (ms) | anytime ratio | proven bound | optimal | "
            + " | ".join([f"eps {e:g}: solved, ratio, time (ms)" for e in eps_values]
                         + [f"{name}: solved, ratio, time (ms)" for name in names])
            + " | anytime <= best one-shot |")
    lines = [f"#### {label}", "", head, "|" + "---|" * (8 + len(eps_values) + len(names))]
    by_name = {name: {_key(r): r for r in rs} for name, rs in externals.items()}
    cells = sorted({(k[0], k[3]) for k in map(_key, mine)})
    by_eps = {e: {_key(r): r for r in rs} for e, rs in peers.items()}
    for ts, n in cells:
        rows = [r for r in mine if r["test_set"] == ts and int(r["agents"]) == n]
        solved = [r for r in rows if r["status"] == "solved" and r.get("improvements")]
        first = _mean([1000.0 * r["improvements"][0][0] for r in solved])
        ratio = _mean([x for x in map(_ratio, solved) if x is not None])
        bound = _mean([float(r["proven_bound"]) for r in solved if r.get("proven_bound") is not None])
        optimal = sum(1 for r in solved if r.get("proven_bound") == 1.0)
        parts = [ts, str(n), str(len(rows)), _f(first, ".1f"), _f(ratio, ".3f"), _f(bound, ".3f"),
                 f"{optimal}/{len(rows)}"]
        better = compared = 0
        for e in eps_values:
            parts.append(_summary([by_eps[e][_key(r)] for r in rows if _key(r) in by_eps[e]]))
        for name in names:
            parts.append(_summary([by_name[name][_key(r)] for r in rows if _key(r) in by_name[name]]))
        for r in rows:
            costs = [by_eps[e][_key(r)]["sum_of_loss"] for e in eps_values
                     if _key(r) in by_eps[e] and by_eps[e][_key(r)]["status"] == "solved"]
            if costs:
                compared += 1
                better += int(r["status"] == "solved" and r["sum_of_loss"] <= min(costs))
        parts.append(f"{better}/{compared}")
        lines.append("| " + " | ".join(parts) + " |")
    return lines + [""]


def _plot(label: str, mine: List[Dict[str, Any]], peers: Dict[float, List[Dict[str, Any]]],
          externals: Dict[str, List[Dict[str, Any]]], out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({(k[0], k[3]) for k in map(_key, mine)})
    fig, axes = plt.subplots(1, len(cells), figsize=(4.2 * len(cells), 3.4), squeeze=False)
    for ax, (ts, n) in zip(axes[0], cells):
        rows = [r for r in mine if r["test_set"] == ts and int(r["agents"]) == n and r["status"] == "solved"
                and r.get("improvements")]
        if rows:
            limit = max(float(r.get("time_limit") or r["runtime_s"]) for r in rows)
            grid = [10 ** x for x in [i / 20.0 for i in range(-60, 1 + int(20 * math.log10(max(limit, 1e-3))))]]
            curve = []
            for t in grid:
                best = [min([c for s, c, _ in r["improvements"] if s <= t], default=math.nan) / r["soc_lb"]
                        for r in rows]
                reached = [b for b in best if not math.isnan(b)]
                curve.append(sum(reached) / len(reached) if len(reached) == len(rows) else math.nan)
            ax.step(grid, curve, where="post", label=f"{label} (mean of {len(rows)})")
        keys = {_key(r) for r in rows}
        points = [(f"one-shot eps {e:g}", "o", peers[e]) for e in sorted(peers, reverse=True)]
        points += [(name, "s", externals[name]) for name in sorted(externals)]
        for what, marker, others in points:
            ok = [p for p in others if _key(p) in keys and p["status"] == "solved"]
            if ok:
                ax.plot([_mean([float(p["runtime_s"]) for p in ok])], [_mean([_ratio(p) or 0.0 for p in ok])],
                        marker=marker, linestyle="none", label=f"{what} ({len(ok)} solved)")
        ax.set(title=f"{ts}, N = {n}", xlabel="seconds", ylabel="sum of loss / soc_lb", xscale="log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small")
    fig.tight_layout()
    name = save_figure(fig, out, "anytime-" + "".join(ch if ch.isalnum() else "-" for ch in label).strip("-"))
    plt.close(fig)
    return name


def anytime_section(rows: Sequence[Dict[str, Any]], out: Path) -> List[str]:
    """The report's markdown lines for the anytime rows (empty when there are none)."""
    groups = _groups(rows)
    if not groups:
        return []
    md = ["## Anytime: cost against time", "",
          "Anytime rows against the one-shot rows of the same planner and policy over the same instances "
          "(ratio: sum of loss / soc_lb, mean over solved; one-shot time: runtime, the time limit where "
          "unsolved; *anytime <= best one-shot*: instances where the anytime sum of loss is at most the best "
          "one-shot eps's, over the instances some eps solved). Peer solvers of the sweep are listed "
          "beside them and drawn as squares.", ""]
    externals = _externals(rows)
    for label, mine, peers in groups:
        md += _table(label, mine, peers, externals)
        md += [f"![{label}]({_plot(label, mine, peers, externals, out)})", ""]
    return md

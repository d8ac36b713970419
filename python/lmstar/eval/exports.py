"""Paper-ready outputs of ``lmstar report`` besides report.md: CSV tables, LaTeX (booktabs)
tables, every figure as PNG, SVG and PDF, and a cactus plot per test set and eps.

- ``summary.csv``: one line per (test set, planner, eps, N): instances, the row categories of
  :mod:`lmstar.eval.aggregate` (solved, limit, infeasible, memory, skipped, error), the success
  rate over the instances that ran and the mean runtime;
- ``side-by-side.csv``: the side-by-side table of every test set: one line per (test set, N),
  two columns (success, mean runtime) per ``label @eps`` that has rows, so that a peer or an
  anytime row at its own eps stands beside ours at theirs (empty where a column has no row);
- ``pairs.csv``: Tables I-III per pair, test set and eps where both ran (and ``all``, where
  there is such a test set and eps);
- ``tables.tex``: the success tables and Tables I-III as booktabs ``tabular`` blocks
  (``\\usepackage{booktabs}``), one per test set and eps / per pair, and the side-by-side
  table of each test set whose rows are at more than one eps;
- ``cactus-<test set>.png`` (and .svg, .pdf): instances solved within a time t against t, one
  line per planner, one panel per eps; the time axis is logarithmic, its ticks on the 1-2-5
  values, labelled in ms / s, thinned until no two labels overlap (:func:`cactus_figure`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from .aggregate import (CATEGORIES, Cell, CellStats, column_label, format_change, pair_groups, pair_rows, pair_stats,
                        side_by_side_columns, significant, success_runtime)

__all__ = ["FIGURE_FORMATS", "save_figure", "write_csv", "write_latex", "cactus_figure", "plot_cactus"]

#: Every figure is written in these formats (report.md shows the PNG).
FIGURE_FORMATS = ("png", "svg", "pdf")


def save_figure(fig: Any, out: Path, stem: str) -> str:
    """Writes ``out/stem.{png,svg,pdf}``; returns the PNG's file name."""
    for fmt in FIGURE_FORMATS:
        fig.savefig(out / f"{stem}.{fmt}", dpi=90)
    return f"{stem}.png"


def _num(x: Optional[float], digits: int = 4) -> str:
    return "" if x is None else f"{x:.{digits}g}"


def write_csv(rows: Sequence[Dict[str, Any]], pairs: Sequence[Tuple[str, str]], out: Path) -> List[str]:
    """Writes ``summary.csv``, ``side-by-side.csv`` and ``pairs.csv``; returns their file names."""
    table = success_runtime(rows)
    with open(out / "summary.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["test_set", "planner", "eps", "agents", "instances", *CATEGORIES, "success", "mean_runtime_s"])
        for (ts, eps, label, n), c in sorted(table.items()):
            w.writerow([ts, label, f"{eps:g}", n, sum(c.counts.values()), *(c.counts.get(k, 0) for k in CATEGORIES),
                        _num(c.success), _num(c.mean_runtime)])
    columns = side_by_side_columns(rows)
    with open(out / "side-by-side.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["test_set", "agents"] + [f"{column_label(label, eps)} {field}" for label, eps in columns
                                             for field in ("success", "mean_runtime_s")])
        for ts, n in sorted({(c[0], c[3]) for c in table}):
            line: List[str] = [ts, str(n)]
            for label, eps in columns:
                cell = table.get((ts, eps, label, n))
                line += ["", ""] if cell is None else [_num(cell.success), _num(cell.mean_runtime)]
            w.writerow(line)
    with open(out / "pairs.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["a", "b", "test_set", "eps", "both_solved", "max_collision_set_decrease_pct",
                    "generated_decrease_pct", "expanded_decrease_pct", "within_10_pct", "worst_cost_ratio",
                    "runtime_a_mean_s", "runtime_a_median_s", "runtime_b_mean_s", "runtime_b_median_s"])
        for a, b, group, eps_text, s in _pair_groups(rows, pairs):
            ra, rb = s.runtime_a or (None, None), s.runtime_b or (None, None)
            w.writerow([a, b, group, eps_text, s.common, _num(s.max_collision_set), _num(s.generated), _num(s.expanded),
                        _num(s.within_10), _num(s.worst_ratio), _num(ra[0]), _num(ra[1]), _num(rb[0]), _num(rb[1])])
    return ["summary.csv", "side-by-side.csv", "pairs.csv"]


def _pair_groups(rows: Sequence[Dict[str, Any]],
                 pairs: Sequence[Tuple[str, str]]) -> List[Tuple[str, str, str, str, Any]]:
    """The lines of Tables I-III: per pair, every (test set, eps) where both ran, then ``all``
    (none for a pair that never ran at the same test set and eps: it would be an empty line)."""
    out = []
    for a, b in pairs:
        groups = pair_groups(rows, a, b)
        for ts, eps in groups:
            sub = [r for r in rows if r["test_set"] == ts and float(r["eps"]) == eps]
            out.append((a, b, ts, f"{eps:g}", pair_stats(pair_rows(sub, a, b))))
        if groups:
            out.append((a, b, "all", "all", pair_stats(pair_rows(rows, a, b))))
    return out


_TEX = {"\\": r"\textbackslash{}", "_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#", "$": r"\$", "{": r"\{",
        "}": r"\}", "*": r"$^*$", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex(text: str) -> str:
    """Plain text as LaTeX (labels such as ``odrmstar+avoid`` or ``lm-odrmstar[anytime]``)."""
    return "".join(_TEX.get(ch, ch) for ch in text)


def _tex_cell(c: Optional[CellStats]) -> str:
    if c is None:
        return ""
    text = "--" if c.success is None else f"{100 * c.success:.0f}"
    text += "" if c.mean_runtime is None else f" / {significant(c.mean_runtime)}"
    if c.counts.get("error"):
        text += f" ({c.counts['error']} err.)"
    return text


def _tex_success(comment: str, table: Dict[Cell, CellStats], ts: str, columns: Sequence[Tuple[str, float]],
                 headers: Sequence[str]) -> List[str]:
    """A booktabs block of test set ``ts``: rows N, one column per (label, eps) of ``columns``."""
    lines = [f"% {comment}", "\\begin{tabular}{r" + "r" * len(columns) + "}", "\\toprule",
             "$N$ & " + " & ".join(_tex(h) for h in headers) + " \\\\", "\\midrule"]
    wanted = set(columns)
    for n in sorted({c[3] for c in table if c[0] == ts and (c[2], c[1]) in wanted}):
        cells = [_tex_cell(table.get((ts, eps, label, n))) for label, eps in columns]
        lines.append(f"{n} & " + " & ".join(cells) + " \\\\")
    return lines + ["\\bottomrule", "\\end{tabular}", ""]


def write_latex(rows: Sequence[Dict[str, Any]], pairs: Sequence[Tuple[str, str]], labels: Sequence[str],
                out: Path) -> str:
    """Writes ``tables.tex`` (booktabs); returns its file name."""
    table = success_runtime(rows)
    lines = ["% lmstar report: success rate (%) and mean runtime (s), and Tables I-III.",
             "% Needs \\usepackage{booktabs}.", ""]
    for ts, eps in sorted({(c[0], c[1]) for c in table}):
        cols = [label for label in labels if any(c[0] == ts and c[1] == eps and c[2] == label for c in table)]
        lines += _tex_success(f"{ts}, eps {eps:g}", table, ts, [(label, eps) for label in cols], cols)
    for ts in sorted({c[0] for c in table}):
        columns = side_by_side_columns(r for r in rows if r["test_set"] == ts)
        if len({eps for _, eps in columns}) < 2:
            continue  # every row at one eps: the table above is already side by side
        lines += _tex_success(f"{ts}, side by side: every planner at its own eps", table, ts, columns,
                              [column_label(label, eps) for label, eps in columns])
    if pairs:
        lines += ["% Tables I-III: percentage decrease of B against A ($\\times$k where B needs more than twice A's: "
                  "k times A's); cost of B within 10 % of A",
                  "\\begin{tabular}{llllrrrrrr}", "\\toprule",
                  "A & B & test set & $\\varepsilon$ & both solved & max coll.\\ set & generated & expanded & "
                  "within 10\\,\\% & worst ratio \\\\", "\\midrule"]
        for a, b, group, eps_text, s in _pair_groups(rows, pairs):
            pct = [("--" if v is None else format_change(v, "", "$\\times$")) for v in (s.max_collision_set,
                                                                                      s.generated, s.expanded)]
            pct.append("--" if s.within_10 is None else f"{s.within_10:.1f}")
            lines.append(f"{_tex(a)} & {_tex(b)} & {_tex(group)} & {eps_text} & {s.common} & " + " & ".join(pct)
                         + f" & {'--' if s.worst_ratio is None else f'{s.worst_ratio:.3f}'} \\\\")
        lines += ["\\bottomrule", "\\end{tabular}", ""]
    (out / "tables.tex").write_text("\n".join(lines), encoding="utf-8")
    return "tables.tex"


def _nice(x: float, up: bool) -> float:
    """The 1-2-5 value (1, 2, 5, 10, 20, ...) at or below ``x > 0``, or at or above it (``up``)."""
    k = math.floor(math.log10(x))
    values = [m * 10.0 ** e for e in (k - 1, k, k + 1) for m in (1, 2, 5)]
    if up:
        return min(v for v in values if v >= x * (1 - 1e-9))
    return max(v for v in values if v <= x * (1 + 1e-9))


def _time_text(x: float, _pos: Any = None) -> str:
    """A time tick label: ``0.5 ms``, ``20 ms``, ``1 s``, ``300 s``."""
    if x < 1.0:
        return f"{float(f'{1000.0 * x:.3g}'):g} ms"
    return f"{float(f'{x:.3g}'):g} s"


def _tick_levels(lo: float, hi: float) -> List[List[float]]:
    """Candidate ticks in [lo, hi], densest first: 1..9, 1-2-5 and 1 per decade, then a power of
    ten every 2, 3, 4, 5, 10, 20 decades; last the two ends (1-2-5 values: never fewer than two)."""
    k0, k1 = math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1

    def ticks(subs: Sequence[int], every: int = 1) -> List[float]:
        return [m * 10.0 ** e for e in range(k0, k1 + 1) if e % every == 0 for m in subs
                if lo * (1 - 1e-9) <= m * 10.0 ** e <= hi * (1 + 1e-9)]

    levels = [ticks(range(1, 10)), ticks((1, 2, 5)), ticks((1,))] + [ticks((1,), k) for k in (2, 3, 4, 5, 10, 20)]
    out: List[List[float]] = []
    for level in levels + [[lo, hi]]:
        if len(level) >= 2 and level not in out:
            out.append(level)
    return out


#: At most this many labels on the time axis, and at least this gap between two (in font sizes).
_MAX_TIME_LABELS = 8
_LABEL_GAP = 0.6


def _fits(fig: Any, ax: Any) -> bool:
    """Whether the time axis's tick labels are at most :data:`_MAX_TIME_LABELS`, each at least
    :data:`_LABEL_GAP` font sizes from the next (measured on the figure's renderer)."""
    renderer = fig.canvas.get_renderer()
    labels = [t for t in ax.get_xticklabels() if t.get_visible() and t.get_text()]
    if len(labels) > _MAX_TIME_LABELS:
        return False
    boxes = sorted((t.get_window_extent(renderer) for t in labels), key=lambda b: b.x0)
    gap = _LABEL_GAP * labels[0].get_fontsize() * fig.dpi / 72.0 if labels else 0.0
    return all(b.x0 - a.x1 >= gap for a, b in zip(boxes, boxes[1:]))


def _time_axis(fig: Any, ax: Any, times: Sequence[float], fallback: float) -> None:
    """A logarithmic time axis from the 1-2-5 value below the shortest time to the one above the
    longest (``fallback / 1000 .. fallback`` with no times), with the densest :func:`_tick_levels`
    whose labels fit (:func:`_fits`) and unlabelled minor ticks at 1..9 per decade."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter

    positive = [t for t in times if t > 0]
    lo, hi = (min(positive), max(positive)) if positive else (fallback / 1000.0, fallback)
    lo, hi = _nice(lo, up=False), _nice(hi, up=True)
    if lo >= hi:
        lo, hi = _nice(lo * 0.99, up=False), _nice(hi * 1.01, up=True)
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.xaxis.set_major_formatter(FuncFormatter(_time_text))
    ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=tuple(range(1, 10)), numticks=1000))
    ax.xaxis.set_minor_formatter(NullFormatter())
    levels = _tick_levels(lo, hi)
    for level in levels:
        ax.xaxis.set_major_locator(FixedLocator(level))
        if _fits(fig, ax):
            return
    ax.xaxis.set_major_locator(FixedLocator(levels[-1]))


def cactus_figure(rows: Sequence[Dict[str, Any]], test_set: str, labels: Sequence[str]) -> Any:
    """The cactus plot of one test set: instances solved within t against t, one line per
    planner (legend: label and instances solved), one panel per eps; returns the figure (close
    it with ``matplotlib.pyplot.close``). Tick labels never overlap: the time axis's are chosen
    by :func:`_time_axis` after the layout, the count axis's are integers (``MaxNLocator``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    mine = [r for r in rows if r["test_set"] == test_set]
    eps_values = sorted({float(r["eps"]) for r in mine})
    fig, axes = plt.subplots(1, len(eps_values), figsize=(4.6 * len(eps_values), 3.6), squeeze=False)
    panels = []
    for ax, eps in zip(axes[0], eps_values):
        at_eps = [r for r in mine if float(r["eps"]) == eps]
        solved = []
        for label in labels:
            times = sorted(float(r["runtime_s"]) for r in at_eps
                           if r["label"] == label and r["status"] == "solved" and r.get("runtime_s") is not None)
            if times:
                ax.step(times, range(1, len(times) + 1), where="post", label=f"{label} ({len(times)})")
                solved += times
        limits = [float(r["time_limit"]) for r in at_eps if r.get("time_limit")]
        ax.set(title=f"{test_set}, eps {eps:g}", xlabel="time limit", ylabel="instances solved", xscale="log")
        ax.set_ylim(bottom=0)
        ax.yaxis.set_major_locator(MaxNLocator(nbins="auto", integer=True))
        ax.grid(True, alpha=0.3)
        if solved:
            ax.legend(fontsize="x-small")
        panels.append((ax, solved, max(limits) if limits else 1.0))
    fig.tight_layout()
    for ax, solved, limit in panels:
        _time_axis(fig, ax, solved, limit)
    fig.tight_layout()
    return fig


def plot_cactus(rows: Sequence[Dict[str, Any]], test_set: str, labels: Sequence[str], out: Path) -> str:
    """Writes the :func:`cactus_figure` of one test set as ``cactus-<test set>.{png,svg,pdf}``;
    returns the PNG's file name."""
    import matplotlib.pyplot as plt

    fig = cactus_figure(rows, test_set, labels)
    name = save_figure(fig, out, "cactus-" + "".join(ch if ch.isalnum() else "-" for ch in test_set))
    plt.close(fig)
    return name

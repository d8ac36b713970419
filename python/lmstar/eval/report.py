"""``lmstar report``: ``report.md`` and its figures from a sweep's ``results.jsonl``.

The report holds success rate and mean runtime against N (one figure per test set, one line
per planner, one row of panels per eps; a table per test set and eps, and one side-by-side
table per test set over every ``label @eps``, so that a peer or an anytime row at its own eps
stands beside ours), the paper's Tables I/II (percentage decrease of B against A in max
collision set size, nodes generated and nodes expanded) and Table III (share of instances
where B's sum of loss is within 10 % of A's, worst ratio), SoC / soc_lb, and a
conflict-location figure of one instance, and for anytime rows their cost against time beside the
one-shot rows (:mod:`lmstar.eval.anytime_report`). The definitions are in :mod:`lmstar.eval.aggregate`
and are printed in the report. Cells are ``(row, col)``; ``conflict_cells`` rows are
``[row, col, count]``.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .._lmstar import InvalidInputError, LmstarError, read_map
from ..shipped import find_map
from .aggregate import (CellStats, Problem, column_label, default_pairs, format_change, format_seconds, latest,
                        pair_groups, pair_rows, pair_stats, planner_labels, problem, side_by_side_columns, soc_ratios,
                        success_runtime)
from .anytime_report import anytime_section
from .exports import plot_cactus, save_figure, write_csv, write_latex
from .results import read_rows

__all__ = ["write_report"]

DEFINITIONS = """\
- **Success rate** of (test set, planner, eps, N): solved instances / instances that ran. Rows
  whose run failed (status error, crashed or invalid) are not instances that ran: they are
  counted beside the cell ("2 error") and marked x in the figures, never taken as failures of
  the planner. Instances skipped after an earlier failure of their (map, scenario, planner, eps)
  chain, and runs that hit the memory cap, count as not solved and are counted beside the cell.
- **Mean runtime**: the mean planner runtime over the solved, timed-out and infeasible
  instances, a timed-out one counting as the time limit (a lower bound wherever instances fail).
- **Percentage decrease** of B against A in a statistic x (Tables I/II), over the instances
  (test set, map, scenario, N, eps) both solved: `100 * (mean_A(x) - mean_B(x)) / mean_A(x)`.
  Positive: B needs less. Where B needs more than twice A's (a change beyond -100 %), the cell
  shows the factor instead: `x136.6` means `mean_B(x) = 136.6 * mean_A(x)`. A test set and eps
  where A or B has no rows is left out.
- **Cost** (Table III): the sum of loss (the search objective, which eps bounds), over the
  instances both solved; *within 10 %* means `cost_B <= 1.1 * cost_A`; the worst ratio is
  `max(cost_B / cost_A)`.
- **SoC / soc_lb**: the standard sum of costs over the sum of individual shortest-path lengths,
  over solved instances."""


def _fmt(x: Optional[float], digits: int = 1, suffix: str = "") -> str:
    if x is None:
        return "n/a"
    if x == float("inf"):
        return "inf"
    return f"{x:.{digits}f}{suffix}"


def _change(x: Optional[float]) -> str:
    """A Tables I/II cell: the percentage decrease, or the factor where it passes +-100 %."""
    return "n/a" if x is None else format_change(x)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def _labels(rows: Sequence[Dict[str, Any]]) -> List[str]:
    return planner_labels(rows)


def _plot_success_runtime(rows: Sequence[Dict[str, Any]], test_set: str, out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = success_runtime([r for r in rows if r["test_set"] == test_set])
    eps_values = sorted({c[1] for c in table})
    labels = _labels([r for r in rows if r["test_set"] == test_set])
    fig, axes = plt.subplots(len(eps_values), 2, figsize=(10, 3.2 * len(eps_values)), squeeze=False)
    for i, eps in enumerate(eps_values):
        for label in labels:
            ns = sorted(c[3] for c in table if c[1] == eps and c[2] == label)
            if not ns:
                continue
            vals = [table[(test_set, eps, label, n)] for n in ns]
            # A cell where nothing ran (every row an error) is a gap, not a 0 %.
            rate = [np.nan if v.success is None else 100.0 * v.success for v in vals]
            line, = axes[i][0].plot(ns, rate, marker="o", label=label)
            axes[i][1].plot(ns, [np.nan if v.mean_runtime is None else v.mean_runtime for v in vals], marker="o",
                            label=label, color=line.get_color())
            bad = [(n, v) for n, v in zip(ns, vals) if v.counts.get("error")]
            if bad:  # errors are marked where they happened, never drawn as failures
                axes[i][0].plot([n for n, _ in bad], [102.0] * len(bad), marker="x", linestyle="none",
                                color=line.get_color(), label=f"{label}: error rows")
        axes[i][0].set(title=f"{test_set}, eps {eps:g}: success rate", xlabel="agents N", ylabel="solved (%)",
                       ylim=(-5, 105))
        axes[i][1].set(title=f"{test_set}, eps {eps:g}: mean runtime", xlabel="agents N", ylabel="seconds",
                       yscale="log")
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
        axes[i][0].legend(fontsize="small")
    fig.tight_layout()
    name = save_figure(fig, out, f"success-runtime-{_slug(test_set)}")
    plt.close(fig)
    return name


def _cell(v: CellStats) -> str:
    """``success % / mean runtime``, then the memory / skipped / error counts (never averaged)."""
    text = "-" if v.success is None else f"{100.0 * v.success:.0f} %"
    text += "" if v.mean_runtime is None else f" / {format_seconds(v.mean_runtime)}"
    return text + (f" ({v.others()})" if v.others() else "")


def _success_markdown(rows: Sequence[Dict[str, Any]], test_set: str) -> List[str]:
    """One table per eps: rows N, columns planners, cells ``success % / mean runtime``."""
    mine = [r for r in rows if r["test_set"] == test_set]
    table = success_runtime(mine)
    labels = _labels(mine)
    lines: List[str] = []
    for eps in sorted({c[1] for c in table}):
        columns = [label for label in labels if any(c[1] == eps and c[2] == label for c in table)]
        lines += [f"eps {eps:g}:", "", "| N | " + " | ".join(columns) + " |", "|---:|" + "---:|" * len(columns)]
        for n in sorted({c[3] for c in table if c[1] == eps}):
            cells = []
            for label in columns:
                v = table.get((test_set, eps, label, n))
                cells.append("" if v is None else _cell(v))
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _side_by_side_markdown(rows: Sequence[Dict[str, Any]], test_set: str) -> List[str]:
    """One table over every (label, eps) of the test set (:func:`side_by_side_columns`): rows N,
    columns ``label @eps``, the cells of :func:`_success_markdown`; a peer or an anytime row at
    its own eps stands beside ours at theirs. A note instead where every row is at one eps."""
    mine = [r for r in rows if r["test_set"] == test_set]
    columns = side_by_side_columns(mine)
    eps_values = sorted({eps for _, eps in columns})
    if len(eps_values) < 2:
        return [f"(Every {test_set} row is at eps {eps_values[0]:g}: the table above is the side-by-side table.)", ""]
    table = success_runtime(mine)
    lines = ["Side by side, every planner at its own eps:", "",
             "| N | " + " | ".join(column_label(label, eps) for label, eps in columns) + " |",
             "|---:|" + "---:|" * len(columns)]
    for n in sorted({c[3] for c in table}):
        cells = []
        for label, eps in columns:
            v = table.get((test_set, eps, label, n))
            cells.append("" if v is None else _cell(v))
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines + [""]


def _runtimes(v: Optional[Tuple[float, float]]) -> str:
    return "-" if v is None else f"{format_seconds(v[0])} / {format_seconds(v[1])}"


def _pair_tables(rows: Sequence[Dict[str, Any]], pairs: Sequence[Tuple[str, str]]) -> Tuple[List[str], List[str]]:
    """Markdown of Tables I/II and of Table III, one block per pair."""
    tables12: List[str] = []
    tables3: List[str] = []
    for a, b in pairs:
        groups = pair_groups(rows, a, b)
        if not groups:  # every line would be empty: say where each ran instead
            where = {x: ", ".join(sorted({f"{r['test_set']} eps {float(r['eps']):g}" for r in rows if r["label"] == x}))
                     for x in (a, b)}
            note = (f"#### {b} against {a}\n\nNo test set and eps where both ran ({a}: {where[a]}; {b}: {where[b]}); "
                    "the side-by-side success tables put them beside each other.\n")
            tables12.append(note)
            tables3.append(note)
            continue
        t12 = [f"#### {b} against {a}", "",
               "| test set | eps | both solved | max collision set | generated | expanded | "
               f"runtime {a} (mean / median) | runtime {b} (mean / median) |",
               "|---|---:|---:|---:|---:|---:|---:|---:|"]
        t3 = [f"#### {b} against {a}", "", "| test set | eps | both solved | within 10 % | worst ratio |",
              "|---|---:|---:|---:|---:|"]
        for ts, eps in list(groups) + [("all", -1.0)]:
            sub = rows if ts == "all" else [r for r in rows if r["test_set"] == ts and float(r["eps"]) == eps]
            s = pair_stats(pair_rows(sub, a, b))
            eps_text = "all" if ts == "all" else f"{eps:g}"
            name = "**all**" if ts == "all" else ts
            t12.append(f"| {name} | {eps_text} | {s.common} | {_change(s.max_collision_set)} | "
                       f"{_change(s.generated)} | {_change(s.expanded)} | {_runtimes(s.runtime_a)} | "
                       f"{_runtimes(s.runtime_b)} |")
            t3.append(f"| {name} | {eps_text} | {s.common} | {_fmt(s.within_10, 1, ' %')} | "
                      f"{_fmt(s.worst_ratio, 3)} |")
        tables12.append("\n".join(t12) + "\n")
        tables3.append("\n".join(t3) + "\n")
    return tables12, tables3


def _parse_instance(text: str) -> Problem:
    parts = text.split("/")
    if len(parts) < 5:
        raise InvalidInputError(f"--conflict-instance {text!r}: expected TESTSET/MAP/SCEN/N/EPS")
    try:
        return (parts[0], parts[1], "/".join(parts[2:-2]), int(parts[-2]), float(parts[-1]))
    except ValueError:
        raise InvalidInputError(f"--conflict-instance {text!r}: N must be an integer and EPS a number") from None


def _pick_instance(rows: Sequence[Dict[str, Any]]) -> Optional[Problem]:
    """The instance solved by the most planners, then the largest N, then the most conflicts."""
    score: Dict[Problem, Tuple[int, int, int]] = {}
    for r in rows:
        if r["status"] != "solved":
            continue
        p = problem(r)
        solved, n, conflicts = score.get(p, (0, p[3], 0))
        score[p] = (solved + 1, n, conflicts + int(r.get("conflicts") or 0))
    if not score:
        return None
    return min(score, key=lambda p: (-score[p][0], -score[p][1], -score[p][2], p))


def _plot_conflicts(rows: Sequence[Dict[str, Any]], chosen: Problem, results: Path, out: Path) -> Tuple[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    mine = [r for r in rows if problem(r) == chosen and r.get("conflict_cells") is not None]
    if not mine:
        raise InvalidInputError(f"{results}: no planner recorded conflict cells on instance "
                                f"{'/'.join(map(str, chosen))}")
    map_path = find_map(str(mine[0].get("map_file") or ""), results)
    grid = None
    note = ""
    if map_path is not None:
        try:
            grid = read_map(str(map_path))
        except LmstarError:
            grid = None
    if grid is None:
        note = f" (map {mine[0].get('map_file')!r} not found: obstacles not drawn)"
        h = 1 + max([c[0] for r in mine for c in r["conflict_cells"]] + [31])
        w = 1 + max([c[1] for r in mine for c in r["conflict_cells"]] + [31])
        grid = np.ones((h, w), dtype=bool)
    heat = []
    for r in mine:
        counts = np.zeros(grid.shape, dtype=float)
        for row_, col, n in r["conflict_cells"]:
            counts[row_, col] += n
        heat.append(counts)
    vmax = max(1.0, max(float(h.max()) for h in heat))
    fig, axes = plt.subplots(1, len(mine), figsize=(3.2 * len(mine) + 1.2, 3.6), squeeze=False,
                             constrained_layout=True)
    for ax, r, counts in zip(axes[0], mine, heat):
        ax.imshow(np.where(grid, 1.0, 0.35), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        shown = np.ma.masked_where(counts == 0, counts)
        im = ax.imshow(shown, cmap="inferno_r", norm=LogNorm(vmin=1.0, vmax=max(vmax, 2.0)),
                       interpolation="nearest")
        ax.set_title(f"{r['label']} ({r['status']}): {int(counts.sum())} conflicts", fontsize="small")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=list(axes[0]), shrink=0.8, label="conflicts detected in the cell (log scale)")
    ts, m, scen, n, eps = chosen
    fig.suptitle(f"{ts}: {m}, {scen}, N = {n}, eps {eps:g}", fontsize="medium")
    name = save_figure(fig, out, "conflicts")
    plt.close(fig)
    return name, note


def _header(rows: Sequence[Dict[str, Any]], results: Path, out: Path, command: Optional[str],
            note: Optional[str]) -> List[str]:
    first = rows[0]
    configs = sorted({str(r.get("config")) for r in rows})
    machine = first.get("machine") or {}
    workers = sorted({int(r["workers"]) for r in rows if r.get("workers") is not None})
    if command is None:
        files = sorted({str(r.get("config_file")) for r in rows})
        command = " && ".join(f"lmstar eval --config {f} --out {results.parent} "
                              f"--workers {workers[0] if workers else 1}"
                              + (" --resume --force-append" if i else "") for i, f in enumerate(files))
        command += f" && lmstar report {results} -o {out}"
    times = sorted(str(r["finished_at"]) for r in rows if r.get("finished_at"))
    busy = sum(float(r.get("wall_s") or 0.0) for r in rows)
    limits = sorted({float(r["time_limit"]) for r in rows if r.get("time_limit") is not None})
    statuses = Counter(r["status"] for r in rows)
    lines = [f"# Evaluation report: {', '.join(configs)}", "",
             f"Regenerate with `{command}`", "",
             f"- {len(rows)} instances from `{results.name}`, lmstar {first.get('lmstar_version')}; "
             f"time limit {', '.join(f'{t:g}' for t in limits)} s per instance"
             + (f"; memory cap {first['memory_limit_bytes'] / (1 << 30):g} GiB per worker"
                if first.get("memory_limit_bytes") else ""),
             f"- machine: {machine.get('platform')}, {machine.get('cpu')}, Python {machine.get('python')}; ran on "
             f"{', '.join(map(str, workers))} worker(s) of a {machine.get('cpu_count')}-core machine",
             f"- worker time {busy:.0f} s" + (f"; rows finished {times[0]} .. {times[-1]}" if times else ""),
             "- statuses: " + ", ".join(f"{s} {n}" for s, n in sorted(statuses.items()))]
    if note:
        lines.append(f"- note: {note}")
    return lines


def _configured_pairs(results: Path) -> List[Tuple[str, str]]:
    """The ``pairs`` of the configs recorded beside the results (``configs.json``), in order."""
    import json

    path = results.parent / "configs.json"
    pairs: List[Tuple[str, str]] = []
    try:
        configs = json.loads(path.read_text(encoding="utf-8"))["configs"]
    except (OSError, ValueError, KeyError, TypeError):
        return pairs
    for c in configs:
        for a, b in (c.get("config") or {}).get("pairs") or []:
            if (a, b) not in pairs:
                pairs.append((a, b))
    return pairs


def write_report(results: Path, out: Path, *, pairs: Optional[Sequence[Tuple[str, str]]] = None,
                 conflict_instance: Optional[str] = None, command: Optional[str] = None,
                 note: Optional[str] = None) -> Path:
    """Writes ``out/report.md`` and its PNGs from a results file; returns the report's path.

    Raises :class:`lmstar.InvalidInputError` for a malformed row (naming the file and line),
    an empty file, or a pair or instance that is not in the data. ``command`` (the command
    that regenerates the results) and ``note`` go into the header.
    """
    rows = latest(read_rows(results))
    if not rows:
        raise InvalidInputError(f"{results}: no rows")
    labels = _labels(rows)
    if pairs is None:
        pairs = _configured_pairs(results) or default_pairs(rows)
    for a, b in pairs:
        for label in (a, b):
            if label not in labels:
                raise InvalidInputError(f"--pair {a} {b}: no planner {label!r} in {results} (planners: "
                                        f"{', '.join(labels)})")
    out.mkdir(parents=True, exist_ok=True)
    md = _header(rows, results, out, command, note) + ["", "## Definitions", "", DEFINITIONS, ""]
    md += ["## Success rate and mean runtime against N", ""]
    for ts in sorted({r["test_set"] for r in rows}):
        md += [f"### {ts}", "", f"![{ts}]({_plot_success_runtime(rows, ts, out)})", "",
               "Success rate / mean runtime:", ""] + _success_markdown(rows, ts) + _side_by_side_markdown(rows, ts)
        md += ["Instances solved within a time limit t (cactus plot):", "",
               f"![cactus {ts}]({plot_cactus(rows, ts, labels, out)})", ""]
    t12, t3 = _pair_tables(rows, pairs)
    md += ["## Tables I/II: percentage decrease of B against A", "",
           "Over the instances both planners solved; positive: B needs less.", ""]
    md += (t12 or ["(no pairs: one planner only)"]) + [""]
    md += ["## Table III: cost of B within 10 % of A (sum of loss)", ""] + (t3 or ["(no pairs)"]) + [""]
    md += ["## SoC / soc_lb (solved instances)", "", "| test set | eps | planner | solved | mean | max |",
           "|---|---:|---|---:|---:|---:|"]
    for (ts, eps, label), (n, mean, worst) in sorted(soc_ratios(rows).items(),
                                                     key=lambda kv: (kv[0][0], kv[0][1], labels.index(kv[0][2]))):
        md.append(f"| {ts} | {eps:g} | {label} | {n} | {mean:.3f} | {worst:.3f} |")
    md += [""] + anytime_section(rows, out)
    md += ["", "## Conflict locations", ""]
    chosen = _parse_instance(conflict_instance) if conflict_instance else _pick_instance(rows)
    if chosen is None:
        md.append("(no solved instance)")
    else:
        name, note = _plot_conflicts(rows, chosen, results, out)
        ts, m, scen, n, eps = chosen
        md += [f"The cells where each planner detected conflicts on {ts} `{m}` `{scen}`, N = {n}, eps {eps:g}{note} "
               f"(choose another with `--conflict-instance {ts}/{m}/{scen}/{n}/{eps:g}`).", "", f"![conflicts]({name})"]
    files = write_csv(rows, pairs, out) + [write_latex(rows, pairs, labels, out)]
    md += ["", "## Files", "", "Tables as CSV and LaTeX (booktabs): " + ", ".join(f"[{f}]({f})" for f in files)
           + "; every figure also as SVG and PDF beside its PNG."]
    path = out / "report.md"
    tmp = out / "report.md.tmp"
    tmp.write_text("\n".join(md) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path

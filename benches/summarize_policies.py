"""Summary of a policy sweep (configs/eval/policies-*.toml) for docs/results.md.

    python benches/summarize_policies.py results/policies-odrmstar/results.jsonl [--base odrmstar]
    python benches/summarize_policies.py RESULTS.jsonl --with docs/experiments/policies-odrmstar/results.jsonl.gz

Per (test set, eps): instances solved in total by every planner row, the N at which a row solves
fewer instances than the base row, and over the instances both solved (against the base): the
mean max collision set, nodes generated, runtime and sum of loss ratios. Per row: the model's
share of the runtime and the share of policy queries answered without inference (LM* rows).
"""

from __future__ import annotations

import argparse
import gzip
import json
from collections import defaultdict
from statistics import mean, median
from typing import Any, Dict, List, Tuple


def _lines(path: str) -> List[str]:
    """The lines of a results file, plain or gzip-compressed (an archived sweep's ``results.jsonl.gz``)."""
    if path.endswith(".gz"):
        with gzip.open(path, "rt", encoding="utf-8") as f:
            return f.read().splitlines()
    with open(path, encoding="utf-8") as f:
        return f.read().splitlines()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--base", default=None, help="the base row's label (default: the first label)")
    ap.add_argument("--with", dest="more", action="append", default=[], metavar="RESULTS",
                    help="another sweep's results.jsonl whose rows join these (its labels first); repeatable")
    args = ap.parse_args()
    rows = [json.loads(line) for path in args.more + [args.results] for line in _lines(path) if line.strip()]
    labels: List[str] = []
    for r in rows:
        if r["label"] not in labels:
            labels.append(r["label"])
    base = args.base or labels[0]
    groups: Dict[Tuple[str, float], List[Dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["test_set"], float(r["eps"]))].append(r)
    print(f"base row: {base}\n")
    print("| test set | eps | " + " | ".join(labels) + " |")
    print("|---|---|" + "---|" * len(labels))
    for (ts, eps), rs in sorted(groups.items()):
        total = len({(r["map"], r["scen"], r["agents"]) for r in rs})
        solved = {lab: sum(r["status"] == "solved" for r in rs if r["label"] == lab) for lab in labels}
        print(f"| {ts} | {eps:g} | " + " | ".join(f"{solved[lab]} / {total}" for lab in labels) + " |")
    print()
    for (ts, eps), rs in sorted(groups.items()):
        by = {(r["label"], r["map"], r["scen"], r["agents"]): r for r in rs}
        ns = sorted({r["agents"] for r in rs})
        for lab in labels:
            if lab == base:
                continue
            worse = []
            for n in ns:
                a = sum(1 for k, r in by.items() if k[0] == base and k[3] == n and r["status"] == "solved")
                b = sum(1 for k, r in by.items() if k[0] == lab and k[3] == n and r["status"] == "solved")
                if b < a:
                    worse.append(f"N={n}: {b} vs {a}")
            both = [(by[(base, m, s, n)], r) for (l2, m, s, n), r in by.items()
                    if l2 == lab and r["status"] == "solved" and by.get((base, m, s, n), {}).get("status") == "solved"]
            if not both:
                continue
            mcs_a, mcs_b = mean(a["max_collision_set"] for a, _ in both), mean(b["max_collision_set"] for _, b in both)
            gen = median(b["generated"] / max(1, a["generated"]) for a, b in both)
            rt = median(b["runtime_s"] / max(1e-6, a["runtime_s"]) for a, b in both)
            rt_sum = sum(b["runtime_s"] for _, b in both) / max(1e-9, sum(a["runtime_s"] for a, _ in both))
            cost = max(b["sum_of_loss"] / a["sum_of_loss"] for a, b in both)
            change = f"{100 * (mcs_b / mcs_a - 1):+.1f} %" if mcs_a else "base 0"
            print(f"- {ts}, eps {eps:g}, {lab} vs {base}: {len(both)} both solved; max collision set "
                  f"{mcs_a:.2f} -> {mcs_b:.2f} ({change}); median generated x{gen:.3f}, "
                  f"runtime x{rt:.3f} (median) / x{rt_sum:.3f} (total); worst sum-of-loss ratio {cost:.3f}; "
                  "fewer solved at "
                  + (", ".join(worse) if worse else "no N"))
    print()
    for lab in labels:
        rs = [r for r in rows if r["label"] == lab and r["status"] in ("solved", "timeout")]
        q = sum(r.get("policy_queries") or 0 for r in rs)
        if not q:
            continue
        pred = sum(r.get("predictions") or 0 for r in rs)
        model = sum(r.get("model_time_s") or 0.0 for r in rs)
        runtime = sum(r.get("runtime_s") or 0.0 for r in rs)
        solved = [r for r in rs if r["status"] == "solved" and r.get("predictions")]
        per = sum(r["model_time_s"] for r in solved) / max(1, sum(r["predictions"] for r in solved))
        print(f"- {lab}: {q:,} policy queries, {100 * (1 - pred / q):.1f} % answered without inference; model time "
              f"{100 * model / max(1e-9, runtime):.1f} % of the runtime over solved and timed-out rows; "
              f"{1e6 * per:.1f} us per inferred agent")


if __name__ == "__main__":
    main()

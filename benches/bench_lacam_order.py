"""The learned model as PIBT's order in LaCAM* against the distance order, in the same engine on
the same instances with the same time limit (run: ``python benches/bench_lacam_order.py``).

Orders: ``distance`` (``policy="optimal"``, plain LaCAM), ``model/tie-break`` (the distance
first, the shipped model's scores break its ties), ``model/free`` (the model's scores first, the
distance breaks their ties) and ``avoid`` (its move first); docs/architecture.md, "The LaCAM
engine", says how an order is applied. Instances: the first N agents of every shipped scenario
of the four 32 x 32 MovingAI maps (``-N``, default 200, 300, 400: the dense ones). Each order
runs once per seed (``--seeds``, default 0,1: the seeded tie-break is the run-to-run noise) with
``-t`` seconds to its first solution, and, with ``--anytime-t T``, ``anytime=True`` for ``T``
seconds as well (``--orders`` picks the orders beside the distance).

Per N and order: instances solved (over all seeds), the median ``sum_of_loss / soc_lb`` of the
first solution and its median time over the instances every order solved, and, paired per
instance and seed against the distance order, how often the order's first solution was cheaper
and dearer. Every solution is checked with lmstar's validator while timing. ``--json FILE``
writes every row.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import lmstar

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_lacam import instances  # noqa: E402  (the same instance list as the LaCAM3 bench)

ORDERS: Dict[str, Tuple[str, Optional[lmstar.PolicyOptions]]] = {
    "distance": ("optimal", None),
    "model/tie-break": ("model", lmstar.PolicyOptions(policy_mode="tie-break")),
    "model/free": ("model", lmstar.PolicyOptions(policy_mode="free")),
    "avoid": ("avoid", None),
}


def run(grid: Any, starts: Any, goals: Any, order: str, seed: int, t: float, anytime: bool) -> Dict[str, Any]:
    policy, options = ORDERS[order]
    r = lmstar.solve(grid, starts, goals, planner="lacam", policy=policy, options=options, time_limit=t, seed=seed,
                     anytime=anytime)
    if not r.solved:
        return {"status": r.status, "ratio": None, "ms": None}
    report = lmstar.validate(grid, starts, goals, r.paths)
    if not report["valid"] or report["costs"]["sum_of_loss"] != r.sum_of_loss:
        raise SystemExit(f"{order}: invalid or misreported solution: {report['violations'][:3]}")
    first_ms = r.improvements[0][0] * 1000 if r.improvements else r.runtime_s * 1000
    return {"status": r.status, "ratio": r.sum_of_loss / r.soc_lb, "ms": first_ms,
            "model_ms": r.policy_time_s * 1000, "expanded": r.expanded}


def summarize(rows: List[Dict[str, Any]], key: str) -> None:
    by_n: Dict[int, List[Dict[str, Any]]] = {}
    for r in rows:
        by_n.setdefault(r["n"], []).append(r)
    print(f"\n{key}: {'N':>4} {'order':<16} {'solved':>7} {'SoL/LB':>8} {'ms':>8} {'model ms':>9} "
          f"{'cheaper':>8} {'dearer':>7}")
    for n, rs in sorted(by_n.items()):
        every = [r for r in rs if all(r[key][o]["ratio"] is not None for o in ORDERS)]
        for o in ORDERS:
            solved = sum(r[key][o]["ratio"] is not None for r in rs)
            med = statistics.median(r[key][o]["ratio"] for r in every) if every else float("nan")
            ms = statistics.median(r[key][o]["ms"] for r in every) if every else float("nan")
            model = statistics.median(r[key][o]["model_ms"] for r in every) if every else float("nan")
            both = [r for r in rs if r[key][o]["ratio"] is not None and r[key]["distance"]["ratio"] is not None]
            cheaper = sum(r[key][o]["ratio"] < r[key]["distance"]["ratio"] for r in both)
            dearer = sum(r[key][o]["ratio"] > r[key]["distance"]["ratio"] for r in both)
            print(f"{'':{len(key) + 1}} {n:>4} {o:<16} {solved:>3}/{len(rs):<3} {med:>8.4f} {ms:>8.1f} {model:>9.1f} "
                  f"{cheaper:>8} {dearer:>7}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", default="200,300,400", help="agent counts on the 32 x 32 maps")
    ap.add_argument("-t", type=float, default=5.0, help="time limit to the first solution (s)")
    ap.add_argument("--anytime-t", type=float, default=0.0, help="also run anytime for this long (0: not)")
    ap.add_argument("--seeds", default="0,1", help="LaCAM's seeds")
    ap.add_argument("--orders", default="model/tie-break,model/free",
                    help="the orders to run beside the distance (" + ", ".join(list(ORDERS)[1:]) + ")")
    ap.add_argument("--scenarios", type=int, default=None, help="the first K scenarios of each map (default: all)")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    args = ap.parse_args()
    ns = [int(x) for x in args.N.split(",")]
    seeds = [int(x) for x in args.seeds.split(",")]
    for o in [o for o in ORDERS if o != "distance" and o not in args.orders.split(",")]:
        del ORDERS[o]
    rows: List[Dict[str, Any]] = []
    for group, name, n, (grid, starts, goals) in instances(ns, [], 0, args.scenarios):
        for seed in seeds:
            row: Dict[str, Any] = {"group": group, "instance": name, "n": n, "seed": seed}
            row["first"] = {o: run(grid, starts, goals, o, seed, args.t, False) for o in ORDERS}
            if args.anytime_t > 0:
                row["anytime"] = {o: run(grid, starts, goals, o, seed, args.anytime_t, True) for o in ORDERS}
            rows.append(row)
            print(f"{name} seed {seed}: " + "  ".join(
                f"{o} {'-' if v['ratio'] is None else format(v['ratio'], '.3f')}" for o, v in row["first"].items()),
                flush=True)
    summarize(rows, "first")
    if args.anytime_t > 0:
        summarize(rows, "anytime")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()

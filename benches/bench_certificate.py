"""How often an anytime run's proven bound is tighter than ``sum_of_loss / soc_lb`` (run:
``python benches/bench_certificate.py``).

The certificate (docs/architecture.md, "The certificate") divides the incumbent by the pairwise
lower bound instead of ``soc_lb``. Instances: the first N agents (``-N``, default 20, 40, 60) of
the first three shipped scenarios of each of the four 32 x 32 MovingAI maps (``random-32-32-20``
ships one), ``anytime=True`` for ``-t`` seconds (default 5) with each planner of ``--planners``
(default ``odrmstar,lacam``). Per planner and N: instances solved, how many proved a bound
strictly below ``sum_of_loss / soc_lb``, the median of both ratios, and the median gain of the
lower bound over ``soc_lb``. Every solution is checked with lmstar's validator; ``--json FILE``
writes every row.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from pathlib import Path
from typing import Any, Dict, List

import lmstar
from lmstar.shipped import DATA_DIR

MAPS_32 = ["maze-32-32-2", "maze-32-32-4", "random-32-32-20", "room-32-32-4"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", default="20,40,60")
    ap.add_argument("-t", type=float, default=5.0)
    ap.add_argument("--planners", default="odrmstar,lacam")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows: List[Dict[str, Any]] = []
    for n in [int(x) for x in args.N.split(",")]:
        for m in MAPS_32:
            scens = sorted(p for p in os.listdir(DATA_DIR) if p.startswith(m + "-random-"))[:3]
            for scen in scens:
                grid, starts, goals = lmstar.load_instance(lmstar.data_path(m + ".map"), lmstar.data_path(scen), n)
                for planner in args.planners.split(","):
                    r = lmstar.solve(grid, starts, goals, planner=planner, anytime=True, time_limit=args.t)
                    row = {"instance": f"{scen} N={n}", "n": n, "planner": planner, "status": r.status}
                    if r.solved:
                        report = lmstar.validate(grid, starts, goals, r.paths)
                        if not report["valid"] or report["costs"]["sum_of_loss"] != r.sum_of_loss:
                            raise SystemExit(f"{planner} {scen} N={n}: invalid or misreported solution")
                        assert r.lower_bound is not None and r.proven_bound is not None
                        row.update(sum_of_loss=r.sum_of_loss, soc_lb=r.soc_lb, lower_bound=r.lower_bound,
                                   proven_bound=r.proven_bound, ratio=r.sum_of_loss / r.soc_lb)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    print(f"\n{'planner':<10} {'N':>3} {'solved':>7} {'tighter':>8} {'bound':>7} {'SoL/LB':>7} {'LB gain':>8}")
    for planner in args.planners.split(","):
        for n in sorted({r["n"] for r in rows}):
            rs = [r for r in rows if r["planner"] == planner and r["n"] == n]
            ok = [r for r in rs if r["status"] == "solved"]
            tighter = sum(r["proven_bound"] < r["ratio"] - 1e-12 for r in ok)

            def med(key: str) -> float:
                return statistics.median(r[key] for r in ok) if ok else float("nan")
            gain = statistics.median((r["lower_bound"] - r["soc_lb"]) / r["soc_lb"] for r in ok) if ok else float("nan")
            print(f"{planner:<10} {n:>3} {len(ok):>3}/{len(rs):<3} {tighter:>4}/{len(ok):<3} "
                  f"{med('proven_bound'):>7.4f} {med('ratio'):>7.4f} {100 * gain:>7.2f}%")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()

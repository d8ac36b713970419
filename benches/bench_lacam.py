"""LaCAM* (``planner="lacam"``) against LaCAM3 on the same instances, in one run (run:
``python benches/bench_lacam.py --lacam3 PATH/TO/lacam3``; docs/benchmarks.md says how to build
LaCAM3).

Two measurements, each with the baseline run in the same process on the same instances:

* ``first``: time to the first solution. Ours: ``lmstar.solve(planner="lacam")``'s
  ``runtime_s``; LaCAM3 ``--no-all --no-multi-thread`` (plain LaCAM, stops at its first
  solution): its result file's ``comp_time``. Median of the per-instance ratios ours / LaCAM3
  per group (the 32 x 32 maps at each N; each larger map at each N).
* ``anytime``: ``-t`` seconds each (default 5). Ours ``anytime=True``; LaCAM3 ``--no-multi-thread``
  (LaCAM* with its default refinement). Success and the median ``sum_of_loss / soc_lb``.

``--policy`` sets our PIBT order (default ``optimal``: plain LaCAM's; ``avoid`` is the cheapest
first solution, docs/results.md, "LaCAM*").

Every solution, ours and LaCAM3's, is checked with lmstar's validator while timing (an invalid
one aborts the run). Instances: the first N agents of every shipped scenario of the four 32 x 32
MovingAI maps (a scenario with fewer than N agents is skipped and counted), and seeded random
instances (``--seed``) on warehouse-10-20-10-2-1 and room-64-64-8 (their shipped scenarios have
100 agents). ``--json FILE`` writes every row.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Tuple

import lmstar
from lmstar import _lmstar
from lmstar.eval.external import first_solution_ms
from lmstar.shipped import DATA_DIR

MAPS_32 = ["maze-32-32-2", "maze-32-32-4", "random-32-32-20", "room-32-32-4"]
MAPS_LARGE = ["warehouse-10-20-10-2-1", "room-64-64-8"]


def instances(ns: List[int], ns_large: List[int], seed: int,
              scenarios: Optional[int]) -> Iterator[Tuple[str, str, int, Any]]:
    """``(group, name, n, (grid, starts, goals))`` for every instance; prints the skipped ones."""
    for n in ns:
        for m in MAPS_32:
            scens = sorted(p for p in os.listdir(DATA_DIR) if p.startswith(m + "-random-"))
            for scen in scens[:scenarios]:
                size = len(_lmstar.read_scen(str(lmstar.data_path(scen))))
                if size < n:
                    print(f"  skip {scen} N={n}: the scenario has {size} agents", file=sys.stderr)
                    continue
                yield f"32x32 N={n}", f"{scen} N={n}", n, lmstar.load_instance(lmstar.data_path(m + ".map"),
                                                                          lmstar.data_path(scen), n)
    for m in MAPS_LARGE:
        grid = _lmstar.read_map(str(lmstar.data_path(m + ".map")))
        for n in ns_large:
            for k in range(1, 4 if scenarios is None else scenarios + 1):
                starts, goals = _lmstar.random_instance(grid, n, _lmstar.derive_seed(seed, k))
                yield f"{m} N={n}", f"{m} seed {k} N={n}", n, (grid, starts, goals)


def run_lacam3(binary: str, grid: Any, starts: Any, goals: Any, n: int, t: float, seed: int, first_only: bool,
               tmp: Path) -> Dict[str, Any]:
    """Runs LaCAM3 on the instance (written as a .map/.scen pair) and returns its time (ms), sum
    of loss and soc_lb as lmstar's validator computes them (``None`` when it found nothing).
    LaCAM3 reads ``-t`` as whole seconds: the limit is rounded up."""
    map_path, scen_path, out = tmp / "x.map", tmp / "x.scen", tmp / "result.txt"
    h, w = grid.shape
    map_path.write_text(f"type octile\nheight {h}\nwidth {w}\nmap\n"
                        + "".join("".join("." if c else "@" for c in row) + "\n" for row in grid))
    _lmstar.write_scen(str(scen_path), "x.map", grid, starts, goals)
    if out.exists():
        out.unlink()
    cmd = [binary, "-m", str(map_path), "-i", str(scen_path), "-N", str(n), "-t", str(max(1, math.ceil(t))),
           "-s", str(seed), "--no-multi-thread", "--verbose", "0",
           "-o", str(out)] + (["--no-all"] if first_only else [])
    subprocess.run(cmd, check=True, capture_output=True, timeout=t + 30)
    res = lmstar.read_result(str(out))
    if not res.get("paths"):
        return {"ms": None, "sum_of_loss": None, "soc_lb": None}
    report = lmstar.validate(grid, starts, goals, res["paths"])
    if not report["valid"]:
        raise SystemExit(f"LaCAM3's solution is invalid: {report['violations'][:3]}")
    costs = report["costs"]
    total = float(res["comp_time_ms"] or "nan")
    first = first_solution_ms(out)
    return {"ms": total, "first_ms": total if first is None else first,
            "sum_of_loss": costs["sum_of_loss"], "soc_lb": costs["soc_lb"]}


def run_ours(grid: Any, starts: Any, goals: Any, t: float, seed: int, anytime: bool,
             policy: str = "optimal") -> Dict[str, Any]:
    r = lmstar.solve(grid, starts, goals, planner="lacam", policy=policy, time_limit=t, seed=seed, anytime=anytime)
    if not r.solved:
        return {"ms": None, "sum_of_loss": None, "soc_lb": r.soc_lb, "status": r.status}
    report = lmstar.validate(grid, starts, goals, r.paths)
    if not report["valid"] or report["costs"]["sum_of_loss"] != r.sum_of_loss:
        raise SystemExit(f"our solution is invalid or misreported: {report['violations'][:3]}")
    first_ms = r.improvements[0][0] * 1000 if r.improvements else r.runtime_s * 1000
    return {"ms": first_ms, "first_ms": first_ms, "sum_of_loss": r.sum_of_loss, "soc_lb": r.soc_lb, "status": r.status,
            "proven_optimal": r.proven_bound == 1.0}


def summarize(rows: List[Dict[str, Any]], mode: str) -> None:
    groups: Dict[str, List[Dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    if mode == "first":
        print(f"\n{'group':<30} {'inst':>4} {'ours ms':>9} {'LaCAM3 ms':>10} {'median ratio':>13} "
              f"{'solved ours/LaCAM3':>19}")
        for g, rs in groups.items():
            both = [r for r in rs if r["ours"]["ms"] is not None and r["lacam3"]["ms"] is not None]
            ratio = statistics.median(r["ours"]["ms"] / max(r["lacam3"]["ms"], 1e-3)
                                      for r in both) if both else float("nan")
            ours = statistics.median(r["ours"]["ms"] for r in both) if both else float("nan")
            peer = statistics.median(r["lacam3"]["ms"] for r in both) if both else float("nan")
            solved = f"{sum(r['ours']['ms'] is not None for r in rs)}/{sum(r['lacam3']['ms'] is not None for r in rs)}"
            print(f"{g:<30} {len(rs):>4} {ours:>9.1f} {peer:>10.1f} {ratio:>13.2f} {solved:>19}")
    else:
        print(f"\n{'group':<30} {'inst':>4} {'solved ours':>11} {'solved LaCAM3':>13} {'SoL/LB ours':>12} "
              f"{'SoL/LB LaCAM3':>14} {'proven opt.':>11} {'first ms ours':>13} {'first ms LaCAM3':>15}")
        for g, rs in groups.items():
            def med(side: str) -> float:
                v = [r[side]["sum_of_loss"] / r[side]["soc_lb"] for r in rs if r[side]["sum_of_loss"] is not None]
                return statistics.median(v) if v else float("nan")

            def first(side: str) -> float:  # median over the instances both solved
                v = [r[side]["first_ms"] for r in rs if r["ours"]["ms"] is not None and r["lacam3"]["ms"] is not None]
                return statistics.median(v) if v else float("nan")
            print(f"{g:<30} {len(rs):>4} {sum(r['ours']['ms'] is not None for r in rs):>11} "
                  f"{sum(r['lacam3']['ms'] is not None for r in rs):>13} {med('ours'):>12.4f} {med('lacam3'):>14.4f} "
                  f"{sum(bool(r['ours'].get('proven_optimal')) for r in rs):>11} {first('ours'):>13.1f} "
                  f"{first('lacam3'):>15.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lacam3", required=True, help="the LaCAM3 binary (built from its sources)")
    ap.add_argument("--mode", choices=["first", "anytime"], default="first")
    ap.add_argument("-N", default="100,200,300,400", help="agent counts on the 32 x 32 maps")
    ap.add_argument("--large-N", default="500,1000", help="agent counts on the larger maps")
    ap.add_argument("-t", type=float, default=None, help="time limit (default: 10 s first, 5 s anytime)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", default="optimal", help="our LaCAM*'s policy (PIBT's order), e.g. avoid")
    ap.add_argument("--scenarios", type=int, default=None, help="the first K scenarios of each map (default: all)")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    args = ap.parse_args()
    t = args.t if args.t is not None else (10.0 if args.mode == "first" else 5.0)
    ns = [int(x) for x in args.N.split(",") if x]
    ns_large = [int(x) for x in args.large_N.split(",") if x]
    rows: List[Dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as d:
        for group, name, n, (grid, starts, goals) in instances(ns, ns_large, args.seed, args.scenarios):
            ours = run_ours(grid, starts, goals, t, args.seed, args.mode == "anytime", args.policy)
            peer = run_lacam3(args.lacam3, grid, starts, goals, n, t, args.seed, args.mode == "first", Path(d))
            rows.append({"group": group, "instance": name, "ours": ours, "lacam3": peer})
            print(f"  {name:<40} ours {ours['ms'] if ours['ms'] is None else round(ours['ms'], 1)} ms "
                  f"SoL {ours['sum_of_loss']}  LaCAM3 {peer['ms']} ms SoL {peer['sum_of_loss']}", file=sys.stderr)
    summarize(rows, args.mode)
    if args.json:
        Path(args.json).write_text(json.dumps({"mode": args.mode, "t": t, "seed": args.seed, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()

"""Where LM*'s time goes, and how its two knobs (the optimal-policy prior and the fallback slack)
change it. Run: ``python benches/bench_lmstar.py [--model M.onnx] [--quick]``.

For every instance (the first scenario of the four shipped MovingAI maps and a seeded random
20 % map, at several N) it solves with the planner's optimal policy (the baseline, same
process) and with LM* under each (prior, slack) setting, validates every solution, and reports
per setting: instances solved, the sum over instances solved by both of nodes expanded and of
the max collision set against the baseline, the cost ratio, and the split of LM*'s time into
building observations, running the model and the rest of the search.
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Dict, List, Optional, Tuple

import lmstar
from lmstar import _lmstar
from lmstar.learned.policy import ModelPolicy


def instances(ns: List[int]) -> List[Tuple[str, Any, Any, Any]]:
    out = []
    for name in ("random-32-32-20", "room-32-32-4", "maze-32-32-2", "maze-32-32-4"):
        for n in ns:
            grid, starts, goals = lmstar.load_instance(lmstar.data_path(f"{name}.map"),
                                                       lmstar.data_path(f"{name}-random-1.scen"), n)
            out.append((f"{name} N={n}", grid, starts, goals))
    grid = _lmstar.unseen_map(0, 0)
    for n in ns:
        starts, goals = _lmstar.dataset_instance("unseen", 0, 0, grid, n)
        out.append((f"unseen-000 N={n}", grid, starts, goals))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="ONNX model (default: the shipped one)")
    ap.add_argument("--planners", default="mstar,odrmstar")
    ap.add_argument("--eps", type=float, default=1.1)
    ap.add_argument("--limit", type=float, default=10.0, help="time limit per solve (s)")
    ap.add_argument("--settings", default="0:none,0:1,2:1,4:1,4:0,8:1",
                    help="comma-separated prior:slack pairs ('none' = infinite slack)")
    ap.add_argument("--quick", action="store_true", help="N = 10, 20 only")
    args = ap.parse_args()
    ns = [10, 20] if args.quick else [10, 20, 30]
    settings: List[Tuple[float, Optional[float]]] = []
    for item in args.settings.split(","):
        prior, slack = item.split(":")
        settings.append((float(prior), None if slack == "none" else float(slack)))
    cases = instances(ns)
    print(f"eps {args.eps}, {args.limit:g} s per solve, {len(cases)} instances; baseline = the planner with "
          "its optimal policy, same process\n")
    print("| planner | setting | solved | baseline solved | expanded / baseline | max coll. set / baseline "
          "| cost / baseline | LM* time: observations | model | search |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for planner in args.planners.split(","):
        base: Dict[str, Any] = {}
        for name, grid, starts, goals in cases:
            base[name] = lmstar.solve(grid, starts, goals, planner=planner, inflation=args.eps, time_limit=args.limit)
        for prior, slack in settings:
            solved = 0
            sums = {"exp": 0, "bexp": 0, "mcs": 0, "bmcs": 0, "cost": 0, "bcost": 0}
            obs_s = model_s = total_s = 0.0
            for name, grid, starts, goals in cases:
                policy = ModelPolicy(grid, goals, args.model, phi_prior=prior, fallback_slack=slack)
                t0 = time.perf_counter()
                r = lmstar.solve(grid, starts, goals, planner=planner, inflation=args.eps, time_limit=args.limit,
                                 policy=policy)
                total_s += time.perf_counter() - t0
                obs_s += policy.observe_s
                model_s += policy.model_s
                if not r.solved:
                    continue
                assert lmstar.validate(grid, starts, goals, r.paths)["valid"], name
                solved += 1
                b = base[name]
                if b.solved:
                    sums["exp"] += r.expanded
                    sums["bexp"] += b.expanded
                    sums["mcs"] += r.max_collision_set
                    sums["bmcs"] += b.max_collision_set
                    sums["cost"] += r.sum_of_loss
                    sums["bcost"] += b.sum_of_loss
            bsolved = sum(b.solved for b in base.values())

            def ratio(a: str, b: str) -> str:
                return f"{sums[a] / sums[b]:.2f}" if sums[b] else "-"

            label = f"prior {prior:g}, slack {'inf' if slack is None else f'{slack:g}'}"
            search_s = max(0.0, total_s - obs_s - model_s)
            print(f"| {planner} | {label} | {solved}/{len(cases)} | {bsolved}/{len(cases)} | {ratio('exp', 'bexp')} "
                  f"| {ratio('mcs', 'bmcs')} | {ratio('cost', 'bcost')} | {100 * obs_s / total_s:.0f} % "
                  f"| {100 * model_s / total_s:.0f} % | {100 * search_s / total_s:.0f} % |", flush=True)


if __name__ == "__main__":
    main()

"""Python-level benchmark of ``lmstar.solve`` (run: ``python benches/bench_solve.py``;
``--policy model`` for LM*(ODrM*) with the default model, ``--model M`` for another).

For ODrM* at eps = 1.1 and 1.0 on ``random-32-32-20`` random-1 (first N agents) and on seeded
random 32x32 20 % maps it reports the wall time of ``lmstar.solve`` as seen from Python against
the search's own ``runtime_s`` measured in the same call (the baseline): the ratio is what the
Python layer costs. Every solution is checked with the independent validator, and the cost at
eps = 1.1 against the bound of the eps = 1.0 optimum.
"""

from __future__ import annotations

import argparse
import statistics
import time

import lmstar
from lmstar import _lmstar


def instances(ns):
    scen = lmstar.data_path("random-32-32-20-random-1.scen")
    mp = lmstar.data_path("random-32-32-20.map")
    for n in ns:
        yield f"random-32-32-20 random-1 N={n}", lmstar.load_instance(mp, scen, n)
    grid = _lmstar.random_map(32, 32, 0.2, 1, True)
    for n in ns:
        starts, goals = _lmstar.random_instance(grid, n, 1)
        yield f"seeded random 20 % N={n}", (grid, starts, goals)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", default="10,20,30", help="agent counts (default: 10,20,30)")
    ap.add_argument("-t", type=float, default=10.0, help="time limit per solve (default: 10 s)")
    ap.add_argument("--repeat", type=int, default=5, help="timed repetitions per case (default: 5)")
    ap.add_argument("--policy", default="optimal", choices=["optimal", "avoid", "paths", "model"],
                    help="the individual policy (default: optimal, plain ODrM*)")
    ap.add_argument("--model", default=None, help="with --policy model: an exported .onnx model or a shipped name")
    args = ap.parse_args()
    if args.model is not None and args.policy != "model":
        ap.error("--model needs --policy model")
    ns = [int(x) for x in args.N.split(",")]
    print("| instance | eps | status | sum of loss | Python wall (ms, median) | search runtime_s (ms) "
          "| wall / runtime |")
    print("|---|---|---|---|---|---|---|")
    for name, (grid, starts, goals) in instances(ns):
        optimum = None
        for eps in (1.0, 1.1):
            walls, inner, res = [], [], None
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                res = lmstar.solve(grid, starts, goals, planner="odrmstar", inflation=eps, time_limit=args.t,
                                   policy=args.policy, model=args.model)
                walls.append(time.perf_counter() - t0)
                inner.append(res.runtime_s)
                if not res.solved:
                    break
            assert res is not None
            if res.solved:
                report = lmstar.validate(grid, starts, goals, res.paths)
                assert report["valid"], report["violations"]
                assert report["costs"]["sum_of_loss"] == res.sum_of_loss
                if eps == 1.0:
                    optimum = res.sum_of_loss
                elif optimum is not None:
                    assert optimum <= res.sum_of_loss <= eps * optimum
            w, r = statistics.median(walls), statistics.median(inner)
            cost = res.sum_of_loss if res.solved else "-"
            print(f"| {name} | {eps} | {res.status} | {cost} | {w * 1e3:.2f} | {r * 1e3:.2f} "
                  f"| {w / max(r, 1e-9):.2f} |")


if __name__ == "__main__":
    main()

"""The model's share of LM*(ODrM*)'s runtime on the demo instance, cold and warm.

    python benches/demo_model_share.py            # 30 solves in this process
    python benches/demo_model_share.py --runs 50 --agents 20 --eps 1.1
    python benches/demo_model_share.py --model lmstar-local-32.onnx   # a shipped name or a path
    # the old default (archived):
    python benches/demo_model_share.py --model docs/experiments/defaults/lmstar-local.onnx --race 0

Solves the instance of ``lmstar demo`` (the first N agents of the shipped
random-32-32-20-random-1.scen, eps 1.1, LM* at its defaults) ``--runs`` times in one process and
reports the first run (caches cold, as in ``lmstar demo``) and the median of the rest: runtime,
time in the model, the model's share and microseconds per prediction. Every run must solve with
the same cost and the same number of predictions (asserted), and every solution is checked by
the validator. To compare two builds, run this script once per build, alternately, on an idle
machine (docs/benchmarks.md, "The tiled evaluator").
"""

from __future__ import annotations

import argparse
import statistics
from typing import Callable

import lmstar


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=30, help="solves in this process (default: 30)")
    ap.add_argument("--agents", "-N", type=int, default=20, help="agents (default: 20)")
    ap.add_argument("--eps", type=float, default=1.1, help="inflation (default: 1.1)")
    ap.add_argument("--model", default=None, help="an exported .onnx model (default: the shipped one)")
    ap.add_argument("--race", type=int, default=None, metavar="K",
                    help="race plain ODrM* against LM*(ODrM*), K turns to one; 0: no race (default: LM*'s, race=1)")
    args = ap.parse_args()
    if args.runs < 2:
        ap.error("--runs must be at least 2")
    grid, starts, goals = lmstar.load_instance(
        lmstar.data_path("random-32-32-20.map"),
        lmstar.data_path("random-32-32-20-random-1.scen"),
        args.agents,
    )
    rows = []
    for _ in range(args.runs):
        r = lmstar.solve(grid, starts, goals, planner="odrmstar", inflation=args.eps, policy="model", model=args.model,
                         options=lmstar.PolicyOptions(race=args.race))
        assert r.status == "solved", r.status
        report = lmstar.validate(grid, starts, goals, r.paths)
        assert report["valid"], report["violations"]
        rows.append(r)
    assert len({(r.soc, r.predictions) for r in rows}) == 1, "runs differ"
    first, rest = rows[0], rows[1:]

    def med(f: Callable[[lmstar.SolveResult], float]) -> float:
        return statistics.median(f(r) for r in rest)

    raced = "" if first.race_winner is None else f", raced (won by {first.race_winner})"
    print(f"LM*(ODrM*) on the demo instance, N = {args.agents}, eps {args.eps}{raced}: "
          f"{first.expanded} expansions, {first.policy_queries} queries, {first.predictions} predictions")
    print("            runtime ms  model ms  model share  us / prediction")
    for name, get in (("first", lambda f: f(first)), (f"median {len(rest)}", med)):
        print(f"{name:10}  {get(lambda r: 1e3 * r.runtime_s):10.3f}  {get(lambda r: 1e3 * r.model_time_s):8.3f}"
              f"  {get(lambda r: 100 * r.model_time_s / r.runtime_s):10.1f} %"
              f"  {get(lambda r: 1e6 * r.model_time_s / max(r.predictions, 1)):15.2f}")


if __name__ == "__main__":
    main()

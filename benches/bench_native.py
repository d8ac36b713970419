"""The core-run model (docs/benchmarks.md, "LM* in the core: query cost").

    python benches/bench_native.py [--model M.onnx]

1. CPU time per observation of ``NativeModel.predict_logits`` at batch 1, 2, 4, 8, 16 (includes
   the Python call; the search calls tract directly).
2. LM*(ODrM*) (tie-break, gate 2) on maze-32-32-4 random-1, N = 60, eps 10, with ODrM* as the
   baseline in the same process: expansions, policy queries, asked, predictions, runtime, policy
   and model time. Both solutions are validated.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import lmstar
from lmstar.learned.policy import load_policy_model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="an agent-centred ONNX model (default: the shipped one)")
    args = ap.parse_args()
    model = load_policy_model(args.model)
    for b in (1, 2, 4, 8, 16):
        x = np.random.default_rng(0).random((b, 8, 11, 11), dtype=np.float32)
        model.predict_logits(x)
        n = 2000 if b < 8 else 500
        t0 = time.process_time()
        for _ in range(n):
            model.predict_logits(x)
        dt = (time.process_time() - t0) / n
        print(f"batch {b:2d}: {dt * 1e6:6.1f} us per call, {dt * 1e6 / b:5.1f} us per observation")
    g, s, t = lmstar.load_instance(lmstar.data_path("maze-32-32-4.map"),
                                   lmstar.data_path("maze-32-32-4-random-1.scen"), 60)
    for name, kw in (("ODrM*", {}), ("LM*(ODrM*)", {"policy": "model", "model": args.model})):
        r = lmstar.solve(g, s, t, planner="odrmstar", inflation=10, time_limit=10, **kw)
        assert r.solved and lmstar.validate(g, s, t, r.paths)["valid"]
        print(f"{name:11s} expanded {r.expanded:8d}  runtime {r.runtime_s:.3f} s  policy {r.policy_time_s:.3f} s  "
              f"model {r.model_time_s:.3f} s  queries {r.policy_queries}  asked {r.policy_asked}  "
              f"predictions {r.predictions}")


if __name__ == "__main__":
    main()

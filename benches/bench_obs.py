"""Observation throughput, single-threaded (run: ``python benches/bench_obs.py [--quick]``).

Observations (docs/architecture.md, "Observations and the expert data", 10 x 32 x 32 float32)
built per second on one core, in batches of 64, with N = 30 agents on seeded random 32 x 32 maps
with 20 % blocked cells:

* one configuration: 64 observations of one joint configuration (``ObservationBuilder.build``,
  agents 0..29 then again, tables built once per instance);
* random samples: 64 random ``(instance, t, agent)`` samples over a few hundred instances
  (``SampleBuilder.fill``, its table cache warm);
* ``observations()``: the one-call function, which recomputes the instance tables each call.

The baseline is a vectorised NumPy builder of the same spec in the same process, with the same
per-instance precomputation (distance fields, phi tables, the sum of the channel-3 fields) done
outside the timed region. Every batch of both builders is compared (atol 1e-6) outside the
timed region. The instances' joint paths are synthetic: every agent follows its own phi to its
goal, ignoring the others (SampleBuilder only requires legal moves that end on the goals).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Callable, List, Tuple  # noqa: E402

import numpy as np  # noqa: E402

from lmstar import _lmstar  # noqa: E402

SIDE = 32
PLANE = SIDE * SIDE
BATCH = 64
N_AGENTS = 30


# ---------------------------------------------------------------------------------------------
# A vectorised NumPy builder (the baseline)


@dataclass
class Tables:
    """Per-instance tables in the padded 32 x 32 frame (cells are r * 32 + c)."""

    blocked: np.ndarray  # (1024,) float32
    goals: np.ndarray  # (N,) int64
    fields: np.ndarray  # (N, 1024) float32, channel 3 of every agent
    full_sum: np.ndarray  # (1024,) float64, sum of the fields
    nxt: np.ndarray  # (N, 1024) int64, phi of every agent from every cell


def distance_fields(free: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Level-synchronous BFS of all agents at once on the padded frame: (N, 32, 32), -1 = none."""
    n = len(goals)
    dist = np.full((n, SIDE, SIDE), -1, dtype=np.int64)
    frontier = np.zeros((n, SIDE, SIDE), dtype=bool)
    frontier[np.arange(n), goals // SIDE, goals % SIDE] = True
    dist[frontier] = 0
    level = 0
    while frontier.any():
        grown = np.zeros_like(frontier)
        grown[:, 1:, :] |= frontier[:, :-1, :]
        grown[:, :-1, :] |= frontier[:, 1:, :]
        grown[:, :, 1:] |= frontier[:, :, :-1]
        grown[:, :, :-1] |= frontier[:, :, 1:]
        frontier = grown & free[None] & (dist < 0)
        level += 1
        dist[frontier] = level
    return dist


def phi_tables(dist: np.ndarray) -> np.ndarray:
    """phi of every agent from every cell: the first of up, down, left, right one closer."""
    n = dist.shape[0]
    cells = np.arange(PLANE).reshape(SIDE, SIDE)
    big = np.full((n, SIDE, SIDE), -5, dtype=np.int64)
    up, down, left, right = big.copy(), big.copy(), big.copy(), big.copy()
    up[:, 1:, :] = dist[:, :-1, :]
    down[:, :-1, :] = dist[:, 1:, :]
    left[:, :, 1:] = dist[:, :, :-1]
    right[:, :, :-1] = dist[:, :, 1:]
    want = dist - 1
    moving = dist > 0
    nxt = np.select(
        [moving & (up == want), moving & (down == want), moving & (left == want), moving & (right == want)],
        [cells - SIDE, cells + SIDE, cells - 1, cells + 1],
        default=cells,
    )
    return nxt.reshape(n, PLANE)


def numpy_tables(grid: np.ndarray, goals_rc: np.ndarray) -> Tables:
    h, w = grid.shape
    free = np.zeros((SIDE, SIDE), dtype=bool)
    free[:h, :w] = grid
    goals = goals_rc[:, 0] * SIDE + goals_rc[:, 1]
    dist = distance_fields(free, goals)
    flat = dist.reshape(len(goals), PLANE)
    scale = (1.0 / (flat.max(axis=1) + 1.0)).astype(np.float32)
    fields = np.where(flat >= 0, flat.astype(np.float32) * scale[:, None], np.float32(1.0)).astype(np.float32)
    return Tables(
        blocked=(~free).reshape(PLANE).astype(np.float32),
        goals=goals.astype(np.int64),
        fields=fields,
        full_sum=fields.sum(axis=0, dtype=np.float64),
        nxt=phi_tables(dist).astype(np.int32),
    )


def other_planes(cells: np.ndarray, own: np.ndarray) -> np.ndarray:
    """0/1 planes of the other agents: cells (B, P, N) padded cells of P planes, own (B,) index
    of the observed agent; returns (B, P, 1024) float32."""
    b, p, n = cells.shape
    base = (np.arange(b * p) * PLANE).reshape(b, p, 1)
    counts = np.bincount((base + cells).ravel(), minlength=b * p * PLANE).reshape(b, p, PLANE)
    rows = np.arange(b)
    mine = cells[rows, :, own]  # (B, P)
    np.subtract.at(counts, (rows[:, None], np.arange(p)[None, :], mine), 1)
    return (counts > 0).astype(np.float32)


@dataclass
class Stacked:
    """The tables of many instances with the same N, stacked for batched gathers."""

    blocked: np.ndarray  # (K, 1024)
    goals: np.ndarray  # (K, N)
    fields: np.ndarray  # (K, N, 1024)
    full_sum: np.ndarray  # (K, 1024)
    nxt: np.ndarray  # (K, N, 1024)

    @staticmethod
    def of(tabs: List[Tables]) -> "Stacked":
        return Stacked(*(np.stack([getattr(t, f) for t in tabs])
                         for f in ("blocked", "goals", "fields", "full_sum", "nxt")))


def numpy_samples(st: Stacked, inst: np.ndarray, pos: np.ndarray, agent: np.ndarray) -> np.ndarray:
    """Observations (B, 10, 1024) of samples on instances ``inst`` in the configurations
    ``pos`` (B, N) (padded cells), observed agent ``agent`` (B,)."""
    b, n = pos.shape
    rows = np.arange(b)
    own = st.fields[inst, agent]  # (B, 1024)
    goals = st.goals[inst]  # (B, N)
    ahead = np.empty((b, 3, n), dtype=np.int64)
    cur = pos
    ki, ai = inst[:, None], np.arange(n)[None, :]
    for s in range(3):
        cur = st.nxt[ki, ai, cur]
        ahead[:, s] = cur
    out = np.zeros((b, 10, PLANE), dtype=np.float32)
    out[:, 0] = st.blocked[inst]
    out[rows, 1, pos[rows, agent]] = 1.0
    out[rows, 2, goals[rows, agent]] = 1.0
    out[:, 3] = own
    if n > 1:
        out[:, 6] = np.maximum((st.full_sum[inst] - own) / (n - 1), 0.0)
    planes = other_planes(np.concatenate([pos[:, None], goals[:, None], ahead], axis=1), agent)
    out[:, 4:6] = planes[:, 0:2]
    out[:, 7:10] = planes[:, 2:5]
    return out


def numpy_config(t: Tables, pos: np.ndarray, who: np.ndarray) -> np.ndarray:
    """Observations (B, 10, 1024) of agents ``who`` in one configuration ``pos`` (N,) padded."""
    n = len(pos)
    b = len(who)
    rows = np.arange(b)
    agents = np.arange(n)
    p1 = t.nxt[agents, pos]
    p2 = t.nxt[agents, p1]
    p3 = t.nxt[agents, p2]
    config = np.stack([pos, t.goals, p1, p2, p3])  # (5, N), shared by the whole batch
    counts = np.zeros((5, PLANE), dtype=np.int64)
    for p in range(5):
        counts[p] = np.bincount(config[p], minlength=PLANE)
    counts_b = np.broadcast_to(counts, (b, 5, PLANE)).copy()
    np.subtract.at(counts_b, (rows[:, None], np.arange(5)[None, :], config[:, who].T), 1)
    planes = (counts_b > 0).astype(np.float32)
    own = t.fields[who]
    out = np.zeros((b, 10, PLANE), dtype=np.float32)
    out[:, 0] = t.blocked
    out[rows, 1, pos[who]] = 1.0
    out[rows, 2, t.goals[who]] = 1.0
    out[:, 3] = own
    if n > 1:
        out[:, 6] = np.maximum((t.full_sum - own) / (n - 1), 0.0)
    out[:, 4:6] = planes[:, 0:2]
    out[:, 7:10] = planes[:, 2:5]
    return out


# ---------------------------------------------------------------------------------------------
# Instances


def synthetic_paths(t: Tables, starts_rc: np.ndarray) -> np.ndarray:
    """(T + 1, N, 2) time-major: every agent follows its phi to its goal, then stays."""
    agents = np.arange(len(starts_rc))
    cur = starts_rc[:, 0] * SIDE + starts_rc[:, 1]
    steps = [cur]
    while (cur != t.goals).any():
        cur = t.nxt[agents, cur]
        steps.append(cur)
    if len(steps) == 1:
        steps.append(cur)
    cells = np.stack(steps)
    return np.stack([cells // SIDE, cells % SIDE], axis=-1).astype(np.int64)


def make_instances(count: int) -> List[Tuple[np.ndarray, np.ndarray, np.ndarray, Tables]]:
    out = []
    for k in range(count):
        grid = _lmstar.random_map(SIDE, SIDE, 0.2, 1000 + k, True)
        starts, goals = _lmstar.random_instance(grid, N_AGENTS, 1000 + k)
        t = numpy_tables(grid, goals)
        out.append((grid, goals, synthetic_paths(t, starts), t))
    return out


# ---------------------------------------------------------------------------------------------
# Timing


def timed(fn: Callable[[], np.ndarray]) -> Tuple[float, np.ndarray]:
    """CPU time of this thread (the Rust builders run in the calling thread): on a shared
    machine, wall time mostly measures the neighbours."""
    t0 = time.thread_time()
    res = fn()
    return time.thread_time() - t0, res


def check(rust: np.ndarray, ref: np.ndarray, what: str) -> None:
    np.testing.assert_allclose(rust.reshape(ref.shape), ref, atol=1e-6, err_msg=what)


def bench_config(instances, batches: int, repeat: int) -> Tuple[float, float, float]:
    """Best-of-repeat rates (obs/s): Rust build, NumPy, Rust observations()."""
    who = (np.arange(BATCH) % N_AGENTS).astype(np.int64)
    builders = [_lmstar.ObservationBuilder(g, goals) for g, goals, _, _ in instances]
    cases = []
    for b in range(batches):
        k = b % len(instances)
        grid, goals, paths, t = instances[k]
        step = paths[(7 * b) % paths.shape[0]]
        cases.append((k, step, step[:, 0] * SIDE + step[:, 1]))
    once_cases = cases[: max(1, len(cases) // 8)]  # observations() is slow: fewer batches
    best = [float("inf")] * 3
    for _ in range(repeat):
        total = [0.0, 0.0, 0.0]
        for k, step, flat in cases:
            grid, goals, _, t = instances[k]
            dt, rust = timed(lambda: builders[k].build(step, who))
            total[0] += dt
            dt, ref = timed(lambda: numpy_config(t, flat, who))
            total[1] += dt
            check(rust, ref, f"one configuration, instance {k}")
        for k, step, _ in once_cases:
            grid, goals, _, _ = instances[k]
            dt, once = timed(lambda: _lmstar.observations(grid, step, goals, who))
            total[2] += dt
            np.testing.assert_array_equal(once, builders[k].build(step, who))
        best = [min(a, b) for a, b in zip(best, total)]
    n = batches * BATCH
    return n / best[0], n / best[1], len(once_cases) * BATCH / best[2]


def bench_samples(instances, batches: int, repeat: int, seed: int = 0) -> Tuple[float, float]:
    sb = _lmstar.SampleBuilder(capacity=max(1024, len(instances)))
    for grid, goals, paths, _ in instances:
        sb.add(grid, goals, paths)
    stacked = Stacked.of([t for _, _, _, t in instances])
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(batches):
        inst = rng.integers(0, len(instances), BATCH)
        t = np.array([rng.integers(0, instances[k][2].shape[0] - 1) for k in inst], dtype=np.int64)
        agent = rng.integers(0, N_AGENTS, BATCH)
        pos = np.stack([instances[k][2][tt, :, 0] * SIDE + instances[k][2][tt, :, 1] for k, tt in zip(inst, t)])
        cases.append((inst.astype(np.int64), t, agent.astype(np.int64), pos))
    # Warm the table cache (every instance once).
    every = np.arange(len(instances), dtype=np.int64)
    sb.fill(every, np.zeros_like(every), np.zeros_like(every))
    best = [float("inf")] * 2
    for _ in range(repeat):
        total = [0.0, 0.0]
        for inst, t, agent, pos in cases:
            dt, (rust, expert, optimal) = timed(lambda: sb.fill(inst, t, agent))
            total[0] += dt
            dt, ref = timed(lambda: numpy_samples(stacked, inst, pos, agent))
            total[1] += dt
            check(rust, ref, "random samples")
            now = pos[np.arange(BATCH), agent]
            nxt = np.array([instances[k][2][tt + 1, a] for k, tt, a in zip(inst, t, agent)])
            moved = nxt[:, 0] * SIDE + nxt[:, 1] - now
            label = np.select([moved == -SIDE, moved == SIDE, moved == -1, moved == 1], [1, 2, 3, 4], 0)
            assert (expert == label).all() and (optimal == label).all()  # the paths follow phi
        best = [min(a, b) for a, b in zip(best, total)]
    n = batches * BATCH
    return n / best[0], n / best[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a short run (50 instances, fewer batches)")
    ap.add_argument("--instances", type=int, default=None, help="number of instances (default 300, quick 50)")
    ap.add_argument("--batches", type=int, default=None, help="timed batches per case (default 1000, quick 100)")
    ap.add_argument("--repeat", type=int, default=None, help="repetitions, best kept (default 3, quick 1)")
    args = ap.parse_args()
    count = args.instances or (50 if args.quick else 300)
    batches = args.batches or (100 if args.quick else 1000)
    repeat = args.repeat or (1 if args.quick else 3)
    t0 = time.perf_counter()
    instances = make_instances(count)
    setup = time.perf_counter() - t0
    steps = [p.shape[0] for _, _, p, _ in instances]
    print(f"{count} instances (32x32, 20 % blocked, N = {N_AGENTS}, {min(steps)}..{max(steps)} time steps), "
          f"batch {BATCH}, {batches} batches x best of {repeat}, single-threaded, rates per CPU second "
          f"of the calling thread; setup {setup:.1f} s")
    rust_cfg, numpy_cfg, rust_once = bench_config(instances, batches, repeat)
    rust_smp, numpy_smp = bench_samples(instances, batches, repeat)
    print()
    print("| batch of 64 | Rust (obs/s) | NumPy (obs/s) | Rust / NumPy |")
    print("|---|---|---|---|")
    print(f"| one configuration (ObservationBuilder.build) | {rust_cfg:,.0f} | {numpy_cfg:,.0f} "
          f"| {rust_cfg / numpy_cfg:.1f} |")
    print(f"| random samples (SampleBuilder.fill) | {rust_smp:,.0f} | {numpy_smp:,.0f} | {rust_smp / numpy_smp:.1f} |")
    print(f"| observations(), tables rebuilt per call | {rust_once:,.0f} | - | - |")
    target = 100_000
    for name, rate in (("one configuration", rust_cfg), ("random samples", rust_smp)):
        verdict = "meets" if rate >= target else "BELOW"
        print(f"{name}: {rate / 1000:.0f} k obs/s/core, {verdict} the 100 k obs/s/core target")


if __name__ == "__main__":
    main()

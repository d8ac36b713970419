"""How much one tie choice moves M*'s search: the lever behind labels from node counts.

    python benches/tie_choices.py [--eps 1.1] [--agents 10 15 20] [--max-generated 200000] [--json OUT]

For every shipped scenario of the four 32 x 32 MovingAI maps and each N, M* with ``phi_i`` is
the baseline. Then, for each agent with more than one shortest move at its start, M* runs again
with that agent's first move forced to each of its other shortest moves (a policy callable in
tie-break mode that answers ``phi_i``'s move everywhere else), so the search keeps M*'s
guarantees and differs from the baseline by one tie choice at the root. Reported: how often such
a choice changes the nodes generated and the max collision set, by how much, and beside it
what ``avoid`` (every tie chosen against the other agents) does to the same instances. Instances
whose baseline generates more than ``--max-generated`` nodes are skipped (each forced run goes
through Python).
"""

from __future__ import annotations

import argparse
import json
from collections import deque
from statistics import median
from typing import Any, Dict, List, Tuple

import numpy as np

import lmstar

MAPS = ("random-32-32-20", "room-32-32-4", "maze-32-32-2", "maze-32-32-4")
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))  # actions 1-4: up, down, left, right


def distances(grid: np.ndarray, goal: Tuple[int, int]) -> np.ndarray:
    """BFS distance to ``goal`` on the free cells of ``grid`` (-1 where unreachable)."""
    h, w = grid.shape
    d = np.full((h, w), -1, np.int64)
    d[goal] = 0
    queue = deque([goal])
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES:
            q = (r + dr, c + dc)
            if 0 <= q[0] < h and 0 <= q[1] < w and grid[q] and d[q] < 0:
                d[q] = d[r, c] + 1
                queue.append(q)
    return d


def shortest_actions(grid: np.ndarray, d: np.ndarray, cell: Tuple[int, int]) -> List[int]:
    """The actions (1-4, in action order) that decrease ``d`` from ``cell``."""
    h, w = grid.shape
    out = []
    for a, (dr, dc) in enumerate(MOVES, start=1):
        q = (cell[0] + dr, cell[1] + dc)
        if 0 <= q[0] < h and 0 <= q[1] < w and grid[q] and d[q] == d[cell] - 1:
            out.append(a)
    return out


def run(grid: np.ndarray, starts: np.ndarray, goals: np.ndarray, eps: float, policy: Any) -> Dict[str, Any]:
    kwargs: Dict[str, Any] = {"policy": policy}
    if callable(policy):
        kwargs["options"] = lmstar.PolicyOptions(policy_mode="tie-break", gate_radius=0)
    r = lmstar.solve(grid, starts, goals, planner="mstar", inflation=eps, time_limit=30, **kwargs)
    return {"status": r.status, "generated": r.generated, "max_collision_set": r.max_collision_set,
            "sum_of_loss": r.sum_of_loss}


def forced(tables: List[np.ndarray], grid: np.ndarray, starts: np.ndarray, who: int, action: int) -> Any:
    """A callable: ``who`` takes ``action`` at the root configuration, everyone else ``phi_i``."""
    root = starts.copy()

    def policy(agents: np.ndarray, positions: np.ndarray, need: np.ndarray) -> np.ndarray:
        at_root = len(agents) == len(root) and np.array_equal(positions, root[agents])
        out = np.empty(len(need), np.int64)
        for k, j in enumerate(need):
            a = int(agents[j])
            if at_root and a == who:
                out[k] = action
            else:
                cell = (int(positions[j, 0]), int(positions[j, 1]))
                moves = shortest_actions(grid, tables[a], cell)
                out[k] = moves[0] if moves else 0
        return out

    return policy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps", type=float, default=1.1)
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 15, 20])
    ap.add_argument("--max-generated", type=int, default=200_000)
    ap.add_argument("--json", default=None, help="write every run here")
    args = ap.parse_args()
    records: List[Dict[str, Any]] = []
    for name in MAPS:
        for scen in lmstar.shipped_scenarios(name):
            for n in args.agents:
                grid, starts, goals = lmstar.load_instance(str(lmstar.data_path(f"{name}.map")),
                                                          str(lmstar.data_path(scen)), n)
                base = run(grid, starts, goals, args.eps, "optimal")
                if base["status"] != "solved" or base["generated"] > args.max_generated:
                    continue
                avoid = run(grid, starts, goals, args.eps, "avoid")
                tables = [distances(grid, (int(g[0]), int(g[1]))) for g in goals]
                for i in range(n):
                    cell = (int(starts[i, 0]), int(starts[i, 1]))
                    moves = shortest_actions(grid, tables[i], cell)
                    if len(moves) < 2:
                        continue
                    others = np.abs(starts - starts[i]).sum(axis=1)
                    near = bool(((others > 0) & (others <= 4)).any())
                    choice = {moves[0]: base}
                    for a in moves[1:]:
                        choice[a] = run(grid, starts, goals, args.eps, forced(tables, grid, starts, i, a))
                    records.append({"map": name, "scen": scen, "agents": n, "agent": i, "near": near,
                                    "phi": moves[0], "avoid_instance": avoid,
                                    "choices": {str(a): r for a, r in choice.items()}})
                print(f"{name} {scen} N={n}: base {base['generated']} generated, "
                      f"{sum(1 for r in records if r['scen'] == scen and r['agents'] == n)} agents with ties",
                      flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(records, f, indent=1)
    report(records)


def report_file(path: str) -> None:
    with open(path) as f:
        report(json.load(f))


def report(records: List[Dict[str, Any]]) -> None:
    solved = [r for r in records if all(c["status"] == "solved" for c in r["choices"].values())]
    if not solved:
        print("no agent with a tie")
        return
    same = cheaper = dearer = cs_moves = 0
    best: List[float] = []
    for r in solved:
        gen = {a: c["generated"] for a, c in r["choices"].items()}
        phi = gen[str(r["phi"])]
        others = [g for a, g in gen.items() if a != str(r["phi"])]
        same += all(g == phi for g in others)
        cheaper += min(others) < phi
        dearer += all(g > phi for g in others)
        best.append(min(gen.values()) / phi)
        cs_moves += len({c["max_collision_set"] for c in r["choices"].values()}) > 1
    k = len(solved)
    print(f"{k} agents with a tie at their start ({sum(r['near'] for r in solved)} with another agent within "
          f"4 cells), over {len({(r['scen'], r['agents']) for r in solved})} instances")
    print(f"another shortest first move than phi_i's: same nodes generated for {same} ({100 * same / k:.1f} %), "
          f"fewer for {cheaper} ({100 * cheaper / k:.1f} %), more for {dearer} ({100 * dearer / k:.1f} %)")
    print(f"cheapest choice / phi_i's, nodes generated: median {median(best):.3f}, min {min(best):.3f}; "
          f"below 0.9 for {sum(x < 0.9 for x in best)}, below 0.5 for {sum(x < 0.5 for x in best)}")
    print(f"a different max collision set for {cs_moves} agents ({100 * cs_moves / k:.1f} %)")
    instances = {(r["scen"], r["agents"]): r for r in solved}
    pairs = [(r["avoid_instance"]["generated"] / r["choices"][str(r["phi"])]["generated"],
              r["avoid_instance"]["max_collision_set"] - r["choices"][str(r["phi"])]["max_collision_set"])
             for r in instances.values() if r["avoid_instance"]["status"] == "solved"]
    if pairs:
        print(f"M* + avoid on the same {len(pairs)} instances: nodes generated / M*'s median "
              f"{median(p[0] for p in pairs):.3f}, fewer on {sum(p[0] < 1 for p in pairs)}, more on "
              f"{sum(p[0] > 1 for p in pairs)}; max collision set smaller on {sum(p[1] < 0 for p in pairs)}, "
              f"larger on {sum(p[1] > 0 for p in pairs)}")


if __name__ == "__main__":
    main()

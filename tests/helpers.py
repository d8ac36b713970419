"""Helpers shared by the test modules (all cells are (row, col))."""

from __future__ import annotations

import contextlib
import heapq
import itertools
import os
import signal
import socket
import subprocess
import sys
import time
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

import lmstar

Cell = Tuple[int, int]

MOVES = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]  # wait, up, down, left, right


def grid_from_rows(rows: Sequence[str]) -> np.ndarray:
    """'.' free, '@' blocked -> (H, W) bool array, True = free."""
    return np.array([[ch == "." for ch in row] for row in rows], dtype=bool)


def assert_valid(grid: np.ndarray, starts, goals, result: lmstar.SolveResult) -> dict:
    """Every solver test ends here: the independent validator must accept the paths and agree
    with the costs the planner reported, and the sum of loss the search accumulated (its goal
    node's g, not computed from the paths) must be the validator's."""
    assert result.status == "solved", result.status
    report = lmstar.validate(grid, starts, goals, result.paths)
    assert report["valid"], report["violations"]
    costs = report["costs"]
    assert costs == {
        "soc": result.soc,
        "sum_of_loss": result.sum_of_loss,
        "makespan": result.makespan,
        "soc_lb": result.soc_lb,
    }
    # The search's own account (its goal node's g) is never below the paths' cost, and equal to
    # it where the search is exact (eps 1 with a policy that keeps the bound).
    assert result.search_cost is not None and costs["sum_of_loss"] <= result.search_cost, (result.search_cost, costs)
    exact = result.inflation == 1.0 and (result.policy in lmstar.planner.NATIVE_POLICIES
                                         or result.policy_mode == "tie-break")
    if exact:
        assert result.search_cost == costs["sum_of_loss"], (result.search_cost, costs)
    return costs


_BRUTE_FORCE: Dict[tuple, Optional[int]] = {}


def brute_force_sum_of_loss(grid: np.ndarray, starts: Sequence[Cell], goals: Sequence[Cell]) -> Optional[int]:
    """Optimal sum of loss by A* over joint configurations (tiny instances only).

    Each agent-step costs 1 except staying on the own goal; vertex and swap conflicts are
    forbidden, following is allowed. Returns None when infeasible. Remembered per instance for
    the session: many tests check several planners and policies against the same optimum."""
    grid = np.asarray(grid, dtype=bool)
    start = tuple(tuple(map(int, s)) for s in starts)
    goal = tuple(tuple(map(int, g)) for g in goals)
    key = (grid.shape, grid.tobytes(), start, goal)
    if key not in _BRUTE_FORCE:
        _BRUTE_FORCE[key] = _brute_force(grid, start, goal)
    return _BRUTE_FORCE[key]


def _brute_force(grid: np.ndarray, start: tuple, goal: tuple) -> Optional[int]:
    """A* over joint configurations; the heuristic, each agent's own grid distance to its goal
    summed, is admissible and consistent (an agent's step changes its distance by at most its
    cost), so the first goal popped is optimal. Moves keep an agent in its start's component,
    so an agent cut off from its goal makes the instance infeasible at once."""
    h, w = grid.shape
    n = len(start)
    successors: Dict[Cell, List[Cell]] = {
        (r, c): [(r + dr, c + dc) for dr, dc in MOVES
                 if 0 <= r + dr < h and 0 <= c + dc < w and grid[r + dr, c + dc]]
        for r in range(h) for c in range(w) if grid[r, c]}

    def distances(source: Cell) -> Dict[Cell, int]:
        dist = {source: 0}
        frontier = [source]
        while frontier:
            nxt_frontier = []
            for cell in frontier:
                for nb in successors[cell]:
                    if nb not in dist:
                        dist[nb] = dist[cell] + 1
                        nxt_frontier.append(nb)
            frontier = nxt_frontier
        return dist

    dist = [distances(g) for g in goal]
    if any(start[i] not in dist[i] for i in range(n)):
        return None

    def heuristic(config: tuple) -> int:
        return sum(dist[i][c] for i, c in enumerate(config))

    best: Dict[tuple, int] = {start: 0}
    heap = [(heuristic(start), 0, start)]
    while heap:
        _, g, config = heapq.heappop(heap)
        if g > best[config]:
            continue
        if config == goal:
            return g
        for nxt in itertools.product(*(successors[c] for c in config)):
            if len(set(nxt)) < n:
                continue
            if any(nxt[i] == config[j] and nxt[j] == config[i] for i in range(n) for j in range(i + 1, n)):
                continue
            cost = g + sum(0 if (config[i] == goal[i] and nxt[i] == goal[i]) else 1 for i in range(n))
            if cost < best.get(nxt, 1 << 60):
                best[nxt] = cost
                heapq.heappush(heap, (cost + heuristic(nxt), cost, nxt))
    return None


def interacting_mask(instances: Sequence[Any], rows: np.ndarray, radius: int = 2) -> np.ndarray:
    """Directly, for samples ``(instance, t, agent)``: another agent within ``radius`` Manhattan
    steps of the sample's agent at ``t`` (the reference of the local samples' filter)."""
    out = np.zeros(len(rows), dtype=bool)
    for b, (k, t, a) in enumerate(rows):
        cells = instances[k].paths[t]
        d = np.abs(cells - cells[a]).sum(axis=1)
        d[a] = radius + 1
        out[b] = d.min() <= radius
    return out


class Run:
    """A finished ``lmstar`` subprocess: exit ``code``, ``out`` and ``err`` text."""

    def __init__(self, proc: "subprocess.CompletedProcess[str]"):
        self.code = proc.returncode
        self.out = proc.stdout
        self.err = proc.stderr

    def assert_bad_input(self, *words: str) -> str:
        """Exit 2, exactly one stderr line 'lmstar: error: ...' containing ``words``, no
        traceback; returns the line."""
        assert self.code == 2, (self.code, self.out, self.err)
        assert "Traceback" not in self.err and "Traceback" not in self.out
        lines = self.err.splitlines()
        assert len(lines) == 1, self.err
        assert lines[0].startswith("lmstar: error: "), lines[0]
        for w in words:
            assert w in lines[0], (w, lines[0])
        return lines[0]


def run_cli(*args: Any, cwd: Any = None, timeout: float = 120) -> Run:
    """``python -m lmstar ARGS...`` in a subprocess (the one command-line runner of the suite)."""
    cmd: List[str] = [sys.executable, "-m", "lmstar", *map(str, args)]
    return Run(subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout))


#: The environment of the Ray tests: token authentication and usage stats off (a user's
#: cluster keeps Ray's default token authentication; see docs/data.md).
RAY_ENV = dict(os.environ, RAY_AUTH_MODE="disabled", RAY_USAGE_STATS_ENABLED="0")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def ray_head(cpus: int = 2) -> Iterator[str]:
    """A Ray head node of this test alone: ``ray start --head --block`` in its own process
    group, stopped by signalling that group (never ``ray stop``, which ends every Ray cluster on
    the machine). Yields its ``HOST:PORT``."""
    port = _free_port()
    proc = subprocess.Popen(["ray", "start", "--head", "--block", f"--num-cpus={cpus}", f"--port={port}",
                             "--include-dashboard=false", "--disable-usage-stats"], env=RAY_ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 180
        while subprocess.run(["ray", "status", f"--address={address}"], env=RAY_ENV, capture_output=True,
                             timeout=120).returncode != 0:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"ray start --head failed: {(proc.stderr.read() if proc.stderr else '')[-2000:]}")
            time.sleep(1.0)
        yield address
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=30)
                break
            except subprocess.TimeoutExpired:
                continue

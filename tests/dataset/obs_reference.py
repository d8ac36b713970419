"""A plain NumPy reference of the observation (docs/architecture.md, "Observations and the
expert data"), written from the documented definition (docs/architecture.md).

Clarity over speed: one breadth-first search per agent with ``collections.deque`` and explicit
per-agent loops. The tests compare the Rust builder against it. All cells are ``(row, col)``;
grids are ``(H, W)`` bool arrays indexed ``grid[row, col]``, ``True`` = free.

Channels (each 32 x 32, maps smaller than that padded with blocked cells at the bottom/right):

0. blocked cells (1 = blocked, padding too)
1. agent i's current cell (one-hot)
2. agent i's goal (one-hot)
3. ``dist_i / (D_i + 1)`` on cells reachable from i's goal (``D_i`` = largest finite
   ``dist_i``); 1 on blocked, unreachable and padding cells
4. the other agents' current cells (0/1)
5. the other agents' goals (0/1)
6. the mean over the other agents of their channel-3 fields (0 when there are none)
7, 8, 9. the other agents' cells 1, 2, 3 steps ahead along their own ``phi_j`` (0/1); an
   agent on its goal stays.

``phi_j`` moves to the first neighbour, in the order up, down, left, right, whose distance to
the goal is one less; it stays on the goal (and where no such neighbour exists).

"The other agents" are the other *members* of the configuration: by default every agent.
"""

from __future__ import annotations

from collections import deque
from typing import List, Optional, Sequence, Tuple

import numpy as np

SIDE = 32
CHANNELS = 10
# Neighbour order of phi: up, down, left, right (actions 1..4; 0 is wait).
NEIGHBOURS: List[Tuple[int, int]] = [(-1, 0), (1, 0), (0, -1), (0, 1)]

Cell = Tuple[int, int]


def bfs_distances(grid: np.ndarray, goal: Cell) -> np.ndarray:
    """Distance of every cell of ``grid`` to ``goal`` along 4-connected free cells.

    Returns an ``(H, W)`` int64 array with -1 on blocked cells and cells that cannot reach the
    goal."""
    h, w = grid.shape
    dist = np.full((h, w), -1, dtype=np.int64)
    gr, gc = goal
    dist[gr, gc] = 0
    queue = deque([(gr, gc)])
    while queue:
        r, c = queue.popleft()
        for dr, dc in NEIGHBOURS:
            nr, nc = r + dr, c + dc
            if 0 <= nr < h and 0 <= nc < w and grid[nr, nc] and dist[nr, nc] < 0:
                dist[nr, nc] = dist[r, c] + 1
                queue.append((nr, nc))
    return dist


def normalised_cost_to_go(grid: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """The 32 x 32 channel-3 field of one agent from its distance grid."""
    h, w = grid.shape
    field = np.ones((SIDE, SIDE), dtype=np.float64)
    largest = int(dist.max())  # the largest finite distance (unreachable cells are -1)
    for r in range(h):
        for c in range(w):
            if dist[r, c] >= 0:
                field[r, c] = dist[r, c] / (largest + 1)
    return field


def phi(grid: np.ndarray, dist: np.ndarray, cell: Cell) -> Cell:
    """One step of the individual optimal policy from ``cell``."""
    h, w = grid.shape
    r, c = cell
    d = dist[r, c]
    if d <= 0:  # on the goal (or a cell that cannot reach it): stay
        return cell
    for dr, dc in NEIGHBOURS:
        nr, nc = r + dr, c + dc
        if 0 <= nr < h and 0 <= nc < w and dist[nr, nc] == d - 1:
            return (nr, nc)
    return cell


def optimal_actions(grid: np.ndarray, positions: Sequence[Cell], goals: Sequence[Cell]) -> np.ndarray:
    """Actions (0 wait, 1 up, 2 down, 3 left, 4 right) of every agent's phi."""
    actions = []
    for pos, goal in zip(positions, goals):
        pos = (int(pos[0]), int(pos[1]))
        nxt = phi(grid, bfs_distances(grid, (int(goal[0]), int(goal[1]))), pos)
        move = (nxt[0] - pos[0], nxt[1] - pos[1])
        actions.append(0 if move == (0, 0) else 1 + NEIGHBOURS.index(move))
    return np.array(actions, dtype=np.int64)


def reference_observations(
    grid: np.ndarray,
    positions,
    goals,
    agents: Optional[Sequence[int]] = None,
    members: Optional[Sequence[int]] = None,
) -> np.ndarray:
    """Observations ``(len(agents), 10, 32, 32)`` float32.

    ``goals`` has one row per agent of the instance. ``members`` (default: every agent) are the
    agent ids forming the configuration and ``positions`` has one row per member;
    ``agents`` (default: every member) are indices into ``members`` of the agents to observe.
    """
    grid = np.asarray(grid, dtype=bool)
    h, w = grid.shape
    if h > SIDE or w > SIDE:
        raise ValueError(f"map is {h} x {w}, larger than {SIDE} x {SIDE}")
    goals_l = [(int(r), int(c)) for r, c in np.asarray(goals).reshape(-1, 2)]
    if members is None:
        members = list(range(len(goals_l)))
    members = [int(m) for m in members]
    pos_l = [(int(r), int(c)) for r, c in np.asarray(positions).reshape(-1, 2)]
    assert len(pos_l) == len(members), "one position per member"
    if agents is None:
        agents = list(range(len(members)))

    blocked = np.ones((SIDE, SIDE), dtype=np.float64)
    for r in range(h):
        for c in range(w):
            if grid[r, c]:
                blocked[r, c] = 0.0

    # Per-member tables: distance grid, channel-3 field, cells 1, 2, 3 steps ahead.
    dists = [bfs_distances(grid, goals_l[a]) for a in members]
    fields = [normalised_cost_to_go(grid, d) for d in dists]
    ahead: List[List[Cell]] = []
    for k in range(len(members)):
        steps = []
        cell = pos_l[k]
        for _ in range(3):
            cell = phi(grid, dists[k], cell)
            steps.append(cell)
        ahead.append(steps)

    out = np.zeros((len(agents), CHANNELS, SIDE, SIDE), dtype=np.float64)
    for b, k in enumerate(agents):
        obs = out[b]
        obs[0] = blocked
        obs[1][pos_l[k]] = 1.0
        obs[2][goals_l[members[k]]] = 1.0
        obs[3] = fields[k]
        others = [j for j in range(len(members)) if j != k]
        for j in others:
            obs[4][pos_l[j]] = 1.0
            obs[5][goals_l[members[j]]] = 1.0
            obs[6] += fields[j]
            for s in range(3):
                obs[7 + s][ahead[j][s]] = 1.0
        if others:
            obs[6] /= len(others)
    return out.astype(np.float32)

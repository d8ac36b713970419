//! The independent solution validator and the costs of a solution.
//!
//! This module deliberately shares nothing with the search: it has its own BFS and its own
//! neighbour test (on `(row, col)`, not on the grid's move table), so that a bug in the planner
//! cannot hide itself in the check.
//!
//! Paths are given per agent (`paths[i][t]` is agent `i`'s dense cell `row * width + col` at time
//! `t`), may have different lengths, and an agent stays on its last cell after its path ends.
//! Every cell reported by a [`Violation`] is `(row, col)`.
//!
//! Costs (section 1 of the spec):
//! - **sum of loss**, the M* objective: every agent-step costs 1, except a step where the agent
//!   is on its own goal at both ends (waiting on the goal is free, even if it leaves later);
//! - **SoC** (MovingAI sum of costs): the sum over agents of the time of their *final* arrival at
//!   the goal, waits before it included (0 for an agent that starts on its goal and never leaves);
//! - **makespan**: the largest final arrival time;
//! - **soc_lb**: the sum of the agents' BFS distances from start to goal.

use std::collections::VecDeque;
use std::fmt;

use crate::dist::DistTable;
use crate::grid::{Cell, Grid};
use crate::instance::Instance;

/// Costs of a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Costs {
    /// Sum of loss (the M* objective): agent-steps, not counting steps that stay on the goal.
    pub sum_of_loss: u64,
    /// Sum of costs (MovingAI): the sum of the agents' final arrival times.
    pub soc: u64,
    /// Makespan: the largest final arrival time.
    pub makespan: u64,
    /// Sum of individual shortest-path lengths (a lower bound of both SoC and sum of loss).
    pub soc_lb: u64,
}

/// The cell of a path at time `t` (the last cell once the path has ended).
#[inline]
fn at(path: &[Cell], t: usize) -> Cell {
    path[t.min(path.len() - 1)]
}

/// The final arrival time at `goal`: one past the last time the agent is elsewhere (0 if never).
/// A path that does not end on `goal` arrives "at" its length.
fn final_arrival(path: &[Cell], goal: Cell) -> usize {
    match path.iter().rposition(|&c| c != goal) {
        Some(t) => t + 1,
        None => 0,
    }
}

/// BFS distance (4-connected, on `(row, col)`) from `from` to `to`; `None` if unreachable.
/// Written independently of [`crate::dist`] on purpose.
fn bfs_distance(grid: &Grid, from: Cell, to: Cell) -> Option<u64> {
    let (h, w) = (grid.height(), grid.width());
    let n = h * w;
    if from as usize >= n || to as usize >= n {
        return None;
    }
    let free = grid.free_mask();
    let mut dist = vec![u64::MAX; n];
    let mut queue = VecDeque::new();
    dist[from as usize] = 0;
    queue.push_back(from as usize);
    while let Some(c) = queue.pop_front() {
        if c == to as usize {
            return Some(dist[c]);
        }
        let (r, col) = (c / w, c % w);
        let mut nbrs = [usize::MAX; 4];
        if r > 0 {
            nbrs[0] = c - w;
        }
        if r + 1 < h {
            nbrs[1] = c + w;
        }
        if col > 0 {
            nbrs[2] = c - 1;
        }
        if col + 1 < w {
            nbrs[3] = c + 1;
        }
        for m in nbrs {
            if m != usize::MAX && free[m] && dist[m] == u64::MAX {
                dist[m] = dist[c] + 1;
                queue.push_back(m);
            }
        }
    }
    None
}

/// `soc_lb` of an instance: the sum of BFS distances start -> goal (independent BFS).
pub fn soc_lb(instance: &Instance) -> u64 {
    let grid = instance.grid();
    instance.starts().iter().zip(instance.goals()).map(|(&s, &g)| bfs_distance(grid, s, g).unwrap_or(0)).sum()
}

/// Costs of `paths` (one per agent, dense cells, possibly of different lengths; an agent stays
/// on its last cell after its path ends).
///
/// Meaningful for valid solutions (see [`validate`]); for other paths the numbers follow the
/// same formulas (an agent that does not end on its goal counts as arriving at its path length).
/// `soc_lb` is computed with this module's own BFS. Empty paths count as cost 0.
pub fn costs(instance: &Instance, paths: &[Vec<Cell>]) -> Costs {
    let goals = instance.goals();
    let mut c = Costs { soc_lb: soc_lb(instance), ..Costs::default() };
    for (path, &goal) in paths.iter().zip(goals) {
        if path.is_empty() {
            continue;
        }
        let arrival = final_arrival(path, goal);
        c.soc += arrival as u64;
        c.makespan = c.makespan.max(arrival as u64);
        // After the final arrival every step stays on the goal and is free, so counting the
        // steps t -> t + 1 for t < arrival is the same as counting to the common makespan.
        c.sum_of_loss += (0..arrival).filter(|&t| !(at(path, t) == goal && at(path, t + 1) == goal)).count() as u64;
    }
    c
}

/// `soc_lb` from precomputed BFS tables (one per agent, towards its goal); used by the search.
pub fn soc_lb_from_tables(instance: &Instance, tables: &[DistTable]) -> u64 {
    instance.starts().iter().zip(tables).map(|(&s, t)| t.dist(s) as u64).sum()
}

/// One thing wrong with a solution. Cells are `(row, col)`; `t` is a time step (for moves and
/// swaps, the step from `t` to `t + 1`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Violation {
    /// The number of paths differs from the number of agents.
    WrongAgentCount {
        /// Agents in the instance.
        expected: usize,
        /// Paths given.
        got: usize,
    },
    /// An agent's path has no cells.
    EmptyPath {
        /// The agent.
        agent: usize,
    },
    /// A path does not begin on the agent's start.
    WrongStart {
        /// The agent.
        agent: usize,
        /// The start `(row, col)`.
        expected: (usize, usize),
        /// The path's first cell `(row, col)`.
        got: (usize, usize),
    },
    /// A path does not end on the agent's goal.
    WrongGoal {
        /// The agent.
        agent: usize,
        /// The goal `(row, col)`.
        expected: (usize, usize),
        /// The path's last cell `(row, col)`.
        got: (usize, usize),
    },
    /// A path visits a cell outside the map or a blocked cell.
    OffMapOrBlocked {
        /// The agent.
        agent: usize,
        /// The time step.
        t: usize,
        /// The cell `(row, col)` (a row `>= height` or a col `>= width` is off the map).
        cell: (usize, usize),
    },
    /// A step that is neither a wait nor a move to a 4-neighbour.
    IllegalMove {
        /// The agent.
        agent: usize,
        /// The step goes from time `t` to `t + 1`.
        t: usize,
        /// The cell `(row, col)` at `t`.
        from: (usize, usize),
        /// The cell `(row, col)` at `t + 1`.
        to: (usize, usize),
    },
    /// Two agents on one cell at one time (`a < b`).
    VertexConflict {
        /// The first agent.
        a: usize,
        /// The second agent.
        b: usize,
        /// The time step.
        t: usize,
        /// The shared cell `(row, col)`.
        cell: (usize, usize),
    },
    /// Two agents exchange their cells between `t` and `t + 1` (`a < b`).
    SwapConflict {
        /// The first agent.
        a: usize,
        /// The second agent.
        b: usize,
        /// The swap happens from `t` to `t + 1`.
        t: usize,
        /// Agent `a`'s cell `(row, col)` at `t` (agent `b`'s at `t + 1`).
        cell_a: (usize, usize),
        /// Agent `b`'s cell `(row, col)` at `t` (agent `a`'s at `t + 1`).
        cell_b: (usize, usize),
    },
}

/// Formats a `(row, col)` cell.
struct Rc((usize, usize));

impl fmt::Display for Rc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "(row {}, col {})", self.0 .0, self.0 .1)
    }
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Violation::WrongAgentCount { expected, got } => {
                write!(f, "the instance has {expected} agents but {got} paths were given")
            }
            Violation::EmptyPath { agent } => write!(f, "agent {agent}: the path is empty"),
            Violation::WrongStart { agent, expected, got } => {
                write!(f, "agent {agent}: the path starts at {} instead of its start {}", Rc(got), Rc(expected))
            }
            Violation::WrongGoal { agent, expected, got } => {
                write!(f, "agent {agent}: the path ends at {} instead of its goal {}", Rc(got), Rc(expected))
            }
            Violation::OffMapOrBlocked { agent, t, cell } => {
                write!(f, "agent {agent}: at t = {t} it is on {}, which is off the map or blocked", Rc(cell))
            }
            Violation::IllegalMove { agent, t, from, to } => write!(
                f,
                "agent {agent}: from t = {t} to t = {} it jumps from {} to {} (not a wait or a 4-neighbour step)",
                t + 1,
                Rc(from),
                Rc(to)
            ),
            Violation::VertexConflict { a, b, t, cell } => {
                write!(f, "vertex conflict: agents {a} and {b} are both on {} at t = {t}", Rc(cell))
            }
            Violation::SwapConflict { a, b, t, cell_a, cell_b } => write!(
                f,
                "swap conflict: agents {a} and {b} exchange {} and {} between t = {t} and t = {}",
                Rc(cell_a),
                Rc(cell_b),
                t + 1
            ),
        }
    }
}

/// The result of [`validate`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Report {
    /// Everything wrong with the solution, in the order found (per-agent checks first, then
    /// conflicts by time).
    pub violations: Vec<Violation>,
    /// The costs, only when there are no violations.
    pub costs: Option<Costs>,
}

impl Report {
    /// Whether the solution has no violations.
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.violations.is_empty() {
            return write!(f, "valid");
        }
        write!(f, "{} violation(s)", self.violations.len())?;
        for v in &self.violations {
            write!(f, "\n  {v}")?;
        }
        Ok(())
    }
}

/// Checks `paths` (one per agent, dense cells `row * width + col`, possibly of different
/// lengths; an agent stays on its last cell after its path ends) against `instance`.
///
/// Checks: one non-empty path per agent, each beginning on its start and ending on its goal,
/// only free on-map cells, only waits and 4-neighbour steps, no two agents on one cell at one
/// time, no two agents exchanging cells. Following (entering a cell another agent leaves at the
/// same step) is allowed. All violations are reported; the costs only when there are none.
pub fn validate(instance: &Instance, paths: &[Vec<Cell>]) -> Report {
    let grid = instance.grid();
    let (h, w) = (grid.height(), grid.width());
    let rc = |c: Cell| (c as usize / w, c as usize % w);
    let on_map_free = |c: Cell| (c as usize) < h * w && grid.free_mask()[c as usize];
    let n = instance.num_agents();
    let mut violations = Vec::new();
    if paths.len() != n {
        violations.push(Violation::WrongAgentCount { expected: n, got: paths.len() });
        return Report { violations, costs: None };
    }

    // Per-agent checks.
    for (agent, path) in paths.iter().enumerate() {
        let (Some(&first), Some(&last)) = (path.first(), path.last()) else {
            violations.push(Violation::EmptyPath { agent });
            continue;
        };
        let (start, goal) = (instance.starts()[agent], instance.goals()[agent]);
        if first != start {
            violations.push(Violation::WrongStart { agent, expected: rc(start), got: rc(first) });
        }
        if last != goal {
            violations.push(Violation::WrongGoal { agent, expected: rc(goal), got: rc(last) });
        }
        for (t, &c) in path.iter().enumerate() {
            if !on_map_free(c) {
                violations.push(Violation::OffMapOrBlocked { agent, t, cell: rc(c) });
            }
        }
        for (t, pair) in path.windows(2).enumerate() {
            let (from, to) = (pair[0], pair[1]);
            if !on_map_free(from) || !on_map_free(to) {
                continue; // already reported
            }
            let ((r0, c0), (r1, c1)) = (rc(from), rc(to));
            if r0.abs_diff(r1) + c0.abs_diff(c1) > 1 {
                violations.push(Violation::IllegalMove { agent, t, from: rc(from), to: rc(to) });
            }
        }
    }

    // Conflicts, over the time span of the longest path (empty paths take no part).
    let active: Vec<usize> = (0..n).filter(|&i| !paths[i].is_empty()).collect();
    let horizon = active.iter().map(|&i| paths[i].len()).max().unwrap_or(0);
    let mut cells: Vec<(Cell, usize)> = Vec::with_capacity(active.len());
    let mut edges: Vec<(Cell, Cell, usize)> = Vec::with_capacity(active.len());
    for t in 0..horizon {
        // Vertex conflicts at t: sort (cell, agent) and report every later agent on a cell
        // against the first one there.
        cells.clear();
        cells.extend(active.iter().map(|&i| (at(&paths[i], t), i)));
        cells.sort_unstable();
        let mut k = 0;
        while k < cells.len() {
            let mut j = k + 1;
            while j < cells.len() && cells[j].0 == cells[k].0 {
                violations.push(Violation::VertexConflict { a: cells[k].1, b: cells[j].1, t, cell: rc(cells[k].0) });
                j += 1;
            }
            k = j;
        }
        // Swap conflicts from t to t + 1: a moving agent whose reverse edge is used by another.
        if t + 1 < horizon {
            edges.clear();
            for &i in &active {
                let (from, to) = (at(&paths[i], t), at(&paths[i], t + 1));
                if from != to {
                    edges.push((from, to, i));
                }
            }
            edges.sort_unstable();
            for &(from, to, a) in &edges {
                let lo = edges.partition_point(|e| (e.0, e.1) < (to, from));
                for &(_, _, b) in edges[lo..].iter().take_while(|e| (e.0, e.1) == (to, from)) {
                    if a < b {
                        violations.push(Violation::SwapConflict { a, b, t, cell_a: rc(from), cell_b: rc(to) });
                    }
                }
            }
        }
    }

    let costs = violations.is_empty().then(|| costs(instance, paths));
    Report { violations, costs }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    /// Builds an instance from ascii rows and `(row, col)` starts/goals.
    fn inst(rows: &[&str], starts: &[(i64, i64)], goals: &[(i64, i64)]) -> Instance {
        let grid = Arc::new(Grid::from_ascii(rows).unwrap());
        Instance::new(grid, starts, goals).unwrap()
    }

    /// `(row, col)` path to dense cells on a grid of width `w`.
    fn p(w: usize, cells: &[(usize, usize)]) -> Vec<Cell> {
        cells.iter().map(|&(r, c)| (r * w + c) as Cell).collect()
    }

    #[test]
    fn single_agent_straight_line() {
        let i = inst(&["...."], &[(0, 0)], &[(0, 3)]);
        let paths = vec![p(4, &[(0, 0), (0, 1), (0, 2), (0, 3)])];
        let r = validate(&i, &paths);
        assert!(r.is_valid(), "{r}");
        assert_eq!(r.costs, Some(Costs { sum_of_loss: 3, soc: 3, makespan: 3, soc_lb: 3 }));
    }

    #[test]
    fn agent_on_goal_from_the_start_costs_nothing() {
        let i = inst(&["...", "..."], &[(0, 0), (1, 0)], &[(0, 0), (1, 2)]);
        // Agent 0 never leaves its goal; agent 1 waits once then walks two steps.
        let paths = vec![p(3, &[(0, 0)]), p(3, &[(1, 0), (1, 0), (1, 1), (1, 2)])];
        let r = validate(&i, &paths);
        assert!(r.is_valid(), "{r}");
        // SoC: 0 + 3 (the wait counts); sum of loss: 0 + 3; makespan 3; lb 0 + 2.
        assert_eq!(r.costs, Some(Costs { sum_of_loss: 3, soc: 3, makespan: 3, soc_lb: 2 }));
    }

    #[test]
    fn agent_waits_on_goal_leaves_and_comes_back() {
        // Corridor ". . ." row 0 and a spare cell below the middle.
        //   row 0: . . .
        //   row 1: @ . @
        // Agent 0: start (0,0), goal (0,1). Agent 1: start (0,2), goal (0,0).
        // Agent 0 reaches its goal at t=1, waits there at t=2, steps down to (1,1) at t=3 to let
        // agent 1 pass, and comes back at t=5.
        let i = inst(&["...", "@.@"], &[(0, 0), (0, 2)], &[(0, 1), (0, 0)]);
        let a0 = p(3, &[(0, 0), (0, 1), (0, 1), (1, 1), (1, 1), (0, 1)]);
        let a1 = p(3, &[(0, 2), (0, 2), (0, 2), (0, 2), (0, 1), (0, 0)]);
        let r = validate(&i, &[a0, a1]);
        assert!(r.is_valid(), "{r}");
        // Agent 0: final arrival t=5 -> SoC 5. Sum of loss: steps 0->1 (1), 1->2 on goal (0),
        // 2->3 (1), 3->4 (1), 4->5 (1) = 4.
        // Agent 1: final arrival t=5 -> SoC 5; every step costs 1 -> 5.
        // Makespan 5; soc_lb = 1 + 2.
        assert_eq!(r.costs, Some(Costs { sum_of_loss: 9, soc: 10, makespan: 5, soc_lb: 3 }));
    }

    #[test]
    fn short_paths_stay_on_their_last_cell() {
        // Agent 0 stops at t=1; agent 1 walks through... no: agent 1 arrives later elsewhere.
        let i = inst(&["....", "...."], &[(0, 0), (1, 0)], &[(0, 1), (1, 3)]);
        let paths = vec![p(4, &[(0, 0), (0, 1)]), p(4, &[(1, 0), (1, 1), (1, 2), (1, 3)])];
        let r = validate(&i, &paths);
        assert!(r.is_valid(), "{r}");
        assert_eq!(r.costs, Some(Costs { sum_of_loss: 4, soc: 4, makespan: 3, soc_lb: 4 }));
        // The same with agent 0 padded by waits on its goal gives the same costs.
        let padded = vec![p(4, &[(0, 0), (0, 1), (0, 1), (0, 1)]), paths[1].clone()];
        assert_eq!(costs(&i, &padded), r.costs.unwrap());
        // But a stopped agent is an obstacle: agent 1 through agent 0's last cell conflicts.
        let i2 = inst(&["...."], &[(0, 0), (0, 3)], &[(0, 1), (0, 0)]);
        let bad = vec![p(4, &[(0, 0), (0, 1)]), p(4, &[(0, 3), (0, 2), (0, 1), (0, 0)])];
        let r = validate(&i2, &bad);
        assert!(r.violations.contains(&Violation::VertexConflict { a: 0, b: 1, t: 2, cell: (0, 1) }), "{r}");
    }

    #[test]
    fn following_is_allowed() {
        let i = inst(&["...."], &[(0, 1), (0, 0)], &[(0, 3), (0, 2)]);
        let paths = vec![p(4, &[(0, 1), (0, 2), (0, 3)]), p(4, &[(0, 0), (0, 1), (0, 2)])];
        let r = validate(&i, &paths);
        assert!(r.is_valid(), "{r}");
        assert_eq!(r.costs, Some(Costs { sum_of_loss: 4, soc: 4, makespan: 2, soc_lb: 4 }));
    }

    #[test]
    fn wrong_agent_count() {
        let i = inst(&["..."], &[(0, 0)], &[(0, 2)]);
        let r = validate(&i, &[]);
        assert_eq!(r.violations, vec![Violation::WrongAgentCount { expected: 1, got: 0 }]);
        assert_eq!(r.costs, None);
        assert!(r.violations[0].to_string().contains("1 agents but 0 paths"));
    }

    #[test]
    fn empty_path() {
        let i = inst(&["..."], &[(0, 0)], &[(0, 2)]);
        let r = validate(&i, &[vec![]]);
        assert_eq!(r.violations, vec![Violation::EmptyPath { agent: 0 }]);
        assert_eq!(r.violations[0].to_string(), "agent 0: the path is empty");
    }

    #[test]
    fn wrong_start_and_goal() {
        let i = inst(&["...", "..."], &[(0, 0)], &[(0, 2)]);
        let r = validate(&i, &[p(3, &[(1, 0), (1, 1)])]);
        assert_eq!(
            r.violations,
            vec![
                Violation::WrongStart { agent: 0, expected: (0, 0), got: (1, 0) },
                Violation::WrongGoal { agent: 0, expected: (0, 2), got: (1, 1) },
            ]
        );
        assert_eq!(
            r.violations[0].to_string(),
            "agent 0: the path starts at (row 1, col 0) instead of its start (row 0, col 0)"
        );
        assert_eq!(
            r.violations[1].to_string(),
            "agent 0: the path ends at (row 1, col 1) instead of its goal (row 0, col 2)"
        );
        assert!(!r.is_valid());
        assert_eq!(r.costs, None);
    }

    #[test]
    fn off_map_or_blocked() {
        let i = inst(&[".@.", "..."], &[(0, 0)], &[(0, 2)]);
        // Through the blocked (0,1), and an index past the end of the map.
        let r = validate(&i, &[p(3, &[(0, 0), (0, 1), (0, 2)])]);
        assert_eq!(r.violations, vec![Violation::OffMapOrBlocked { agent: 0, t: 1, cell: (0, 1) }]);
        assert_eq!(
            r.violations[0].to_string(),
            "agent 0: at t = 1 it is on (row 0, col 1), which is off the map or blocked"
        );
        let r = validate(&i, &[vec![0, 6, 2]]);
        assert_eq!(r.violations, vec![Violation::OffMapOrBlocked { agent: 0, t: 1, cell: (2, 0) }]);
    }

    #[test]
    fn illegal_moves() {
        let i = inst(&["...", "..."], &[(0, 0)], &[(1, 1)]);
        // Diagonal.
        let r = validate(&i, &[p(3, &[(0, 0), (1, 1)])]);
        assert_eq!(r.violations, vec![Violation::IllegalMove { agent: 0, t: 0, from: (0, 0), to: (1, 1) }]);
        assert_eq!(
            r.violations[0].to_string(),
            "agent 0: from t = 0 to t = 1 it jumps from (row 0, col 0) to (row 1, col 1) (not a wait or a 4-neighbour step)"
        );
        // Index + 1 that wraps to the next row is not a neighbour: (0,2) -> (1,0).
        let i = inst(&["...", "..."], &[(0, 2)], &[(1, 0)]);
        let r = validate(&i, &[vec![2, 3]]);
        assert_eq!(r.violations, vec![Violation::IllegalMove { agent: 0, t: 0, from: (0, 2), to: (1, 0) }]);
    }

    #[test]
    fn vertex_conflict() {
        let i = inst(&["...", "..."], &[(0, 0), (0, 2)], &[(1, 1), (0, 1)]);
        let paths = vec![p(3, &[(0, 0), (0, 1), (1, 1)]), p(3, &[(0, 2), (0, 1)])];
        let r = validate(&i, &paths);
        assert_eq!(r.violations, vec![Violation::VertexConflict { a: 0, b: 1, t: 1, cell: (0, 1) }], "{r}");
        assert_eq!(r.violations[0].to_string(), "vertex conflict: agents 0 and 1 are both on (row 0, col 1) at t = 1");
    }

    #[test]
    fn swap_conflict() {
        let i = inst(&["..."], &[(0, 0), (0, 1)], &[(0, 1), (0, 0)]);
        let paths = vec![p(3, &[(0, 0), (0, 1)]), p(3, &[(0, 1), (0, 0)])];
        let r = validate(&i, &paths);
        assert_eq!(
            r.violations,
            vec![Violation::SwapConflict { a: 0, b: 1, t: 0, cell_a: (0, 0), cell_b: (0, 1) }],
            "{r}"
        );
        assert_eq!(
            r.violations[0].to_string(),
            "swap conflict: agents 0 and 1 exchange (row 0, col 0) and (row 0, col 1) between t = 0 and t = 1"
        );
        // Reported once even with the agent order reversed in the sort.
        let i = inst(&["..."], &[(0, 1), (0, 0)], &[(0, 0), (0, 1)]);
        let paths = vec![p(3, &[(0, 1), (0, 0)]), p(3, &[(0, 0), (0, 1)])];
        let r = validate(&i, &paths);
        assert_eq!(r.violations, vec![Violation::SwapConflict { a: 0, b: 1, t: 0, cell_a: (0, 1), cell_b: (0, 0) }]);
    }

    #[test]
    fn three_agents_on_one_cell() {
        let i = inst(&["...", "...", "..."], &[(0, 1), (1, 0), (1, 2)], &[(2, 1), (1, 1), (0, 0)]);
        let paths =
            vec![p(3, &[(0, 1), (1, 1), (2, 1)]), p(3, &[(1, 0), (1, 1)]), p(3, &[(1, 2), (1, 1), (0, 1), (0, 0)])];
        let r = validate(&i, &paths);
        assert_eq!(
            r.violations,
            vec![
                Violation::VertexConflict { a: 0, b: 1, t: 1, cell: (1, 1) },
                Violation::VertexConflict { a: 0, b: 2, t: 1, cell: (1, 1) },
            ],
            "{r}"
        );
    }

    #[test]
    fn report_display() {
        let i = inst(&["..."], &[(0, 0), (0, 1)], &[(0, 1), (0, 0)]);
        let r = validate(&i, &[p(3, &[(0, 0), (0, 1)]), p(3, &[(0, 1), (0, 0)])]);
        assert!(r.to_string().starts_with("1 violation(s)\n  swap conflict"));
        let ok = validate(&inst(&["..."], &[(0, 0)], &[(0, 0)]), &[vec![0]]);
        assert_eq!(ok.to_string(), "valid");
        assert_eq!(ok.costs, Some(Costs::default()));
    }

    #[test]
    fn soc_lb_matches_dist_tables() {
        let i = inst(&["..@..", ".@@..", "....."], &[(0, 0), (2, 4)], &[(0, 3), (0, 0)]);
        let tables = i.dist_tables();
        assert_eq!(soc_lb(&i), soc_lb_from_tables(&i, &tables));
        assert_eq!(soc_lb(&i), 7 + 6);
    }
}

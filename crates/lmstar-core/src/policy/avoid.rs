//! `avoid`: a collision-aware individual optimal policy.
//!
//! Every agent still takes a shortest move (so M*'s guarantees are untouched), but where it has
//! more than one it prefers a move that is unlikely to collide. Each agent has a move it
//! *follows* where nothing is in the way: the next cell of its [`super::paths`] (shortest paths
//! chosen once, before the search, to meet each other least; without them, as in the unit tests
//! below, `phi_i`'s move). The agents that need a move are taken in
//! order; for each candidate target `q` (its shortest moves, the followed one first, then action
//! order) the penalty is twice the one-step penalty plus the projected conflicts.
//!
//! The one-step penalty counts:
//!
//! - `q` already claimed by an agent decided earlier in this call (a certain vertex conflict): 8;
//! - `q` the followed next cell of an agent not decided yet: 3 per agent;
//! - `q` occupied now by an agent that is coupled (its move is unknown): 2; by an agent that
//!   stays there or would swap with this one: 8; by one that moves on: 1;
//! - `q` within one step of a coupled agent (its own cell included): 8. M* and ODM* try every
//!   action of a coupled agent, so the vertex conflict there is certain and would couple this
//!   agent at once. Not in the recursive variants: they move a coupled group along its
//!   sub-problem's policy, so there the conflict is only possible (measured in docs/results.md,
//!   "A coupled agent's reach").
//!
//! The projected conflicts look `H` steps ahead ([`super::PolicyOptions::avoid_horizon`],
//! default [`super::DEFAULT_AVOID_HORIZON`]; `H = 1` is the one-step penalty alone): every agent
//! of the (sub)planner is projected along the path it follows (staying on its goal once there),
//! and the candidate is charged the fewest conflicts — another agent's projected cell at the same
//! step, or a swap with one — at steps `2..=H` over the agent's own shortest paths that start
//! with `q` (a small dynamic programme over the shortest-path DAG). Step 1 is the one-step
//! penalty's.
//!
//! The smallest penalty wins, ties to the followed move, so with no other agent in the way
//! `avoid` is exactly the policy it follows. The answer depends only on the configuration, the
//! chosen paths and which agents need a move, so the search stays deterministic. Measured against
//! the one-step penalty alone (docs/results.md, "The look-ahead of `avoid`"); following `phi_i`
//! instead of the chosen paths lost (docs/experiments/follows).

use super::paths::Paths;
use super::{is_shortest, mark_coupled_reach, StampMap, UNSET};
use crate::dist::DistTable;
use crate::grid::{Cell, Grid, NO_CELL};

/// The next cell global agent `i` follows from `c`: its chosen path's, or `phi`'s.
#[inline]
fn follow(tables: &[DistTable], paths: Option<&Paths>, i: usize, c: Cell) -> Cell {
    match paths {
        Some(p) => p.next(tables, i, c),
        None => tables[i].phi(c),
    }
}

const CLAIMED: u32 = 8;
const INTENDED: u32 = 3;
const COUPLED_HERE: u32 = 2;
const BLOCKING: u32 = 8;
const LEAVING: u32 = 1;
/// A cell a coupled agent can reach in one step (stay included): the joint expansion tries that
/// move, so the conflict is certain and couples this agent at once.
const REACHABLE: u32 = 8;
/// Weight of the one-step penalty against one projected conflict.
const ONE_STEP_WEIGHT: u32 = 2;
/// Steps the projected conflicts look ahead by default (1: the one-step penalty only).
pub(crate) const HORIZON: usize = 5;

/// Scratch state of the `avoid` policy (sized to the grid once per search).
pub(crate) struct Avoid {
    /// Steps projected (1: the one-step penalty only).
    horizon: usize,
    /// Whether `future`, `who` and `traj` hold this call's projection.
    projected: bool,
    /// `(t - 1) * cells + cell` -> number of local agents projected there at step `t`.
    future: StampMap,
    /// `(t - 1) * cells + cell` -> one local agent projected there at step `t`.
    who: StampMap,
    /// Per local agent, its projected path (the one it follows), steps `1..=horizon`.
    traj: Vec<Cell>,
    /// Cell -> the fewest projected conflicts after it (memo of one agent's programme).
    memo: StampMap,
    /// Current cell -> local agent.
    occ: StampMap,
    /// Target cell -> local agent that has been decided and moves there.
    claim: StampMap,
    /// Target cell -> number of undecided agents whose followed next cell it is.
    intent: StampMap,
    /// Whether cells a coupled agent reaches in one step are penalised (M*, ODM*: see the module
    /// documentation).
    pub(crate) coupled_reach: bool,
    /// Cell -> a coupled agent can reach it in one step (stay included).
    reach: StampMap,
    /// Per local agent: its decided move, its `phi` move while undecided, `NO_CELL` if coupled.
    plan: Vec<Cell>,
    /// The shortest moves of the agent being decided.
    candidates: Vec<Cell>,
    /// The chosen paths the agents follow where nothing is in the way (`None`: `phi`).
    pub(crate) paths: Option<Paths>,
}

impl Avoid {
    pub(crate) fn new(cells: usize) -> Avoid {
        Avoid::with_horizon(cells, HORIZON)
    }

    /// `avoid` looking `horizon >= 1` steps ahead.
    pub(crate) fn with_horizon(cells: usize, horizon: usize) -> Avoid {
        let horizon = horizon.max(1);
        let projected_cells = if horizon > 1 { cells * horizon } else { 0 };
        Avoid {
            horizon,
            projected: false,
            future: StampMap::new(projected_cells),
            who: StampMap::new(projected_cells),
            traj: Vec::new(),
            memo: StampMap::new(cells),
            occ: StampMap::new(cells),
            claim: StampMap::new(cells),
            intent: StampMap::new(cells),
            coupled_reach: true,
            reach: StampMap::new(cells),
            plan: Vec::new(),
            candidates: Vec::new(),
            paths: None,
        }
    }

    /// The number of cells this scratch state is sized for.
    pub(crate) fn cells(&self) -> usize {
        self.occ.len()
    }

    /// The `avoid` moves of local agents `need` (see the module documentation), following
    /// [`Avoid::paths`] where set, `phi` otherwise.
    pub(crate) fn moves(
        &mut self,
        grid: &Grid,
        tables: &[DistTable],
        agents: &[u32],
        cfg: &[Cell],
        need: &[u32],
        out: &mut [Cell],
    ) {
        // Out of `self` for the call, so that the scratch state can be borrowed beside it.
        let paths = self.paths.take();
        let base = paths.as_ref();
        self.occ.clear();
        self.claim.clear();
        self.intent.clear();
        self.reach.clear();
        self.plan.clear();
        self.plan.resize(cfg.len(), NO_CELL);
        self.projected = false;
        for (j, &c) in cfg.iter().enumerate() {
            self.occ.set(c, j as u32);
        }
        for &j in need {
            let p = follow(tables, base, agents[j as usize] as usize, cfg[j as usize]);
            self.plan[j as usize] = p;
            let n = self.intent.get(p);
            self.intent.set(p, if n == UNSET { 1 } else { n + 1 });
        }
        if self.coupled_reach {
            mark_coupled_reach(grid, cfg, &self.plan, &mut self.reach);
        }
        for (o, &j) in out.iter_mut().zip(need) {
            let j = j as usize;
            let from = cfg[j];
            let table = &tables[agents[j] as usize];
            let mine = self.plan[j];
            // This agent is decided now: its own intent no longer counts.
            let n = self.intent.get(mine);
            self.intent.set(mine, n - 1);
            self.candidates.clear();
            if table.dist(from) > 0 {
                self.candidates.extend(
                    grid.moves(from)[1..].iter().copied().filter(|&q| q != NO_CELL && is_shortest(table, from, q)),
                );
                // Ties go to the move it follows.
                if let Some(k) = self.candidates.iter().position(|&q| q == mine) {
                    self.candidates[..=k].rotate_right(1);
                }
            }
            let mut chosen = mine;
            if self.candidates.len() > 1 {
                let ahead = self.horizon > 1;
                if ahead && !self.projected {
                    self.project(tables, agents, cfg, base);
                }
                self.memo.clear();
                let mut best = u32::MAX;
                for i in 0..self.candidates.len() {
                    let q = self.candidates[i];
                    let mut pen = self.penalty(from, q);
                    if ahead {
                        pen = pen * ONE_STEP_WEIGHT + self.fewest_conflicts(grid, table, j, table.dist(from), q);
                    }
                    if pen < best {
                        (chosen, best) = (q, pen);
                    }
                }
            }
            self.plan[j] = chosen;
            self.claim.set(chosen, j as u32);
            *o = chosen;
        }
        self.paths = paths;
    }

    /// Projects every local agent's path (the one it follows) `horizon` steps ahead into `traj`,
    /// `future` and `who`.
    fn project(&mut self, tables: &[DistTable], agents: &[u32], cfg: &[Cell], base: Option<&Paths>) {
        let cells = self.cells();
        self.future.clear();
        self.who.clear();
        self.traj.clear();
        for (j, &c) in cfg.iter().enumerate() {
            let mut p = c;
            for t in 1..=self.horizon {
                p = follow(tables, base, agents[j] as usize, p);
                self.traj.push(p);
                let key = ((t - 1) * cells) as Cell + p;
                let n = self.future.get(key);
                self.future.set(key, if n == UNSET { 1 } else { n + 1 });
                self.who.set(key, j as u32);
            }
        }
        self.projected = true;
    }

    /// The number of other agents projected at `v` at step `t` (local agent `j` excluded).
    #[inline]
    fn conflicts(&self, j: usize, v: Cell, t: usize) -> u32 {
        let n = self.future.get(((t - 1) * self.cells()) as Cell + v);
        if n == UNSET {
            0
        } else {
            n - u32::from(self.traj[j * self.horizon + t - 1] == v)
        }
    }

    /// Whether another agent projected at `v` at step `t - 1 >= 1` is projected at `u` at step
    /// `t` (a swap with local agent `j` moving `u -> v`).
    #[inline]
    fn swaps_with(&self, j: usize, u: Cell, v: Cell, t: usize) -> bool {
        let k = self.who.get(((t - 2) * self.cells()) as Cell + v);
        k != UNSET && k as usize != j && self.traj[k as usize * self.horizon + t - 1] == u
    }

    /// The fewest projected conflicts at steps `2..=horizon` of local agent `j` (at distance
    /// `d0` from its goal now) over its shortest paths through `v`, from `v` on (`memo` holds
    /// this agent's values).
    fn fewest_conflicts(&mut self, grid: &Grid, table: &DistTable, j: usize, d0: u32, v: Cell) -> u32 {
        let t = (d0 - table.dist(v)) as usize;
        if table.dist(v) == 0 {
            // On the goal: it stays.
            return (t.max(2)..=self.horizon).map(|s| self.conflicts(j, v, s)).sum();
        }
        let here = if t >= 2 { self.conflicts(j, v, t) } else { 0 };
        if t == self.horizon {
            return here;
        }
        let memo = self.memo.get(v);
        if memo != UNSET {
            return here + memo;
        }
        let mut best = u32::MAX;
        for &n in &grid.moves(v)[1..] {
            if n != NO_CELL && is_shortest(table, v, n) {
                let swap = self.swaps_with(j, v, n, t + 1);
                best = best.min(self.fewest_conflicts(grid, table, j, d0, n) + u32::from(swap));
            }
        }
        self.memo.set(v, best);
        here + best
    }

    /// The penalty of moving from `from` to `q` (see the module documentation).
    #[inline]
    fn penalty(&self, from: Cell, q: Cell) -> u32 {
        let mut pen = 0;
        if self.reach.get(q) != UNSET {
            pen += REACHABLE;
        }
        if self.claim.get(q) != UNSET {
            pen += CLAIMED;
        }
        let intended = self.intent.get(q);
        if intended != UNSET {
            pen += INTENDED * intended;
        }
        let b = self.occ.get(q);
        if b != UNSET {
            let next = self.plan[b as usize];
            pen += if next == NO_CELL {
                COUPLED_HERE
            } else if next == q || next == from {
                BLOCKING
            } else {
                LEAVING
            };
        }
        pen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 x 5 map with a wall in the middle row's centre: two shortest paths from the top-left
    /// corner to the bottom-right one, over the top row or down the left column and along the
    /// bottom row.
    fn ring() -> Grid {
        let free = (0..15).map(|c| !matches!(c, 6..=8)).collect();
        Grid::new(3, 5, free).unwrap()
    }

    /// Agent 0 from (0, 0) to (2, 4), agent 1 from (2, 3) to `goal1`: agent 0's move.
    fn first_move(horizon: usize, goal1: Cell) -> Cell {
        let grid = ring();
        let tables = [DistTable::new(&grid, 14), DistTable::new(&grid, goal1)];
        let mut avoid = Avoid::with_horizon(grid.num_cells(), horizon);
        let mut out = [NO_CELL; 2];
        avoid.moves(&grid, &tables, &[0, 1], &[0, 13], &[0, 1], &mut out);
        out[0]
    }

    #[test]
    fn the_look_ahead_leaves_a_path_another_agent_will_block() {
        // Agent 1 reaches its goal (2, 1) at step 2 and stays: down the left column agent 0
        // would meet it there at step 3. Neither first move conflicts at step 1.
        assert_eq!(first_move(1, 11), 5, "one step only: phi's move (down)");
        assert_eq!(first_move(HORIZON, 11), 1, "looking ahead: along the top row");
    }

    #[test]
    fn where_nothing_is_in_the_way_it_follows_the_chosen_paths() {
        // As in the look-ahead test: agent 1 parks on (2, 1) at step 2, where agent 0's `phi`
        // path down the left column meets it at step 3. `paths` sends agent 0 along the top row
        // instead. One step ahead nothing is in the way of either first move, so `avoid`
        // without its look-ahead takes the move it follows.
        let grid = ring();
        let tables = [DistTable::new(&grid, 14), DistTable::new(&grid, 11)];
        let planned = Paths::plan(&grid, &tables, &[0, 13]);
        assert_eq!(planned.next(&tables, 0, 0), 1, "paths: along the top row");
        // (`planned` moves into the second `Avoid` below.)
        let mut out = [NO_CELL; 2];
        Avoid::with_horizon(grid.num_cells(), 1).moves(&grid, &tables, &[0, 1], &[0, 13], &[0, 1], &mut out);
        assert_eq!(out, [5, 12], "following phi: down");
        let mut following = Avoid::with_horizon(grid.num_cells(), 1);
        following.paths = Some(planned);
        following.moves(&grid, &tables, &[0, 1], &[0, 13], &[0, 1], &mut out);
        assert_eq!(out, [1, 12], "following paths: along the top row");
    }

    #[test]
    fn the_look_ahead_counts_swaps() {
        // Agent 1 heads for (2, 0): it would swap with agent 0 between (2, 0) and (2, 1) at
        // step 3 (no vertex conflict on the way).
        assert_eq!(first_move(1, 10), 5);
        assert_eq!(first_move(HORIZON, 10), 1);
    }

    #[test]
    fn it_keeps_out_of_a_coupled_agents_reach() {
        // Agent 1 sits on its goal (2, 0), next to agent 0's `phi` move down to (1, 0). Uncoupled,
        // it stays, and one step ahead nothing is in the way: `phi`'s move. Coupled, the joint
        // expansion also moves it up into (1, 0): that conflict is certain, so along the top row.
        let grid = ring();
        let tables = [DistTable::new(&grid, 14), DistTable::new(&grid, 10)];
        let mut out = [NO_CELL; 2];
        Avoid::with_horizon(grid.num_cells(), 1).moves(&grid, &tables, &[0, 1], &[0, 10], &[0, 1], &mut out);
        assert_eq!(out, [5, 10], "both uncoupled");
        let mut out = [NO_CELL];
        Avoid::with_horizon(grid.num_cells(), 1).moves(&grid, &tables, &[0, 1], &[0, 10], &[0], &mut out);
        assert_eq!(out, [1], "agent 1 coupled");
    }

    #[test]
    fn alone_it_is_phi() {
        let grid = ring();
        let tables = [DistTable::new(&grid, 14)];
        for from in (0..15).filter(|&c| grid.is_free(c)) {
            let mut out = [NO_CELL];
            Avoid::new(grid.num_cells()).moves(&grid, &tables, &[0], &[from], &[0], &mut out);
            assert_eq!(out[0], tables[0].phi(from), "from {from}");
        }
    }
}

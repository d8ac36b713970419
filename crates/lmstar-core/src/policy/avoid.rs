//! `avoid`: a collision-aware individual optimal policy.
//!
//! Every agent still takes a shortest move (so M*'s guarantees are untouched), but where it has
//! more than one it prefers a move that is unlikely to collide. The agents that need a move are
//! taken in order; for each candidate target `q` (its shortest moves, in action order) the
//! penalty counts:
//!
//! - `q` already claimed by an agent decided earlier in this call (a certain vertex conflict): 8;
//! - `q` the `phi`-next cell of an agent not decided yet: 3 per agent;
//! - `q` occupied now by an agent that is coupled (its move is unknown): 2; by an agent that
//!   stays there or would swap with this one: 8; by one that moves on: 1.
//!
//! The smallest penalty wins, ties to the first move in action order, so with no other agent
//! around `avoid` is exactly `phi_i`. The answer depends only on the configuration and on which
//! agents need a move, so the search stays deterministic.

use super::{is_shortest, StampMap, UNSET};
use crate::dist::DistTable;
use crate::grid::{Cell, Grid, NO_CELL};

const CLAIMED: u32 = 8;
const INTENDED: u32 = 3;
const COUPLED_HERE: u32 = 2;
const BLOCKING: u32 = 8;
const LEAVING: u32 = 1;

/// Scratch state of the `avoid` policy (sized to the grid once per search).
pub(crate) struct Avoid {
    /// Current cell -> local agent.
    occ: StampMap,
    /// Target cell -> local agent that has been decided and moves there.
    claim: StampMap,
    /// Target cell -> number of undecided agents whose `phi`-next it is.
    intent: StampMap,
    /// Per local agent: its decided move, its `phi` move while undecided, `NO_CELL` if coupled.
    plan: Vec<Cell>,
}

impl Avoid {
    pub(crate) fn new(cells: usize) -> Avoid {
        Avoid { occ: StampMap::new(cells), claim: StampMap::new(cells), intent: StampMap::new(cells), plan: Vec::new() }
    }

    /// The number of cells this scratch state is sized for.
    pub(crate) fn cells(&self) -> usize {
        self.occ.len()
    }

    /// The `avoid` moves of local agents `need` (see the module documentation).
    pub(crate) fn moves(
        &mut self,
        grid: &Grid,
        tables: &[DistTable],
        agents: &[u32],
        cfg: &[Cell],
        need: &[u32],
        out: &mut [Cell],
    ) {
        self.occ.clear();
        self.claim.clear();
        self.intent.clear();
        self.plan.clear();
        self.plan.resize(cfg.len(), NO_CELL);
        for (j, &c) in cfg.iter().enumerate() {
            self.occ.set(c, j as u32);
        }
        for &j in need {
            let p = tables[agents[j as usize] as usize].phi(cfg[j as usize]);
            self.plan[j as usize] = p;
            let n = self.intent.get(p);
            self.intent.set(p, if n == UNSET { 1 } else { n + 1 });
        }
        for (o, &j) in out.iter_mut().zip(need) {
            let j = j as usize;
            let from = cfg[j];
            let table = &tables[agents[j] as usize];
            let mine = self.plan[j];
            // This agent is decided now: its own intent no longer counts.
            let n = self.intent.get(mine);
            self.intent.set(mine, n - 1);
            let mut best = (mine, u32::MAX);
            if table.dist(from) > 0 {
                for &q in &grid.moves(from)[1..] {
                    if q == NO_CELL || !is_shortest(table, from, q) {
                        continue;
                    }
                    let pen = self.penalty(from, q);
                    if pen < best.1 {
                        best = (q, pen);
                    }
                }
            }
            let chosen = best.0;
            self.plan[j] = chosen;
            self.claim.set(chosen, j as u32);
            *o = chosen;
        }
    }

    /// The penalty of moving from `from` to `q` (see the module documentation).
    #[inline]
    fn penalty(&self, from: Cell, q: Cell) -> u32 {
        let mut pen = 0;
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

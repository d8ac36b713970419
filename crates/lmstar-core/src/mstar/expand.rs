//! Node expansion: the successors of a standard node (individual-policy moves for the
//! uncoupled agents, sub-planner moves for the coupled groups of the recursive variants, every
//! action of the remaining coupled agents) and of an operator-decomposition intermediate node.
//!
//! An expansion works in the planner's [`Scratch`] buffers, which it takes out of the planner
//! for the duration of the call; nested expansions (sub-planner queries started while placing a
//! group) use their own planner's buffers, so nothing is allocated per expansion once the
//! buffers have grown to the planner's width.

use super::cset::{CsetId, EMPTY};
use super::search::{step_cost, Ctx, Planner, SResult};
use super::store::{ACTION_SHIFT, CELL_MASK, INTERMEDIATE, MOVED, NONE};
use crate::grid::{Action, Cell, NO_CELL};

/// Reusable buffers of one planner's expansions (cleared and refilled by every expansion).
#[derive(Default)]
pub(super) struct Scratch {
    /// The (encoded) configuration being expanded.
    cfg: Vec<Cell>,
    /// The local ids of the uncoupled agents.
    free: Vec<u32>,
    /// Their individual-policy moves, parallel to `free`.
    free_next: Vec<Cell>,
    /// The next cell of every local agent; [`NO_CELL`] while not assigned.
    next: Vec<Cell>,
    /// The local ids of the agents whose every action is tried.
    coupled: Vec<u32>,
    /// OD: the encoded successor being built.
    child: Vec<Cell>,
    /// OD: the cells the agents of an intermediate node occupied before the step.
    old: Vec<Cell>,
    /// Recursive variants: the local ids of one collision-set group ...
    group: Vec<u32>,
    /// ... their global ids ...
    global: Vec<u32>,
    /// ... their current cells ...
    sub_cfg: Vec<Cell>,
    /// ... and their next cells along the group's sub-problem's optimal policy.
    step: Vec<Cell>,
}

impl Ctx<'_, '_> {
    /// Expands node `v` of planner `p`; with `base_only` the uncoupled agents take the base
    /// policy's moves without asking the external policy (the completeness fallback).
    pub(super) fn expand(&mut self, p: &mut Planner, v: u32, base_only: bool) -> SResult<()> {
        let mut s = p.scratch.take().unwrap_or_default();
        s.cfg.clear();
        s.cfg.extend_from_slice(p.store.config(v));
        let r = if p.store.nodes[v].has(INTERMEDIATE) {
            self.expand_od_step(p, v, &mut s)
        } else {
            self.expand_standard(p, v, &mut s, base_only)
        };
        p.scratch = Some(s);
        r
    }

    /// Expands the standard node `v` (its configuration in `s.cfg`). Where the policy's moves
    /// leave a shortest path, the node is also queued for (or, when the expansion created no open
    /// entry, given at once) an expansion with the base policy.
    fn expand_standard(&mut self, p: &mut Planner, v: u32, s: &mut Scratch, mut base_only: bool) -> SResult<()> {
        loop {
            let seq_before = p.seq;
            let Some(departs) = self.standard_successors(p, v, s, base_only)? else {
                return Ok(()); // a dead end
            };
            if !departs {
                return Ok(());
            }
            // Completeness fallback: where the policy's moves led nowhere new (a cycle, a known
            // node, a dead end), expand at once with the base policy; otherwise keep that
            // expansion in the fallback heap (see `search`), so that running out of nodes never
            // claims infeasibility that M* would not.
            if p.seq == seq_before {
                self.count_expansion()?;
                base_only = true;
                continue;
            }
            self.push_fallback(p, v);
            return Ok(());
        }
    }

    /// Generates the successors of the standard node `v` and back-propagates the conflicts they
    /// reveal. Returns `None` when a coupled group cannot reach its goals (a dead end: nothing is
    /// generated), otherwise whether some policy move leaves every shortest path.
    fn standard_successors(
        &mut self,
        p: &mut Planner,
        v: u32,
        s: &mut Scratch,
        base_only: bool,
    ) -> SResult<Option<bool>> {
        let cs = p.store.nodes[v].cset;
        let full = p.csets.max_group(cs) as usize == p.n();
        let departs = self.free_moves(p, cs, s, base_only)?;
        if self.recursive && !full && cs != EMPTY && !self.group_moves(p, cs, s)? {
            return Ok(None);
        }
        let mut pending = cs;
        if !self.place_fixed(p, cs, &mut pending, &s.cfg, &s.next) {
            self.coupled_successors(p, v, cs, &mut pending, s)?;
        }
        if pending != cs {
            self.backprop(p, v, pending)?;
        }
        Ok(Some(departs))
    }

    /// Fills `s.next` with the individual-policy moves of the agents outside the collision set
    /// `cs` ([`NO_CELL`] for the others); returns whether some move leaves every shortest path.
    fn free_moves(&mut self, p: &Planner, cs: CsetId, s: &mut Scratch, base_only: bool) -> SResult<bool> {
        let n = p.n();
        s.free.clear();
        s.free.extend((0..n as u32).filter(|&j| !p.csets.contains(cs, j as usize)));
        let departs = self.policy_moves(p, &s.cfg, &s.free, &mut s.free_next, base_only)?;
        s.next.clear();
        s.next.resize(n, NO_CELL);
        for (&j, &c) in s.free.iter().zip(&s.free_next) {
            s.next[j as usize] = c;
        }
        Ok(departs)
    }

    /// Recursive variants: every group of `cs` follows its sub-problem's optimal joint policy
    /// (moves written into `s.next`); `false` if some group alone cannot reach its goals.
    fn group_moves(&mut self, p: &Planner, cs: CsetId, s: &mut Scratch) -> SResult<bool> {
        let n = p.n();
        for g in p.csets.groups(cs).chunks_exact(p.csets.words()) {
            s.group.clear();
            s.group.extend((0..n as u32).filter(|&j| g[j as usize / 64] >> (j % 64) & 1 == 1));
            s.global.clear();
            s.global.extend(s.group.iter().map(|&j| p.agents[j as usize]));
            s.sub_cfg.clear();
            s.sub_cfg.extend(s.group.iter().map(|&j| s.cfg[j as usize]));
            if !self.sub_policy(&s.global, &s.sub_cfg, &mut s.step)? {
                return Ok(false);
            }
            for (&j, &c) in s.group.iter().zip(&s.step) {
                s.next[j as usize] = c;
            }
        }
        Ok(true)
    }

    /// Places the agents whose move is already fixed in `next` (uncoupled agents, groups),
    /// checking every pair and recording each conflict; returns whether there was one (then the
    /// node has no successor in this expansion). Leaves `occ_old` holding `cfg` and `occ_new`
    /// the placed moves.
    fn place_fixed(&mut self, p: &mut Planner, cs: CsetId, pending: &mut CsetId, cfg: &[Cell], next: &[Cell]) -> bool {
        self.occ_old.clear();
        self.occ_new.clear();
        for (j, &c) in cfg.iter().enumerate() {
            self.occ_old.set(c, j as u32);
        }
        let mut clash = false;
        for (j, &q) in next.iter().enumerate() {
            if q == NO_CELL {
                continue;
            }
            if let Some((b, cells)) = self.conflict(cfg, next, j, q) {
                self.record(p, cs, pending, b, j, &cells);
                clash = true;
            } else {
                self.occ_new.set(q, j as u32);
            }
        }
        clash
    }

    /// The successors once the fixed moves are placed: the one joint move if every agent has
    /// its move, otherwise every action of the agents still unassigned (OD: of the first one).
    fn coupled_successors(
        &mut self,
        p: &mut Planner,
        v: u32,
        cs: CsetId,
        pending: &mut CsetId,
        s: &mut Scratch,
    ) -> SResult<()> {
        let n = p.n();
        s.coupled.clear();
        s.coupled.extend((0..n as u32).filter(|&j| s.next[j as usize] == NO_CELL));
        if s.coupled.is_empty() {
            let cost: u32 = (0..n).map(|j| step_cost(s.cfg[j], s.next[j], p.goal[j])).sum();
            self.add_successor(p, v, &s.next, cost, false, cs, pending)
        } else if self.od {
            self.od_first_step(p, v, s, cs, pending)
        } else {
            let base: u32 =
                (0..n).filter(|&j| s.next[j] != NO_CELL).map(|j| step_cost(s.cfg[j], s.next[j], p.goal[j])).sum();
            self.enumerate(p, v, &s.cfg, &mut s.next, &s.coupled, 0, base, cs, pending)
        }
    }

    /// A conflict of local agent `a` moving to `q` with an agent already assigned in `next`:
    /// `(other agent, cells)`.
    #[inline]
    fn conflict(&self, old: &[Cell], next: &[Cell], a: usize, q: Cell) -> Option<(usize, [Cell; 1])> {
        let b = self.occ_new.get(q);
        if b != NONE {
            return Some((b as usize, [q]));
        }
        let p = old[a];
        if p != q {
            let b = self.occ_old.get(q);
            if b != NONE && b as usize != a && next[b as usize] == p {
                return Some((b as usize, [q]));
            }
        }
        None
    }

    /// M*: every combination of actions of the coupled agents (depth first, pruning conflicts).
    #[allow(clippy::too_many_arguments)]
    fn enumerate(
        &mut self,
        p: &mut Planner,
        v: u32,
        cfg: &[Cell],
        next: &mut [Cell],
        coupled: &[u32],
        k: usize,
        cost: u32,
        cs: CsetId,
        pending: &mut CsetId,
    ) -> SResult<()> {
        if k == coupled.len() {
            return self.add_successor(p, v, next, cost, false, cs, pending);
        }
        let a = coupled[k] as usize;
        let moves = *self.grid.moves(cfg[a]);
        for q in moves {
            if q == NO_CELL {
                continue;
            }
            // Large joint expansions may prune for a long time without creating a node.
            self.tick()?;
            if let Some((b, cells)) = self.conflict(cfg, next, a, q) {
                self.record(p, cs, pending, b, a, &cells);
                continue;
            }
            next[a] = q;
            self.occ_new.set(q, a as u32);
            let c = cost + step_cost(cfg[a], q, p.goal[a]);
            let r = self.enumerate(p, v, cfg, next, coupled, k + 1, c, cs, pending);
            self.occ_new.unset(q);
            next[a] = NO_CELL;
            r?;
        }
        Ok(())
    }

    /// OD, from a standard node: the uncoupled agents take their policy moves and the first
    /// coupled agent takes each of its actions.
    fn od_first_step(
        &mut self,
        p: &mut Planner,
        v: u32,
        s: &mut Scratch,
        cs: CsetId,
        pending: &mut CsetId,
    ) -> SResult<()> {
        let n = p.n();
        let Scratch { cfg, next, coupled, child: enc, .. } = s;
        enc.clear();
        let mut base = 0u32;
        for j in 0..n {
            if next[j] == NO_CELL {
                enc.push(cfg[j]);
            } else {
                let act = self.grid.action_between(cfg[j], next[j]).map_or(0, |a| a as u32);
                enc.push(MOVED | act << ACTION_SHIFT | next[j]);
                base += step_cost(cfg[j], next[j], p.goal[j]);
            }
        }
        let a = coupled[0] as usize;
        let last = coupled.len() == 1;
        let moves = *self.grid.moves(cfg[a]);
        for (act, q) in moves.into_iter().enumerate() {
            if q == NO_CELL {
                continue;
            }
            if let Some((b, cells)) = self.conflict(cfg, next, a, q) {
                self.record(p, cs, pending, b, a, &cells);
                continue;
            }
            let cost = base + step_cost(cfg[a], q, p.goal[a]);
            if last {
                next[a] = q;
                self.add_successor(p, v, next, cost, false, cs, pending)?;
                next[a] = NO_CELL;
            } else {
                enc[a] = MOVED | (act as u32) << ACTION_SHIFT | q;
                self.add_successor(p, v, enc, cost, true, cs, pending)?;
                enc[a] = cfg[a];
            }
        }
        Ok(())
    }

    /// OD, from an intermediate node (its encoded configuration in `s.cfg`): the
    /// lowest-numbered agent that has not moved yet takes each of its actions.
    fn expand_od_step(&mut self, p: &mut Planner, v: u32, s: &mut Scratch) -> SResult<()> {
        let n = p.n();
        let cs = p.store.nodes[v].cset;
        let mut pending = cs;
        let Scratch { cfg: enc, next, old, child, .. } = s;
        // Decode: old and new cells of the agents that moved; unmoved agents are NO_CELL in `next`.
        old.clear();
        old.resize(n, 0);
        next.clear();
        next.resize(n, NO_CELL);
        self.occ_old.clear();
        self.occ_new.clear();
        let mut a = usize::MAX;
        let mut remaining = 0;
        for j in 0..n {
            let e = enc[j];
            if e & MOVED != 0 {
                let now = e & CELL_MASK;
                let act = (e & !MOVED) >> ACTION_SHIFT;
                next[j] = now;
                old[j] = self.grid.origin(now, Action::ALL[act as usize]);
                self.occ_old.set(old[j], j as u32);
                self.occ_new.set(now, j as u32);
            } else {
                old[j] = e;
                if a == usize::MAX {
                    a = j;
                }
                remaining += 1;
            }
        }
        debug_assert!(a != usize::MAX);
        let last = remaining == 1;
        let moves = *self.grid.moves(old[a]);
        child.clear();
        child.extend_from_slice(enc);
        for (act, q) in moves.into_iter().enumerate() {
            if q == NO_CELL {
                continue;
            }
            // The conflict test reads `occ_old` for moved agents only: unmoved ones are not in it.
            if let Some((b, cells)) = self.conflict(old, next, a, q) {
                self.record(p, cs, &mut pending, b, a, &cells);
                continue;
            }
            let cost = step_cost(old[a], q, p.goal[a]);
            if last {
                for j in 0..n {
                    child[j] = if j == a { q } else { enc[j] & CELL_MASK };
                }
                self.add_successor(p, v, child, cost, false, cs, &mut pending)?;
            } else {
                child.copy_from_slice(enc);
                child[a] = MOVED | (act as u32) << ACTION_SHIFT | q;
                self.add_successor(p, v, child, cost, true, cs, &mut pending)?;
            }
        }
        if pending != cs {
            self.backprop(p, v, pending)?;
        }
        Ok(())
    }
}

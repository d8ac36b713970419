//! The search engine shared by M*, rM*, ODM* and ODrM*.
//!
//! A [`Planner`] plans for one set of agents (the whole instance at the top level, a
//! collision-set group in a sub-planner). Its nodes are joint configurations of its agents; each
//! carries a collision set and a back-propagation set. Expanding a node moves the uncoupled agents
//! along their individual policy and the coupled ones:
//! - flat variants (M*, ODM*), or a recursive planner whose collision set holds all its agents:
//!   every action of every coupled agent (M*: all combinations at once; OD: one agent per
//!   intermediate node);
//! - recursive variants otherwise: each group moves along the optimal joint policy of its own
//!   sub-problem, computed by the sub-planner keyed by the group's global agent ids.
//!
//! A conflicting transition creates no node; its agents are merged into the collision set of
//! the node being expanded, which is re-opened and back-propagates the larger set.
//!
//! The open list is a binary heap with lazy deletion: an entry is live only if its node is
//! marked open in the current query and the entry's `f` equals the node's current `f`. Ties on
//! `f` go to the smaller `h`, then to the earlier insertion, so runs are deterministic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};
use std::time::Instant;

use rustc_hash::FxHashMap;

use super::cset::{CsetId, CsetTable, EMPTY};
use super::store::{Node, Store, ACTION_SHIFT, CACHED, CELL_MASK, DEAD_END, INF, INTERMEDIATE, IN_OPEN, MOVED, NONE};
use super::{SolveOptions, Stats, Status};
use crate::dist::{DistTable, UNREACHABLE};
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid, NO_CELL};
use crate::instance::Instance;
use crate::policy::{IndividualPolicy, Policy, StampMap as CellMap};

/// What [`run`] hands back to [`super::solve`].
pub(crate) struct RawOutput {
    pub status: Status,
    /// The joint configurations from t = 0 to the goal (solved runs only).
    pub joint_path: Option<Vec<Vec<Cell>>>,
    pub stats: Stats,
}

/// Why a search stopped early.
enum Abort {
    Timeout,
    Cancelled,
    NodeLimit,
    Error(CoreError),
}

type SResult<T> = std::result::Result<T, Abort>;

/// How one query of a planner ended.
enum QueryEnd {
    /// Popped the goal configuration.
    Goal(u32),
    /// Popped a node on a cached path (sub-planners only).
    Cached(u32),
    /// The open list ran dry.
    Exhausted,
}

#[derive(Clone, Copy, PartialEq, Eq)]
struct HeapEntry {
    f: u64,
    h: u32,
    node: u32,
    seq: u64,
}

impl Ord for HeapEntry {
    fn cmp(&self, other: &Self) -> Ordering {
        // BinaryHeap is a max-heap: the "largest" entry is the one with the smallest f, h, seq.
        other.f.cmp(&self.f).then(other.h.cmp(&self.h)).then(other.seq.cmp(&self.seq))
    }
}
impl PartialOrd for HeapEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// One (sub)planner: its agents, nodes, collision sets and open list.
struct Planner {
    /// Global agent ids, ascending.
    agents: Vec<u32>,
    goal: Vec<Cell>,
    store: Store,
    csets: CsetTable,
    heap: BinaryHeap<HeapEntry>,
    epoch: u32,
    seq: u64,
    top: bool,
    /// Nodes whose individual-policy successors differ from the optimal ones (external
    /// policies only), best first; expanded again with `phi_i` when the open list runs dry.
    fallback: BinaryHeap<HeapEntry>,
    /// Nodes expanded in the current query (sub-planners only): their `h` is raised after an
    /// exact query (see [`Ctx::learn_heuristic`]).
    expanded_log: Vec<u32>,
    /// Scratch: the configuration being expanded.
    cfg: Vec<Cell>,
}

impl Planner {
    fn new(agents: Vec<u32>, goals: &[Cell], flat: bool, top: bool) -> Planner {
        let n = agents.len();
        let goal = agents.iter().map(|&a| goals[a as usize]).collect();
        Planner {
            agents,
            goal,
            store: Store::new(n),
            csets: CsetTable::new(n, flat),
            heap: BinaryHeap::new(),
            epoch: 0,
            seq: 0,
            top,
            fallback: BinaryHeap::new(),
            expanded_log: Vec::new(),
            cfg: Vec::with_capacity(n),
        }
    }

    fn n(&self) -> usize {
        self.agents.len()
    }

    fn bytes(&self) -> u64 {
        self.store.bytes() + self.csets.bytes() + (self.heap.capacity() * std::mem::size_of::<HeapEntry>()) as u64
    }
}

/// Cost of one agent's step: 1, except staying on its own goal.
#[inline]
fn step_cost(from: Cell, to: Cell, goal: Cell) -> u32 {
    u32::from(!(from == to && to == goal))
}

/// The action index that moves `from` to `to` (they are equal or adjacent).
#[inline]
fn action_of(grid: &Grid, from: Cell, to: Cell) -> u32 {
    grid.moves(from).iter().position(|&c| c == to).map_or(0, |a| a as u32)
}

/// The cell an agent came from, given where it is and the action it took.
#[inline]
fn origin(grid: &Grid, now: Cell, action: u32) -> Cell {
    // Opposite actions: up <-> down, left <-> right.
    const OPPOSITE: [usize; 5] = [0, 2, 1, 4, 3];
    grid.step(now, OPPOSITE[action as usize])
}

/// Search state shared by all planners of one query.
struct Ctx<'a, 'p> {
    grid: &'a Grid,
    tables: &'a [DistTable],
    goals: &'a [Cell],
    /// The individual policy with its rules (base policy, gate, external policy, fallback).
    policy: Policy<'a, 'p>,
    recursive: bool,
    od: bool,
    eps: f64,
    deadline: Option<Instant>,
    node_limit: u64,
    cancel: Option<&'a AtomicBool>,
    stats: Stats,
    conflict_counts: Vec<u32>,
    planners: Vec<Option<Box<Planner>>>,
    planner_index: FxHashMap<Vec<u32>, usize>,
    occ_old: CellMap,
    occ_new: CellMap,
    ticks: u32,
}

impl Ctx<'_, '_> {
    /// Checks the time limit every few calls.
    #[inline]
    fn tick(&mut self) -> SResult<()> {
        self.ticks = self.ticks.wrapping_add(1);
        if self.ticks % 32 == 0 {
            if let Some(d) = self.deadline {
                if Instant::now() >= d {
                    return Err(Abort::Timeout);
                }
            }
            if self.cancel.is_some_and(|c| c.load(AtomicOrdering::Relaxed)) {
                return Err(Abort::Cancelled);
            }
        }
        Ok(())
    }

    fn f_of(&self, node: &Node) -> f64 {
        if node.has(CACHED) {
            node.g as f64 + node.cache_cost as f64
        } else {
            node.g as f64 + self.eps * node.h as f64
        }
    }

    fn push(&self, p: &mut Planner, id: u32) {
        let node = &mut p.store.nodes[id];
        node.flags |= IN_OPEN;
        let node = *node;
        p.seq += 1;
        p.heap.push(HeapEntry { f: self.f_of(&node).to_bits(), h: node.h, node: id, seq: p.seq });
    }

    /// Sum of the planner's agents' distances at an (encoded) configuration.
    fn heuristic(&self, agents: &[u32], cfg: &[Cell]) -> u32 {
        let mut h = 0u32;
        for (&a, &c) in agents.iter().zip(cfg) {
            let d = self.tables[a as usize].dist(c & CELL_MASK);
            debug_assert_ne!(d, UNREACHABLE);
            h = h.saturating_add(d);
        }
        h
    }

    /// Records a conflict between local agents `a` and `b` at `cell`, unless they are already
    /// coupled in `cs` or in what the expansion has gathered so far.
    fn record(&mut self, p: &mut Planner, cs: CsetId, pending: &mut CsetId, a: usize, b: usize, cells: &[Cell]) {
        if p.csets.same_group(cs, a, b) || p.csets.same_group(*pending, a, b) {
            return;
        }
        let pair = p.csets.pair(a, b);
        *pending = p.csets.merge(*pending, pair);
        self.stats.conflicts += 1;
        for &c in cells {
            self.conflict_counts[c as usize] += 1;
        }
    }

    /// Asks the individual policy for the next cells of the local agents `need`; returns
    /// whether some move leaves every shortest path (see [`Policy::moves`]).
    fn policy_moves(
        &mut self,
        p: &Planner,
        cfg: &[Cell],
        need: &[u32],
        out: &mut Vec<Cell>,
        base_only: bool,
    ) -> SResult<bool> {
        out.clear();
        out.resize(need.len(), NO_CELL);
        if need.is_empty() {
            return Ok(false);
        }
        self.policy.moves(&p.agents, cfg, need, out, base_only).map_err(Abort::Error)
    }

    /// Adds the transition `v -> cfg` (cost `cost`): creates or finds the node, records the
    /// back-propagation link, gathers its collision set and relaxes its `g`.
    #[allow(clippy::too_many_arguments)]
    fn add_successor(
        &mut self,
        p: &mut Planner,
        v: u32,
        cfg: &[Cell],
        cost: u32,
        intermediate: bool,
        inherit: CsetId,
        pending: &mut CsetId,
    ) -> SResult<()> {
        self.tick()?;
        let h = self.heuristic(&p.agents, cfg);
        let (u, created) =
            p.store.find_or_insert(cfg, || Node::new(h, if intermediate { inherit } else { EMPTY }, intermediate));
        if created {
            self.stats.generated += 1;
            if self.stats.generated >= self.node_limit {
                return Err(Abort::NodeLimit);
            }
        }
        p.store.add_edge(u, v);
        let cu = p.store.nodes[u].cset;
        if cu != EMPTY {
            *pending = p.csets.merge(*pending, cu);
        }
        let epoch = p.epoch;
        let g_new = p.store.nodes[v].g.saturating_add(cost);
        let node = &mut p.store.nodes[u];
        if node.epoch != epoch {
            node.epoch = epoch;
            node.g = INF;
            node.parent = NONE;
            node.flags &= !IN_OPEN;
        }
        if g_new < node.g {
            node.g = g_new;
            node.parent = v;
            self.push(p, u);
        }
        Ok(())
    }

    /// Adds `add` to the collision set of `v` and, when it grows, re-opens `v` and pushes the
    /// larger set through the back-propagation graph.
    fn backprop(&mut self, p: &mut Planner, v: u32, add: CsetId) -> SResult<()> {
        let mut stack = vec![(v, add)];
        let mut preds = Vec::new();
        while let Some((x, s)) = stack.pop() {
            self.tick()?;
            let cx = p.store.nodes[x].cset;
            if p.csets.is_subset(s, cx) {
                continue;
            }
            let nc = p.csets.merge(cx, s);
            if p.top {
                self.stats.max_collision_set = self.stats.max_collision_set.max(p.csets.max_group(nc));
            }
            let node = &mut p.store.nodes[x];
            node.cset = nc;
            if node.epoch == p.epoch && node.g != INF && !node.has(IN_OPEN) {
                self.push(p, x);
            }
            preds.clear();
            p.store.preds_into(x, &mut preds);
            stack.extend(preds.iter().map(|&q| (q, nc)));
        }
        Ok(())
    }

    /// Expands node `v` of planner `p`; with `base_only` the uncoupled agents take the base
    /// policy's moves without asking the external policy (the completeness fallback).
    fn expand(&mut self, p: &mut Planner, v: u32, base_only: bool) -> SResult<()> {
        let mut cfg = std::mem::take(&mut p.cfg);
        cfg.clear();
        cfg.extend_from_slice(p.store.config(v));
        let r = if p.store.nodes[v].has(INTERMEDIATE) {
            self.expand_od_step(p, v, &cfg)
        } else {
            self.expand_standard(p, v, &cfg, base_only)
        };
        p.cfg = cfg;
        r
    }

    fn expand_standard(&mut self, p: &mut Planner, v: u32, cfg: &[Cell], base_only: bool) -> SResult<()> {
        let n = p.n();
        let cs = p.store.nodes[v].cset;
        let full = p.csets.max_group(cs) as usize == n;
        let mut pending = cs;
        let free: Vec<u32> = (0..n as u32).filter(|&j| !p.csets.contains(cs, j as usize)).collect();
        let mut free_next = Vec::new();
        let departs = self.policy_moves(p, cfg, &free, &mut free_next, base_only)?;
        let seq_before = p.seq;
        let mut next = vec![NO_CELL; n];
        for (&j, &c) in free.iter().zip(&free_next) {
            next[j as usize] = c;
        }

        if self.recursive && !full && cs != EMPTY {
            // Every group follows its sub-problem's optimal joint policy.
            let w = p.csets.words();
            let groups: Vec<Vec<u32>> = p
                .csets
                .groups(cs)
                .chunks_exact(w)
                .map(|g| (0..n as u32).filter(|&j| g[j as usize / 64] >> (j % 64) & 1 == 1).collect())
                .collect();
            for g in &groups {
                let global: Vec<u32> = g.iter().map(|&j| p.agents[j as usize]).collect();
                let sub_cfg: Vec<Cell> = g.iter().map(|&j| cfg[j as usize]).collect();
                match self.sub_policy(global, &sub_cfg)? {
                    Some(step) => {
                        for (&j, &c) in g.iter().zip(&step) {
                            next[j as usize] = c;
                        }
                    }
                    None => return Ok(()), // the group alone cannot reach its goals: a dead end
                }
            }
        }

        // Agents whose move is fixed are assigned first, checking every pair.
        self.occ_old.clear();
        self.occ_new.clear();
        for (j, &c) in cfg.iter().enumerate() {
            self.occ_old.set(c, j as u32);
        }
        let mut clash = false;
        for j in 0..n {
            let q = next[j];
            if q == NO_CELL {
                continue;
            }
            if let Some((b, cells)) = self.conflict(cfg, &next, j, q) {
                self.record(p, cs, &mut pending, b, j, &cells);
                clash = true;
            } else {
                self.occ_new.set(q, j as u32);
            }
        }
        if !clash {
            let coupled: Vec<u32> = (0..n as u32).filter(|&j| next[j as usize] == NO_CELL).collect();
            if coupled.is_empty() {
                let cost: u32 = (0..n).map(|j| step_cost(cfg[j], next[j], p.goal[j])).sum();
                self.add_successor(p, v, &next, cost, false, cs, &mut pending)?;
            } else if self.od {
                self.od_first_step(p, v, cfg, &mut next, &coupled, cs, &mut pending)?;
            } else {
                let base: u32 =
                    (0..n).filter(|&j| next[j] != NO_CELL).map(|j| step_cost(cfg[j], next[j], p.goal[j])).sum();
                self.enumerate(p, v, cfg, &mut next, &coupled, 0, base, cs, &mut pending)?;
            }
        }
        if pending != cs {
            self.backprop(p, v, pending)?;
        }
        if departs {
            // Completeness fallback: where the policy's moves led nowhere new (a cycle, a known
            // node, a dead end), expand at once with the base policy; otherwise keep that
            // expansion in the fallback heap (see `search`), so that running out of nodes never
            // claims infeasibility that M* would not.
            if p.seq == seq_before {
                self.stats.expanded += 1;
                return self.expand_standard(p, v, cfg, true);
            }
            let node = p.store.nodes[v];
            p.seq += 1;
            p.fallback.push(HeapEntry { f: self.f_of(&node).to_bits(), h: node.h, node: v, seq: p.seq });
        }
        Ok(())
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
    #[allow(clippy::too_many_arguments)]
    fn od_first_step(
        &mut self,
        p: &mut Planner,
        v: u32,
        cfg: &[Cell],
        next: &mut [Cell],
        coupled: &[u32],
        cs: CsetId,
        pending: &mut CsetId,
    ) -> SResult<()> {
        let n = p.n();
        let mut enc = vec![0u32; n];
        let mut base = 0u32;
        for j in 0..n {
            if next[j] == NO_CELL {
                enc[j] = cfg[j];
            } else {
                enc[j] = MOVED | action_of(self.grid, cfg[j], next[j]) << ACTION_SHIFT | next[j];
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
                self.add_successor(p, v, &enc, cost, true, cs, pending)?;
                enc[a] = cfg[a];
            }
        }
        Ok(())
    }

    /// OD, from an intermediate node: the lowest-numbered agent that has not moved yet takes
    /// each of its actions.
    fn expand_od_step(&mut self, p: &mut Planner, v: u32, enc: &[Cell]) -> SResult<()> {
        let n = p.n();
        let cs = p.store.nodes[v].cset;
        let mut pending = cs;
        // Decode: old and new cells of the agents that moved; unmoved agents are NO_CELL in `next`.
        let mut old = vec![0u32; n];
        let mut next = vec![NO_CELL; n];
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
                old[j] = origin(self.grid, now, act);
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
        let mut child = enc.to_vec();
        for (act, q) in moves.into_iter().enumerate() {
            if q == NO_CELL {
                continue;
            }
            // The conflict test reads `occ_old` for moved agents only: unmoved ones are not in it.
            if let Some((b, cells)) = self.conflict(&old, &next, a, q) {
                self.record(p, cs, &mut pending, b, a, &cells);
                continue;
            }
            let cost = step_cost(old[a], q, p.goal[a]);
            if last {
                for j in 0..n {
                    child[j] = if j == a { q } else { enc[j] & CELL_MASK };
                }
                self.add_successor(p, v, &child, cost, false, cs, &mut pending)?;
            } else {
                child.copy_from_slice(enc);
                child[a] = MOVED | (act as u32) << ACTION_SHIFT | q;
                self.add_successor(p, v, &child, cost, true, cs, &mut pending)?;
            }
        }
        if pending != cs {
            self.backprop(p, v, pending)?;
        }
        Ok(())
    }

    /// Runs one query of planner `p` from `root`.
    fn search(&mut self, p: &mut Planner, root: &[Cell]) -> SResult<QueryEnd> {
        p.epoch += 1;
        p.heap.clear();
        p.fallback.clear();
        p.expanded_log.clear();
        let h = self.heuristic(&p.agents, root);
        let (r, created) = p.store.find_or_insert(root, || Node::new(h, EMPTY, false));
        if created {
            self.stats.generated += 1;
        }
        {
            let node = &mut p.store.nodes[r];
            node.epoch = p.epoch;
            node.g = 0;
            node.parent = NONE;
            node.flags &= !IN_OPEN;
        }
        if p.top {
            self.stats.max_collision_set = self.stats.max_collision_set.max(p.csets.max_group(p.store.nodes[r].cset));
        }
        self.push(p, r);
        loop {
            // A node where the policy left a shortest path waits in the fallback heap for its
            // base-policy expansion, keyed by its f plus the policy's slack: it comes first once that
            // key is below the best open f, and in any case before the search gives up, so the
            // search covers at least M*'s graph.
            let fallback_first = match (p.heap.peek(), p.fallback.peek()) {
                (_, None) => false,
                (None, Some(_)) => true,
                (Some(o), Some(fb)) => f64::from_bits(fb.f) + self.policy.fallback_slack() < f64::from_bits(o.f),
            };
            let popped = if fallback_first { None } else { p.heap.pop() };
            let Some(e) = popped else {
                let Some(fb) = p.fallback.pop() else { break };
                let node = p.store.nodes[fb.node];
                if node.epoch != p.epoch || self.f_of(&node).to_bits() != fb.f {
                    continue;
                }
                self.stats.expanded += 1;
                self.tick()?;
                if !p.top {
                    p.expanded_log.push(fb.node);
                }
                self.expand(p, fb.node, true)?;
                continue;
            };
            let node = p.store.nodes[e.node];
            if !node.has(IN_OPEN) || node.epoch != p.epoch || self.f_of(&node).to_bits() != e.f {
                continue;
            }
            p.store.nodes[e.node].flags &= !IN_OPEN;
            if !node.has(INTERMEDIATE) {
                if p.store.config(e.node) == &p.goal[..] {
                    return Ok(QueryEnd::Goal(e.node));
                }
                if node.has(CACHED) {
                    return Ok(QueryEnd::Cached(e.node));
                }
            }
            self.stats.expanded += 1;
            self.tick()?;
            if !p.top {
                p.expanded_log.push(e.node);
            }
            self.expand(p, e.node, false)?;
        }
        Ok(QueryEnd::Exhausted)
    }

    /// After an exact (eps = 1) query from `root` whose optimal cost is now cached, raises the
    /// heuristic of every node expanded in it to `cost(root) - g(s)`. That stays admissible:
    /// `cost(root) <= g*(s) + h*(s) <= g(s) + h*(s)`. Later queries of the same sub-planner, which
    /// start from nearby configurations, then expand far fewer nodes (as in real-time adaptive A*).
    fn learn_heuristic(&mut self, sp: &mut Planner, root: u32) {
        let total = sp.store.nodes[root].cache_cost;
        for &s in &sp.expanded_log {
            let node = &mut sp.store.nodes[s];
            if node.epoch == sp.epoch && node.g <= total {
                node.h = node.h.max(total - node.g);
            }
        }
    }

    /// The standard nodes from the query's root to `end`.
    fn path_to(p: &Planner, end: u32) -> Vec<u32> {
        let mut path = Vec::new();
        let mut x = end;
        while x != NONE {
            let node = &p.store.nodes[x];
            if !node.has(INTERMEDIATE) {
                path.push(x);
            }
            x = node.parent;
        }
        path.reverse();
        path
    }

    /// The next joint step of the group `global` (ascending global ids) from `cfg` along its
    /// sub-problem's optimal policy; `None` if the group cannot reach its goals from there.
    fn sub_policy(&mut self, global: Vec<u32>, cfg: &[Cell]) -> SResult<Option<Vec<Cell>>> {
        let pid = match self.planner_index.get(&global) {
            Some(&pid) => pid,
            None => {
                let pid = self.planners.len();
                self.planners.push(Some(Box::new(Planner::new(global.clone(), self.goals, false, false))));
                self.planner_index.insert(global, pid);
                self.stats.subplanners += 1;
                pid
            }
        };
        let mut sp = self.planners[pid].take().expect("a sub-planner is never queried while it runs");
        let r = self.sub_query(&mut sp, cfg);
        self.planners[pid] = Some(sp);
        r
    }

    fn sub_query(&mut self, sp: &mut Planner, cfg: &[Cell]) -> SResult<Option<Vec<Cell>>> {
        if let Some(id) = sp.store.find(cfg) {
            let node = &sp.store.nodes[id];
            if node.has(CACHED) {
                return Ok(Some(sp.store.config(node.cache_next).to_vec()));
            }
            if node.has(DEAD_END) {
                return Ok(None);
            }
        }
        let end = match self.search(sp, cfg)? {
            QueryEnd::Exhausted => {
                if let Some(id) = sp.store.find(cfg) {
                    sp.store.nodes[id].flags |= DEAD_END;
                }
                return Ok(None);
            }
            QueryEnd::Goal(end) => {
                let node = &mut sp.store.nodes[end];
                node.flags |= CACHED;
                node.cache_next = end;
                node.cache_cost = 0;
                end
            }
            QueryEnd::Cached(end) => end,
        };
        // Cached costs are summed from the path's own steps (not from g, which may be stale
        // for nodes whose parent improved after they were reached).
        let path = Self::path_to(sp, end);
        let mut to_go = sp.store.nodes[end].cache_cost;
        for w in path.windows(2).rev() {
            let step: u32 = {
                let (x, y) = (sp.store.config(w[0]), sp.store.config(w[1]));
                (0..x.len()).map(|j| step_cost(x[j], y[j], sp.goal[j])).sum()
            };
            to_go += step;
            let node = &mut sp.store.nodes[w[0]];
            node.flags |= CACHED;
            node.cache_next = w[1];
            node.cache_cost = to_go;
        }
        if self.eps == 1.0 {
            self.learn_heuristic(sp, path[0]);
        }
        let root = path[0];
        Ok(Some(sp.store.config(sp.store.nodes[root].cache_next).to_vec()))
    }
}

/// Runs the chosen variant on `instance` with the given per-agent tables and policy.
pub(crate) fn run(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    external: Option<&mut dyn IndividualPolicy>,
) -> Result<RawOutput> {
    let t0 = Instant::now();
    let grid = instance.grid();
    let n = instance.num_agents();
    let policy = Policy::new(grid, tables, &opts.policy, external)?;
    let mut ctx = Ctx {
        grid,
        tables,
        goals: instance.goals(),
        policy,
        recursive: opts.planner.recursive(),
        od: opts.planner.od(),
        eps: opts.inflation,
        deadline: opts.time_limit.map(|d| t0 + d),
        node_limit: opts.node_limit.unwrap_or(u64::MAX),
        cancel: opts.cancel.as_deref(),
        stats: Stats::default(),
        conflict_counts: vec![0; grid.num_cells()],
        planners: Vec::new(),
        planner_index: FxHashMap::default(),
        occ_old: CellMap::new(grid.num_cells()),
        occ_new: CellMap::new(grid.num_cells()),
        ticks: 0,
    };
    let all: Vec<u32> = (0..n as u32).collect();
    let mut top = Planner::new(all, instance.goals(), !opts.planner.recursive(), true);
    let outcome = ctx.search(&mut top, instance.starts());
    let (status, joint_path) = match outcome {
        Ok(QueryEnd::Goal(end)) | Ok(QueryEnd::Cached(end)) => {
            let path = Ctx::path_to(&top, end);
            (Status::Solved, Some(path.iter().map(|&x| top.store.config(x).to_vec()).collect()))
        }
        Ok(QueryEnd::Exhausted) => (Status::Infeasible, None),
        Err(Abort::Timeout) => (Status::Timeout, None),
        Err(Abort::NodeLimit) => (Status::NodeLimit, None),
        Err(Abort::Cancelled) => return Err(CoreError::Cancelled),
        Err(Abort::Error(e)) => return Err(e),
    };
    let mut stats = ctx.stats;
    stats.policy_time_s = ctx.policy.stats.time_s;
    stats.policy_queries = ctx.policy.stats.queries;
    stats.policy_asked = ctx.policy.stats.asked;
    stats.conflict_cells =
        ctx.conflict_counts.iter().enumerate().filter(|(_, &c)| c > 0).map(|(i, &c)| (i as Cell, c)).collect();
    stats.memory_bytes = top.bytes() + ctx.planners.iter().flatten().map(|p| p.bytes()).sum::<u64>();
    stats.runtime_s = t0.elapsed().as_secs_f64();
    Ok(RawOutput { status, joint_path, stats })
}

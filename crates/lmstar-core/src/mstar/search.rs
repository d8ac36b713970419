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
//!
//! Expansion lives in [`super::expand`], the recursive variants' sub-planners in
//! [`super::subplan`].

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};
use std::time::Instant;

use rustc_hash::FxHashMap;

use super::cset::{CsetId, CsetTable, EMPTY};
use super::expand::Scratch;
use super::race::Turn;
use super::store::{Node, Store, CACHED, CELL_MASK, INF, INTERMEDIATE, IN_OPEN, NONE};
use super::Stats;
use crate::dist::{DistTable, UNREACHABLE};
use crate::error::CoreError;
use crate::grid::{Cell, Grid, NO_CELL};
use crate::policy::{Policy, StampMap as CellMap};

mod run;

pub(super) use run::run_turns;
pub(crate) use run::{run, RawOutput, Work};

/// Why a search stopped early.
pub(super) enum Abort {
    Timeout,
    Cancelled,
    NodeLimit,
    ExpansionLimit,
    MemoryLimit,
    /// The other search of a race won ([`super::race`]).
    Lost,
    Error(CoreError),
}

pub(super) type SResult<T> = std::result::Result<T, Abort>;

/// How one query of a planner ended.
pub(super) enum QueryEnd {
    /// Popped the goal configuration.
    Goal(u32),
    /// Popped a node on a cached path (sub-planners only).
    Cached(u32),
    /// The open list ran dry.
    Exhausted,
}

/// An open-list (or fallback) entry: the node, its `f` (as bits: `f >= 0`, so they order like
/// the numbers) and `h` when pushed, and the insertion count.
///
/// `h` and `node` share one word (`h` in the upper half), so that an entry is written and read
/// back as three whole words: pushing into the heap writes the entry and sift-up reads it
/// again, and two half-word writes read back as one word stall the processor (a failed store
/// forward, which showed up as a slowdown of M* in some builds).
#[derive(Clone, Copy, PartialEq, Eq)]
struct HeapEntry {
    f: u64,
    h_node: u64,
    seq: u64,
}

impl HeapEntry {
    #[inline]
    fn new(f: f64, h: u32, node: u32, seq: u64) -> HeapEntry {
        HeapEntry { f: f.to_bits(), h_node: u64::from(h) << 32 | u64::from(node), seq }
    }
    #[inline]
    fn f(&self) -> f64 {
        f64::from_bits(self.f)
    }
    #[inline]
    fn h(&self) -> u32 {
        (self.h_node >> 32) as u32
    }
    #[inline]
    fn node(&self) -> u32 {
        self.h_node as u32
    }
}

impl Ord for HeapEntry {
    fn cmp(&self, other: &Self) -> Ordering {
        // BinaryHeap is a max-heap: the "largest" entry is the one with the smallest f, h, seq.
        other.f.cmp(&self.f).then(other.h().cmp(&self.h())).then(other.seq.cmp(&self.seq))
    }
}
impl PartialOrd for HeapEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// One (sub)planner: its agents, nodes, collision sets and open list.
pub(super) struct Planner {
    /// Global agent ids, ascending.
    pub agents: Vec<u32>,
    pub goal: Vec<Cell>,
    pub store: Store,
    pub csets: CsetTable,
    heap: BinaryHeap<HeapEntry>,
    pub epoch: u32,
    pub seq: u64,
    pub top: bool,
    /// Nodes whose individual-policy successors differ from the optimal ones (external
    /// policies only), best first; expanded again with `phi_i` when the open list runs dry.
    fallback: BinaryHeap<HeapEntry>,
    /// Nodes expanded in the current query (sub-planners only): their `h` is raised after an
    /// exact query (see [`super::SolveOptions::learn_heuristic`]).
    pub expanded_log: Vec<u32>,
    /// The buffers of its expansions (boxed, so that taking them out for an expansion moves
    /// a pointer; `None` until the first expansion, and while one runs).
    pub scratch: Option<Box<Scratch>>,
    /// Its [`Planner::bytes`] when last counted into [`Ctx`]'s memory total.
    accounted: u64,
}

impl Planner {
    pub fn new(agents: Vec<u32>, goals: &[Cell], flat: bool, top: bool) -> Planner {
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
            scratch: None,
            accounted: 0,
        }
    }

    pub fn n(&self) -> usize {
        self.agents.len()
    }

    fn bytes(&self) -> u64 {
        self.store.bytes()
            + self.csets.bytes()
            + ((self.heap.capacity() + self.fallback.capacity()) * std::mem::size_of::<HeapEntry>()) as u64
    }
}

/// Cost of one agent's step: 1, except staying on its own goal.
#[inline]
pub(super) fn step_cost(from: Cell, to: Cell, goal: Cell) -> u32 {
    u32::from(!(from == to && to == goal))
}

/// Search state shared by all planners of one query.
pub(super) struct Ctx<'a, 'p> {
    pub grid: &'a Grid,
    tables: &'a [DistTable],
    pub goals: &'a [Cell],
    /// The individual policy with its rules (base policy, gate, external policy, fallback).
    policy: Policy<'a, 'p>,
    pub recursive: bool,
    pub od: bool,
    eps: f64,
    /// The top level drops nodes whose `g + h` reaches this ([`SolveOptions::cost_bound`]).
    cost_bound: u64,
    /// Raise sub-planners' `h` after each exact query ([`SolveOptions::learn_heuristic`] at
    /// eps = 1).
    pub learn: bool,
    deadline: Option<Instant>,
    node_limit: u64,
    expansion_limit: u64,
    /// [`SolveOptions::memory_limit`] (`u64::MAX` for none) and the memory counted so far: the
    /// sum of every planner's `accounted` bytes.
    memory_limit: u64,
    memory_used: u64,
    cancel: Option<&'a AtomicBool>,
    pub stats: Stats,
    conflict_counts: Vec<u32>,
    /// The sub-planners (`None` while one runs), indexed through `planner_index`.
    pub planners: Vec<Option<Box<Planner>>>,
    pub planner_index: FxHashMap<Vec<u32>, usize>,
    /// Which local agent occupies a cell before / after the step being expanded.
    pub occ_old: CellMap,
    pub occ_new: CellMap,
    ticks: u32,
    /// Reused buffers: a path of node ids ([`Ctx::path_to`]) and back-propagation's work list
    /// and predecessor list.
    pub path: Vec<u32>,
    bp_stack: Vec<(u32, CsetId)>,
    bp_preds: Vec<u32>,
    /// In a race ([`super::race`]): the baton, and the expansions left in this search's turn.
    turn: Option<Turn<'a>>,
    turn_left: u64,
    /// The work done by the end of each turn ([`RawOutput::turns`]).
    turns: Vec<Work>,
}

impl Ctx<'_, '_> {
    /// Checks the time limit every few calls.
    #[inline]
    pub(super) fn tick(&mut self) -> SResult<()> {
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

    /// Whether node `id` of `p` can lead to no solution below the cost bound (top level only).
    #[inline]
    fn beyond_bound(&self, p: &Planner, id: u32) -> bool {
        let node = &p.store.nodes[id];
        p.top && u64::from(node.g) + u64::from(node.h) >= self.cost_bound
    }

    fn push(&mut self, p: &mut Planner, id: u32) -> SResult<()> {
        if self.beyond_bound(p, id) {
            return Ok(());
        }
        if p.heap.len() == p.heap.capacity() {
            self.grow_heap(p)?;
        }
        let node = &mut p.store.nodes[id];
        node.flags |= IN_OPEN;
        let node = *node;
        p.seq += 1;
        p.heap.push(HeapEntry::new(self.f_of(&node), node.h, id, p.seq));
        Ok(())
    }

    /// Brings planner `p`'s share of the memory total up to date.
    fn count_memory(&mut self, p: &mut Planner) {
        let bytes = p.bytes();
        self.memory_used = self.memory_used - p.accounted + bytes;
        p.accounted = bytes;
    }

    /// Makes room for one more node and edge in `p`'s store (cheap unless a chunk or the index
    /// is full): checks the memory limit before the allocation and makes it fallibly.
    #[inline]
    fn reserve_node(&mut self, p: &mut Planner) -> SResult<()> {
        if p.store.growth() != 0 {
            self.grow_store(p)?;
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn grow_store(&mut self, p: &mut Planner) -> SResult<()> {
        self.count_memory(p);
        if self.memory_used.saturating_add(p.store.growth()) > self.memory_limit {
            return Err(Abort::MemoryLimit);
        }
        p.store.try_grow().map_err(|()| Abort::MemoryLimit)?;
        self.count_memory(p);
        Ok(())
    }

    /// Grows `p`'s open list like a `Vec` (doubling, at least 4 entries) or, near the memory
    /// limit, by what still fits.
    #[cold]
    #[inline(never)]
    fn grow_heap(&mut self, p: &mut Planner) -> SResult<()> {
        self.count_memory(p);
        let entry = std::mem::size_of::<HeapEntry>() as u64;
        let room = self.memory_limit.saturating_sub(self.memory_used) / entry;
        let extra = (p.heap.capacity().max(4) as u64).min(room) as usize;
        if extra == 0 {
            return Err(Abort::MemoryLimit);
        }
        p.heap.try_reserve_exact(extra).map_err(|_| Abort::MemoryLimit)?;
        self.count_memory(p);
        Ok(())
    }

    /// Counts one expansion, or stops at the expansion limit.
    #[inline]
    pub(super) fn count_expansion(&mut self) -> SResult<()> {
        if self.stats.expanded >= self.expansion_limit {
            return Err(Abort::ExpansionLimit);
        }
        self.stats.expanded += 1;
        if let Some(t) = &self.turn {
            self.turn_left -= 1;
            if self.turn_left == 0 {
                self.turn_left = t.slice;
                let s = &self.stats;
                self.turns.push(Work { expanded: s.expanded, generated: s.generated, memory_bytes: self.memory_used });
                if !t.pass() {
                    return Err(Abort::Lost);
                }
            }
        }
        Ok(())
    }

    /// Queues node `v` for an expansion with the base policy (see [`Ctx::search`]).
    pub(super) fn push_fallback(&self, p: &mut Planner, v: u32) {
        if self.beyond_bound(p, v) {
            return;
        }
        let node = p.store.nodes[v];
        p.seq += 1;
        p.fallback.push(HeapEntry::new(self.fallback_key(&node), node.h, v, p.seq));
    }

    /// The key of node `v`'s deferred base-policy expansion: its `f`, or in bounded mode
    /// `min(f + fallback_slack, eps * (g + h))`, which is at most `eps` times the cost of any
    /// solution through it (the slack applies there itself, the query loop adds none).
    fn fallback_key(&self, node: &Node) -> f64 {
        if self.policy.bounded_fallback() && !node.has(CACHED) {
            let bound = self.eps * (node.g as f64 + node.h as f64);
            bound.min(self.f_of(node) + self.policy.fallback_slack())
        } else {
            self.f_of(node)
        }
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
    pub(super) fn record(
        &mut self,
        p: &mut Planner,
        cs: CsetId,
        pending: &mut CsetId,
        a: usize,
        b: usize,
        cells: &[Cell],
    ) {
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
    pub(super) fn policy_moves(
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
    pub(super) fn add_successor(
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
        self.reserve_node(p)?;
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
            self.push(p, u)?;
        }
        Ok(())
    }

    /// Adds `add` to the collision set of `v` and, when it grows, re-opens `v` and pushes the
    /// larger set through the back-propagation graph.
    pub(super) fn backprop(&mut self, p: &mut Planner, v: u32, add: CsetId) -> SResult<()> {
        let mut stack = std::mem::take(&mut self.bp_stack);
        let mut preds = std::mem::take(&mut self.bp_preds);
        stack.clear();
        stack.push((v, add));
        let r = self.backprop_from(p, &mut stack, &mut preds);
        self.bp_stack = stack;
        self.bp_preds = preds;
        r
    }

    /// Runs back-propagation's work list `stack` (`preds`: a buffer).
    fn backprop_from(&mut self, p: &mut Planner, stack: &mut Vec<(u32, CsetId)>, preds: &mut Vec<u32>) -> SResult<()> {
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
                self.push(p, x)?;
            }
            preds.clear();
            p.store.preds_into(x, preds);
            stack.extend(preds.iter().map(|&q| (q, nc)));
        }
        Ok(())
    }

    /// Runs one query of planner `p` from `root`.
    pub(super) fn search(&mut self, p: &mut Planner, root: &[Cell]) -> SResult<QueryEnd> {
        let end = self.query(p, root);
        // What the query allocated between growth checks (collision sets) is counted here.
        self.count_memory(p);
        end
    }

    fn query(&mut self, p: &mut Planner, root: &[Cell]) -> SResult<QueryEnd> {
        p.epoch += 1;
        p.heap.clear();
        p.fallback.clear();
        p.expanded_log.clear();
        self.reserve_node(p)?;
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
        self.push(p, r)?;
        let slack = if self.policy.bounded_fallback() { 0.0 } else { self.policy.fallback_slack() };
        loop {
            // A node where the policy left a shortest path waits in the fallback heap for its
            // base-policy expansion, keyed by its f plus the policy's slack (bounded mode: by
            // min(f + slack, eps * (g + h)), no slack added here). It comes first once that key
            // is below the best open f, and in any case before the search gives up, so the
            // search covers at least M*'s graph.
            let fallback_first = match (p.heap.peek(), p.fallback.peek()) {
                (_, None) => false,
                (None, Some(_)) => true,
                (Some(o), Some(fb)) => fb.f() + slack < o.f(),
            };
            let popped = if fallback_first { None } else { p.heap.pop() };
            let Some(e) = popped else {
                let Some(fb) = p.fallback.pop() else { break };
                let id = fb.node();
                let node = p.store.nodes[id];
                if node.epoch != p.epoch || self.fallback_key(&node).to_bits() != fb.f {
                    continue;
                }
                self.count_expansion()?;
                self.tick()?;
                if !p.top {
                    p.expanded_log.push(id);
                }
                self.expand(p, id, true)?;
                continue;
            };
            let id = e.node();
            let node = p.store.nodes[id];
            if !node.has(IN_OPEN) || node.epoch != p.epoch || self.f_of(&node).to_bits() != e.f {
                continue;
            }
            p.store.nodes[id].flags &= !IN_OPEN;
            if !node.has(INTERMEDIATE) {
                if p.store.config(id) == &p.goal[..] {
                    return Ok(QueryEnd::Goal(id));
                }
                if node.has(CACHED) {
                    return Ok(QueryEnd::Cached(id));
                }
            }
            self.count_expansion()?;
            self.tick()?;
            if !p.top {
                p.expanded_log.push(id);
            }
            self.expand(p, id, false)?;
        }
        Ok(QueryEnd::Exhausted)
    }
}

//! LaCAM*'s high-level search: a depth-first search over configurations, each high-level node
//! with its lazily grown tree of low-level constraints, and after the first solution the
//! refinement that makes it eventually optimal (pruning at the incumbent, Dijkstra-style
//! relaxation of `g` and parents through the known graph).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::hash::{BuildHasher, BuildHasherDefault};
use std::sync::atomic::Ordering as AtomicOrdering;
use std::time::Instant;

use hashbrown::HashTable;
use rustc_hash::FxHasher;

use super::pibt::{Pibt, Ranking};
use super::refine::Refiner;
use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, NO_CELL};
use crate::instance::Instance;
use crate::mstar::{SolveOptions, Stats, Status};
use crate::rng::Rng;

const NONE: u32 = u32::MAX;

/// After the first solution, the refiner's work per unit of LaCAM*'s (one configuration
/// generated for one agent): it gets about this share of the effort against one for LaCAM*.
/// LaCAM*'s own refinement barely moves a first solution of hundreds of agents, so most of the
/// effort goes to the refiner (16 gained a little more than 4 at 300 agents).
const REFINER_SHARE: u64 = 16;

/// PIBT runs per successor in Monte-Carlo generation (anytime, until the first solution): the
/// one of least edge cost + h is kept. Against one run, ten lowered the sum of loss after 5 s on
/// 13 of 14 instances at 200-300 agents on the 32 x 32 maps (median 2.884 to 2.661 at 300) and by
/// 4-9 % at 500-1,000 agents on room-64-64-8 and the warehouse; 20 and 40 gained no more.
const MONTE_CARLO: usize = 10;

/// A low-level constraint: the next cell of the first `depth` agents of its high-level node's
/// order, as a chain of `(agent, cell)` links to its parent constraint.
#[derive(Clone, Copy)]
struct Constraint {
    parent: u32,
    agent: u32,
    cell: Cell,
    depth: u32,
}

/// A high-level node: one configuration (in the arena at `id * n`).
struct Node {
    parent: u32,
    /// Sum of loss from the start along the parents.
    g: u64,
    /// Sum of the agents' distances to their goals.
    h: u64,
    /// Agents, highest priority first.
    order: Box<[u32]>,
    /// PIBT priorities (agents off their goal longer are higher).
    priority: Box<[f32]>,
    /// Constraints still to try, breadth first.
    queue: VecDeque<u32>,
    /// Known successors and the edge cost to each.
    succ: Vec<(u32, u64)>,
}

/// What the search found.
pub(crate) struct Found {
    pub status: Status,
    /// The configurations from the start to the goal (solved runs only).
    pub joint_path: Option<Vec<Vec<Cell>>>,
    /// The goal node's `g` (solved runs only).
    pub search_cost: Option<u64>,
    /// Whether the search proved the solution optimal (the open set ran dry with it).
    pub optimal: bool,
    /// Whether the search stopped at the ranking's patience ([`Ranking::patience`]) without a
    /// solution (its status then means nothing).
    pub stalled: bool,
    /// `(seconds since the start, sum of loss)` at the first solution and every improvement.
    pub improvements: Vec<(f64, u64)>,
    pub stats: Stats,
}

struct Search<'a> {
    inst: &'a Instance,
    tables: &'a [DistTable],
    n: usize,
    configs: Vec<Cell>,
    nodes: Vec<Node>,
    index: HashTable<u32>,
    hasher: BuildHasherDefault<FxHasher>,
    constraints: Vec<Constraint>,
    /// Bytes the search holds, as [`Stats::memory_bytes`] counts them.
    bytes: u64,
}

impl Search<'_> {
    fn config(&self, id: u32) -> &[Cell] {
        &self.configs[id as usize * self.n..(id as usize + 1) * self.n]
    }

    fn hash(&self, cfg: &[Cell]) -> u64 {
        self.hasher.hash_one(cfg)
    }

    fn find(&self, cfg: &[Cell]) -> Option<u32> {
        let h = self.hash(cfg);
        self.index.find(h, |&id| self.config(id) == cfg).copied()
    }

    /// Sum of loss of one step: every agent not resting on its goal costs 1.
    fn edge(&self, a: &[Cell], b: &[Cell]) -> u64 {
        let goals = self.inst.goals();
        a.iter().zip(b).zip(goals).filter(|((&x, &y), &g)| !(x == g && y == g)).count() as u64
    }

    /// Sum of the agents' distances to their goals.
    fn h(&self, cfg: &[Cell]) -> u64 {
        cfg.iter().zip(self.tables).map(|(&c, t)| u64::from(t.dist(c))).sum()
    }

    fn add(&mut self, cfg: &[Cell], parent: u32, g: u64) -> u32 {
        let id = self.nodes.len() as u32;
        let goals = self.inst.goals();
        let h = self.h(cfg);
        let priority: Box<[f32]> = if parent == NONE {
            let scale = self.inst.grid().num_free().max(1) as f32;
            cfg.iter().zip(self.tables).map(|(&c, t)| t.dist(c) as f32 / scale).collect()
        } else {
            let p = &self.nodes[parent as usize].priority;
            cfg.iter()
                .zip(goals)
                .zip(p.iter())
                .map(|((&c, &goal), &x)| if c == goal { x - x.floor() } else { x + 1.0 })
                .collect()
        };
        let mut order: Vec<u32> = (0..self.n as u32).collect();
        order.sort_by(|&a, &b| priority[b as usize].total_cmp(&priority[a as usize]));
        let mut queue = VecDeque::new();
        queue.push_back(0); // the empty constraint
        self.configs.extend_from_slice(cfg);
        let hash = self.hash(cfg);
        let Search { index, configs, hasher, n, .. } = self;
        let n = *n;
        index.insert_unique(hash, id, |&k| hasher.hash_one(&configs[k as usize * n..(k as usize + 1) * n]));
        self.nodes.push(Node { parent, g, h, order: order.into(), priority, queue, succ: Vec::new() });
        self.bytes += (std::mem::size_of::<Node>() + self.n * 12 + 16) as u64;
        id
    }

    /// The constraint `c` as `(agent, cell)` pairs.
    fn fixed(&self, mut c: u32, out: &mut Vec<(u32, Cell)>) {
        out.clear();
        while self.constraints[c as usize].depth > 0 {
            let k = self.constraints[c as usize];
            out.push((k.agent, k.cell));
            c = k.parent;
        }
    }

    /// Relaxes `g` and parents from `start` through the known successors (Dijkstra); every node
    /// improved and still below `bound` goes back on `open`.
    fn relax(&mut self, start: u32, bound: u64, open: &mut Vec<u32>) {
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((self.nodes[start as usize].g, start)));
        while let Some(Reverse((g, a))) = heap.pop() {
            if g != self.nodes[a as usize].g {
                continue;
            }
            for k in 0..self.nodes[a as usize].succ.len() {
                let (b, cost) = self.nodes[a as usize].succ[k];
                let nb = &mut self.nodes[b as usize];
                if g + cost < nb.g {
                    nb.g = g + cost;
                    nb.parent = a;
                    heap.push(Reverse((nb.g, b)));
                    if nb.g + nb.h < bound {
                        open.push(b);
                    }
                }
            }
        }
    }

    fn path_to(&self, mut id: u32) -> Vec<Vec<Cell>> {
        let mut path = Vec::new();
        while id != NONE {
            path.push(self.config(id).to_vec());
            id = self.nodes[id as usize].parent;
        }
        path.reverse();
        path
    }
}

/// Runs LaCAM (first solution, `opts.anytime == false`) or LaCAM* (refined until optimal or a
/// limit) with `ranking` as PIBT's candidate order; the time limit counts from `t0`.
///
/// # Errors
/// [`CoreError::Cancelled`] when `opts.cancel` is set.
pub(crate) fn run(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    ranking: &mut dyn Ranking,
    t0: Instant,
) -> Result<Found> {
    let deadline = opts.time_limit.map(|d| t0 + d);
    let n = instance.num_agents();
    let grid = instance.grid();
    let mut rng = Rng::new(opts.seed);
    let mut s = Search {
        inst: instance,
        tables,
        n,
        configs: Vec::new(),
        nodes: Vec::new(),
        index: HashTable::new(),
        hasher: BuildHasherDefault::default(),
        constraints: vec![Constraint { parent: NONE, agent: NONE, cell: NO_CELL, depth: 0 }],
        bytes: 0,
    };
    let goals = instance.goals();
    let root = s.add(instance.starts(), NONE, 0);
    let mut open: Vec<u32> = vec![root];
    let mut goal_node = NONE;
    let mut improvements = Vec::new();
    let mut stats = Stats { generated: 1, ..Stats::default() }; // the start
    let mut pibt = Pibt::new(grid, n);
    let (mut fixed, mut next, mut other) = (Vec::new(), Vec::with_capacity(n), Vec::with_capacity(n));
    let mut cells = [NO_CELL; 5];
    let mut status = None;
    if instance.starts() == goals {
        goal_node = root;
        improvements.push((t0.elapsed().as_secs_f64(), 0));
    }
    // The refiner, once there is a solution to refine, and LaCAM*'s work since then.
    let mut refiner: Option<Refiner> = None;
    let mut lacam_work = 0u64;
    let mut stalled = false;
    while let Some(&top) = open.last() {
        if goal_node != NONE && !opts.anytime {
            break;
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            status = Some(Status::Timeout);
            break;
        }
        if opts.cancel.as_ref().is_some_and(|c| c.load(AtomicOrdering::Relaxed)) {
            return Err(CoreError::Cancelled);
        }
        if let Some(r) = refiner.as_mut().filter(|r| r.work < REFINER_SHARE * lacam_work) {
            if r.step() {
                improvements.push((t0.elapsed().as_secs_f64(), r.total()));
            }
            continue;
        }
        let own = if goal_node == NONE { u64::MAX } else { s.nodes[goal_node as usize].g };
        let incumbent = own.min(refiner.as_ref().map_or(u64::MAX, Refiner::total));
        let node = &s.nodes[top as usize];
        if top == goal_node || node.g + node.h >= incumbent {
            open.pop();
            continue;
        }
        let Some(c) = s.nodes[top as usize].queue.pop_front() else {
            open.pop();
            continue;
        };
        if opts.expansion_limit.is_some_and(|l| stats.expanded >= l) {
            status = Some(Status::ExpansionLimit);
            break;
        }
        if opts
            .memory_limit
            .is_some_and(|l| s.bytes + ranking.bytes() + refiner.as_ref().map_or(0, Refiner::bytes) >= l)
        {
            status = Some(Status::MemoryLimit);
            break;
        }
        if goal_node == NONE && stats.expanded >= ranking.patience() {
            stalled = true;
            break;
        }
        stats.expanded += 1;
        if refiner.is_some() {
            lacam_work += n as u64;
        }
        // Grow the constraint tree below `c`: the next agent of the order to each of its cells.
        let k = s.constraints[c as usize];
        if (k.depth as usize) < n {
            let agent = s.nodes[top as usize].order[k.depth as usize];
            let from = s.config(top)[agent as usize];
            let mut m = 0;
            for &u in grid.moves(from) {
                if u != NO_CELL {
                    cells[m] = u;
                    m += 1;
                }
            }
            rng.shuffle(&mut cells[..m]);
            for &u in &cells[..m] {
                let id = s.constraints.len() as u32;
                s.constraints.push(Constraint { parent: c, agent, cell: u, depth: k.depth + 1 });
                s.nodes[top as usize].queue.push_back(id);
            }
            s.bytes += (m * (std::mem::size_of::<Constraint>() + 4)) as u64;
        }
        s.fixed(c, &mut fixed);
        let parent = s.nodes[top as usize].parent;
        let grandparent = if parent == NONE { NONE } else { s.nodes[parent as usize].parent };
        let ancestors = [parent, grandparent].map(|a| (a != NONE).then(|| s.config(a)));
        ranking.prepare(top, s.config(top), ancestors)?;
        let from = s.config(top);
        let order = &s.nodes[top as usize].order;
        if !pibt.generate(grid, tables, &*ranking, &mut rng, from, order, &fixed, &mut next) {
            continue;
        }
        // Monte-Carlo generation (anytime, until the first solution): from a configuration's
        // first generation, the best of several PIBT runs (their seeded ties differ).
        if opts.anytime && goal_node == NONE && k.depth == 0 {
            let score = |cfg: &[Cell]| s.edge(from, cfg) + s.h(cfg);
            let mut best = score(&next);
            for _ in 1..MONTE_CARLO {
                if pibt.generate(grid, tables, &*ranking, &mut rng, from, order, &fixed, &mut other) {
                    let sc = score(&other);
                    if sc < best {
                        best = sc;
                        std::mem::swap(&mut next, &mut other);
                    }
                }
            }
        }
        let cost = s.edge(s.config(top), &next);
        let g = s.nodes[top as usize].g + cost;
        match s.find(&next) {
            Some(known) => {
                s.nodes[top as usize].succ.push((known, cost));
                s.bytes += 12;
                if g < s.nodes[known as usize].g {
                    s.nodes[known as usize].g = g;
                    s.nodes[known as usize].parent = top;
                    s.relax(known, incumbent, &mut open);
                }
                let kn = &s.nodes[known as usize];
                if known != goal_node && kn.g + kn.h < incumbent {
                    open.push(known);
                }
            }
            None => {
                if opts.node_limit.is_some_and(|l| stats.generated >= l) {
                    status = Some(Status::NodeLimit);
                    break;
                }
                let id = s.add(&next, top, g);
                stats.generated += 1;
                s.nodes[top as usize].succ.push((id, cost));
                if next == goals {
                    goal_node = id;
                } else {
                    open.push(id);
                }
            }
        }
        if goal_node != NONE {
            let best = s.nodes[goal_node as usize].g;
            if improvements.last().is_none_or(|&(_, c)| best < c) {
                improvements.push((t0.elapsed().as_secs_f64(), best));
                if opts.anytime {
                    let configs = s.path_to(goal_node);
                    match refiner.as_mut() {
                        Some(r) => r.reset(&configs),
                        None => refiner = Some(Refiner::new(grid, tables, goals, &configs, opts.seed)),
                    }
                }
            }
        }
    }
    stats.runtime_s = t0.elapsed().as_secs_f64();
    stats.memory_bytes = s.bytes
        + ranking.bytes()
        + refiner.as_ref().map_or(0, Refiner::bytes)
        + s.configs.capacity() as u64 * 4
        + s.index.capacity() as u64 * 4;
    let solved = goal_node != NONE;
    let exhausted = status.is_none() && open.is_empty();
    // (A stalled search proves nothing: its status is a placeholder.)
    let status = if solved { Status::Solved } else { status.unwrap_or(Status::Infeasible) };
    // The refiner's paths where they are cheaper than LaCAM*'s own goal node's.
    // (A refiner exists only once LaCAM* has a goal node.)
    let refined = refiner.filter(|r| r.total() < s.nodes[goal_node as usize].g);
    let (joint_path, search_cost) = match (&refined, solved) {
        (Some(r), _) => (Some(r.configs()), Some(r.total())),
        (None, true) => (Some(s.path_to(goal_node)), Some(s.nodes[goal_node as usize].g)),
        (None, false) => (None, None),
    };
    Ok(Found { status, joint_path, search_cost, optimal: solved && exhausted, stalled, improvements, stats })
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::grid::Grid;

    /// Waits first: from any configuration its first successor is itself.
    struct Stubborn(u64);

    impl Ranking for Stubborn {
        fn rank(&self, _i: usize, _from: Cell, a: usize) -> (u8, u8) {
            (u8::from(a != 0), 0)
        }

        fn patience(&self) -> u64 {
            self.0
        }
    }

    fn run_with(patience: u64) -> Found {
        let grid = Arc::new(Grid::from_ascii(&["......", "......", "......", "......"]).unwrap());
        let inst = Instance::from_cells(grid, vec![0, 5, 18, 23], vec![23, 18, 5, 0]).unwrap();
        let tables = inst.dist_tables();
        run(&inst, &tables, &SolveOptions::default(), &mut Stubborn(patience), Instant::now()).unwrap()
    }

    #[test]
    fn a_search_past_its_rankings_patience_stops_stalled() {
        let found = run_with(u64::MAX);
        assert_eq!((found.status, found.stalled), (Status::Solved, false));
        let stubborn = found.stats.expanded;
        assert!(stubborn > 30, "waits first took {stubborn} generator calls");
        let found = run_with(30);
        assert!(found.stalled && found.joint_path.is_none());
        assert_eq!(found.stats.expanded, 30);
    }
}

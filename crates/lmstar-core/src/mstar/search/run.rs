//! The entry of a search: [`run`] (and [`run_turns`], one search of a race) builds the query
//! context and the top-level planner, runs the query and turns its end into a [`RawOutput`].

use std::time::Instant;

use rustc_hash::FxHashMap;

use super::{Abort, Ctx, Planner, QueryEnd};
use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::Cell;
use crate::instance::Instance;
use crate::mstar::race::Turn;
use crate::mstar::store::CACHED;
use crate::mstar::{SolveOptions, Stats, Status};
use crate::policy::{IndividualPolicy, Policy, PolicyMode, StampMap as CellMap};

/// What [`run`] hands back to [`crate::mstar::solve`].
pub(crate) struct RawOutput {
    pub status: Status,
    /// The joint configurations from t = 0 to the goal (solved runs only).
    pub joint_path: Option<Vec<Vec<Cell>>>,
    /// The top-level goal node's `g`: the sum of loss the search accumulated (solved runs only).
    pub search_cost: Option<u64>,
    /// Per time step of the solution, the agents in the collision set of its node.
    pub coupled: Vec<Vec<u32>>,
    pub stats: Stats,
    /// The search lost a race ([`crate::mstar::race`]) and stopped; its status is then a placeholder.
    pub lost: bool,
    /// In a race: the work done by the end of each of its turns (empty otherwise).
    pub turns: Vec<Work>,
}

/// A search's work by the end of one of its turns in a race ([`crate::mstar::race`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Work {
    pub expanded: u64,
    pub generated: u64,
    /// The memory the search had accounted for ([`SolveOptions::memory_limit`]).
    pub memory_bytes: u64,
}

/// Runs the chosen variant on `instance` with the given per-agent tables and policy.
pub(crate) fn run(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    external: Option<&mut dyn IndividualPolicy>,
) -> Result<RawOutput> {
    run_turns(instance, tables, opts, external, None, Instant::now())
}

/// [`run`] as one search of a race ([`crate::mstar::race`]) when `turn` is given, with its time limit
/// counted from `t0`. A search that loses the race stops and says so ([`RawOutput::lost`]).
pub(in crate::mstar) fn run_turns(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    external: Option<&mut dyn IndividualPolicy>,
    turn: Option<Turn<'_>>,
    t0: Instant,
) -> Result<RawOutput> {
    let grid = instance.grid();
    let n = instance.num_agents();
    // Bounded mode at eps = 1 leaves an external policy no room: the deferred base-policy
    // expansion of every node is keyed at its own f, so a move that leaves a shortest path only
    // adds successors (and the collisions they reveal) next to the base policy's, and the
    // re-ranked shortest moves measured worse than the base policy's own (docs/results.md,
    // "`avoid` follows `paths`"). The search then runs its base policy alone.
    let external = if opts.policy.mode == PolicyMode::Bounded && opts.inflation <= 1.0 { None } else { external };
    let policy = Policy::new(grid, tables, instance.starts(), &opts.policy, external, opts.planner.recursive())?;
    let mut ctx = Ctx {
        grid,
        tables,
        goals: instance.goals(),
        policy,
        recursive: opts.planner.recursive(),
        od: opts.planner.od(),
        eps: opts.inflation,
        cost_bound: opts.cost_bound.unwrap_or(u64::MAX),
        learn: opts.learn_heuristic && opts.inflation == 1.0,
        deadline: opts.time_limit.map(|d| t0 + d),
        node_limit: opts.node_limit.unwrap_or(u64::MAX),
        expansion_limit: opts.expansion_limit.unwrap_or(u64::MAX),
        memory_limit: opts.memory_limit.unwrap_or(u64::MAX),
        memory_used: 0,
        cancel: opts.cancel.as_deref(),
        stats: Stats::default(),
        conflict_counts: vec![0; grid.num_cells()],
        planners: Vec::new(),
        planner_index: FxHashMap::default(),
        occ_old: CellMap::new(grid.num_cells()),
        occ_new: CellMap::new(grid.num_cells()),
        ticks: 0,
        path: Vec::new(),
        bp_stack: Vec::new(),
        bp_preds: Vec::new(),
        turn_left: turn.as_ref().map_or(0, |t| t.slice),
        turn,
        turns: Vec::new(),
    };
    let all: Vec<u32> = (0..n as u32).collect();
    let mut top = Planner::new(all, instance.goals(), !opts.planner.recursive(), true);
    let outcome = ctx.search(&mut top, instance.starts());
    let mut coupled = Vec::new();
    let lost = matches!(outcome, Err(Abort::Lost));
    let (status, joint_path, search_cost) = match outcome {
        Ok(QueryEnd::Goal(end)) | Ok(QueryEnd::Cached(end)) => {
            let mut path = Vec::new();
            Ctx::path_to(&top, end, &mut path);
            coupled = path
                .iter()
                .map(|&x| {
                    let cs = top.store.nodes[x].cset;
                    (0..n as u32).filter(|&j| top.csets.contains(cs, j as usize)).collect()
                })
                .collect();
            let node = &top.store.nodes[end];
            // The top level caches nothing, so `cache_cost` is 0 there.
            let cost = u64::from(node.g) + if node.has(CACHED) { u64::from(node.cache_cost) } else { 0 };
            (Status::Solved, Some(path.iter().map(|&x| top.store.config(x).to_vec()).collect()), Some(cost))
        }
        Ok(QueryEnd::Exhausted) => (Status::Infeasible, None, None),
        Err(Abort::Timeout | Abort::Lost) => (Status::Timeout, None, None),
        Err(Abort::NodeLimit) => (Status::NodeLimit, None, None),
        Err(Abort::ExpansionLimit) => (Status::ExpansionLimit, None, None),
        Err(Abort::MemoryLimit) => (Status::MemoryLimit, None, None),
        Err(Abort::Cancelled) => return Err(CoreError::Cancelled),
        Err(Abort::Error(e)) => return Err(e),
    };
    let mut stats = ctx.stats;
    stats.policy_time_s = ctx.policy.stats.time_s;
    stats.policy_queries = ctx.policy.stats.queries;
    stats.policy_asked = ctx.policy.stats.asked;
    stats.policy_overrides = ctx.policy.stats.overrides;
    stats.conflict_cells =
        ctx.conflict_counts.iter().enumerate().filter(|(_, &c)| c > 0).map(|(i, &c)| (i as Cell, c)).collect();
    stats.memory_bytes = top.bytes() + ctx.planners.iter().flatten().map(|p| p.bytes()).sum::<u64>();
    stats.runtime_s = t0.elapsed().as_secs_f64();
    Ok(RawOutput { status, joint_path, search_cost, coupled, stats, lost, turns: ctx.turns })
}

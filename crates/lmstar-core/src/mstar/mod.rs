//! The M* family: M*, rM*, ODM* and ODrM* (subdimensional expansion).
//!
//! One engine ([`search`], with node expansion in [`expand`] and rM*'s sub-planners in
//! [`subplan`]) runs all four variants: `recursive` selects rM*'s grouped collision sets and
//! sub-planners, `od` selects operator decomposition for the coupled agents. [`solve`] is the one
//! entry point.

mod cset;
mod expand;
mod race;
mod search;
mod store;
mod subplan;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, NO_CELL};
use crate::instance::Instance;
use crate::policy::{BasePolicy, IndividualPolicy, PolicyOptions};
use crate::solution::{self, Costs};
pub use race::{RaceWinner, RACE_SLICE};

/// Which member of the M* family to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlannerKind {
    /// M*: one flat collision set, full joint expansion of its agents.
    MStar,
    /// rM*: disjoint collision-set groups planned by recursive sub-planners.
    RMStar,
    /// ODM*: M* with operator decomposition for the coupled agents.
    ODMStar,
    /// ODrM*: rM* with operator decomposition at the recursion base.
    ODRMStar,
    /// LaCAM*: not of the M* family but run through the same [`solve`]; the engine is
    /// [`crate::lacam`].
    LaCAM,
}

impl PlannerKind {
    /// The M* family's variants, in the order of their names ([`PlannerKind::LaCAM`] is not
    /// one).
    pub const ALL: [PlannerKind; 4] =
        [PlannerKind::MStar, PlannerKind::RMStar, PlannerKind::ODMStar, PlannerKind::ODRMStar];

    /// Parses `mstar`, `rmstar`, `odmstar`, `odrmstar` or `lacam`.
    pub fn from_name(name: &str) -> Result<PlannerKind> {
        match name {
            "mstar" => Ok(PlannerKind::MStar),
            "rmstar" => Ok(PlannerKind::RMStar),
            "odmstar" => Ok(PlannerKind::ODMStar),
            "odrmstar" => Ok(PlannerKind::ODRMStar),
            "lacam" => Ok(PlannerKind::LaCAM),
            other => Err(CoreError::InvalidArgument(format!(
                "unknown planner '{other}' (expected mstar, rmstar, odmstar, odrmstar or lacam)"
            ))),
        }
    }
    /// The planner's name as accepted by [`PlannerKind::from_name`].
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::MStar => "mstar",
            PlannerKind::RMStar => "rmstar",
            PlannerKind::ODMStar => "odmstar",
            PlannerKind::ODRMStar => "odrmstar",
            PlannerKind::LaCAM => "lacam",
        }
    }
    /// Whether the variant is recursive (rM*, ODrM*).
    pub fn recursive(self) -> bool {
        matches!(self, PlannerKind::RMStar | PlannerKind::ODRMStar)
    }
    /// Whether the variant uses operator decomposition (ODM*, ODrM*).
    pub fn od(self) -> bool {
        matches!(self, PlannerKind::ODMStar | PlannerKind::ODRMStar)
    }
}

/// Options of one search.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    /// The variant.
    pub planner: PlannerKind,
    /// The heuristic inflation `eps >= 1` (`f = g + eps * h`).
    pub inflation: f64,
    /// Wall-clock limit; `None` for none.
    pub time_limit: Option<Duration>,
    /// Limit on the number of distinct nodes generated (all sub-planners together); `None` for
    /// none. A node is generated once, however often it is expanded again, so this bounds the
    /// graph's size, not the work: see [`SolveOptions::expansion_limit`].
    pub node_limit: Option<u64>,
    /// Limit on the number of expansions (every one counted, re-expansions after
    /// back-propagation and in later sub-planner queries included, all sub-planners together:
    /// [`Stats::expanded`]); `None` for none. The search stops with
    /// [`Status::ExpansionLimit`] before an expansion that would pass the limit (the
    /// completeness fallback's immediate base-policy re-expansion of a node included), so
    /// `expanded <= expansion_limit`.
    pub expansion_limit: Option<u64>,
    /// Limit on the memory of the search graph in bytes, as [`Stats::memory_bytes`] counts it
    /// (node arenas, hash indexes, back-propagation edges, open lists and collision-set tables
    /// of all planners together); `None` for none. The search checks it before each growth of
    /// a node store or an open list (a new chunk of nodes, a larger hash index or heap) and
    /// stops with [`Status::MemoryLimit`] when the growth would pass the limit, so
    /// `memory_bytes` ends at most a little above the limit (the collision-set tables, which are
    /// small, grow between checks) and at most one growth step below it. The growth itself is
    /// reserved fallibly (`try_reserve`): an allocation the system refuses also ends the search
    /// with [`Status::MemoryLimit`] instead of aborting the process (other, small allocations
    /// are not covered).
    pub memory_limit: Option<u64>,
    /// Set to `true` (from another thread) to stop the search; it then returns
    /// [`CoreError::Cancelled`]. Checked as often as the time limit.
    pub cancel: Option<Arc<AtomicBool>>,
    /// The individual policy's rules: base policy, gate, mode and fallback slack (see
    /// [`crate::policy`]).
    pub policy: PolicyOptions,
    /// Heuristic learning in the recursive variants' sub-planners (rM*, ODrM*), at
    /// `inflation == 1` only: after each sub-query, the `h` of every node it expanded is raised
    /// to the now known optimal cost of the query's root minus the node's `g` (still admissible),
    /// so later queries of the same sub-planner expand fewer nodes. It changes the expanded and
    /// generated counts (and the runtime) but not the cost of the solution, which is optimal at
    /// `inflation == 1` either way; ignored by M* and ODM* and for `inflation > 1`. Default
    /// `true`.
    pub learn_heuristic: bool,
    /// Race the plain planner (`phi_i`, no external policy) against this search, `Some(k)`:
    /// the plain search runs `race_slice` expansions after every `k * race_slice` of this
    /// one, on a second thread but never at the same time, and the first to find a solution
    /// (or prove infeasibility) returns it (see the `race` module, and docs/results.md, "The
    /// race"). A raced run expands at most `(k + 1) / k` times what this search alone needs and
    /// at most `k + 1` times what the plain planner alone needs; both keep the cost bound in
    /// the modes that keep it. The node, expansion and memory limits are split between the two
    /// in the ratio `k : 1`. Ignored where the policy is already the plain one (`phi_i`, no
    /// external policy). `None`: no race.
    pub race: Option<u32>,
    /// The plain search's turn in a race, in expansions (default [`RACE_SLICE`]; `>= 1`).
    pub race_slice: u64,
    /// Run the two searches of a race at once, on two cores, instead of by turns on one
    /// (default `false`). The winner, its solution and the work counted are the serial race's
    /// (the same turns decide); the wall time is about the slower side's time to the winning
    /// turn rather than the sum of both sides' (see the `race` module). Each side has the whole
    /// time limit.
    pub race_parallel: bool,
    /// The seed of LaCAM's random choices (PIBT's tie-breaks, the order of low-level
    /// constraints); the M* family has none and ignores it. Default 0.
    pub seed: u64,
    /// LaCAM only: after the first solution, refine it (LaCAM*) until proven optimal or a limit
    /// ends the search, instead of returning it at once. The M* family ignores it (its anytime
    /// mode is a schedule of searches, run from Python). Default `false`.
    pub anytime: bool,
    /// M* family only: an incumbent's sum of loss. The top-level search drops every node whose
    /// `g + h` reaches it (`h`, the sum of the agents' distances, never overestimates), so it
    /// finds only cheaper solutions; exhausted, it reports [`Status::Infeasible`]: at inflation
    /// 1 (with a policy that keeps the bound) a proof that none is cheaper, the incumbent
    /// optimal. LaCAM ignores it. Default `None`.
    pub cost_bound: Option<u64>,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            planner: PlannerKind::ODRMStar,
            inflation: 1.0,
            time_limit: Some(Duration::from_secs(60)),
            node_limit: None,
            expansion_limit: None,
            memory_limit: None,
            cancel: None,
            policy: PolicyOptions::default(),
            learn_heuristic: true,
            race: None,
            race_slice: RACE_SLICE,
            race_parallel: false,
            seed: 0,
            anytime: false,
            cost_bound: None,
        }
    }
}

/// How a search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// A solution was found.
    Solved,
    /// The time limit ran out.
    Timeout,
    /// The node limit ran out.
    NodeLimit,
    /// The expansion limit ran out.
    ExpansionLimit,
    /// The memory limit was reached (or an allocation of the search graph failed).
    MemoryLimit,
    /// Proven infeasible: the open list was exhausted.
    Infeasible,
}

impl Status {
    /// `solved`, `timeout`, `node_limit`, `expansion_limit`, `memory_limit` or `infeasible`.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::Timeout => "timeout",
            Status::NodeLimit => "node_limit",
            Status::ExpansionLimit => "expansion_limit",
            Status::MemoryLimit => "memory_limit",
            Status::Infeasible => "infeasible",
        }
    }
}

/// Statistics of one search (all sub-planners included).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stats {
    /// Nodes taken off an open list and expanded.
    pub expanded: u64,
    /// Distinct nodes created.
    pub generated: u64,
    /// The size of the largest collision-set group seen at the top level.
    pub max_collision_set: u32,
    /// Conflicts detected between agents that were not yet coupled.
    pub conflicts: u64,
    /// `(cell, count)`: where conflicts were detected, ascending by cell.
    pub conflict_cells: Vec<(Cell, u32)>,
    /// Wall-clock time of the search.
    pub runtime_s: f64,
    /// Time spent inside the external individual policy (the model, for LM*); 0 without one.
    pub policy_time_s: f64,
    /// Agent moves asked of the policy while an external policy was present (0 without one).
    pub policy_queries: u64,
    /// Of those, the agent moves passed to the external policy; the rest were answered by the
    /// base policy (gated out, or a single shortest move in tie-break mode).
    pub policy_asked: u64,
    /// Of those, the answers of the external policy the search could not take as given (a move
    /// into a wall, or off every shortest path in tie-break mode) and replaced (see
    /// [`crate::policy::Answer`]), and the scored answers the collision shield of free mode
    /// replaced.
    pub policy_overrides: u64,
    /// Number of sub-planners created (rM*, ODrM*).
    pub subplanners: u64,
    /// Approximate memory held by the search graph at the end, in bytes: the capacity of the
    /// node arenas, hash indexes, back-propagation edges, open lists and collision-set tables
    /// of all planners (what [`SolveOptions::memory_limit`] bounds).
    pub memory_bytes: u64,
}

/// The result of [`solve`].
#[derive(Clone, Debug)]
pub struct SolveOutput {
    /// How the search ended.
    pub status: Status,
    /// `paths[i]`: agent i's cells from t = 0 to the makespan (empty unless solved).
    pub paths: Vec<Vec<Cell>>,
    /// The costs of the solution (`None` unless solved).
    pub costs: Option<Costs>,
    /// `soc_lb` of the instance (always known).
    pub soc_lb: u64,
    /// The sum of loss the search itself accumulated for its solution: the `g` of the top-level
    /// goal node, not recomputed from `paths` (`None` unless solved), an independent check of
    /// the path extraction and of the cost accounting. At `inflation == 1` it equals
    /// `costs.sum_of_loss`. Above 1 it can exceed it (never fall below it; both stay within the
    /// bound): inflated A* may pop the goal while a cheaper route to one of its ancestors is
    /// known but not yet propagated to the goal, and the returned path follows the improved
    /// parents.
    pub search_cost: Option<u64>,
    /// Per time step of the solution (`paths[i][t]`), the agents in the collision set of the
    /// search node it came from: the agents M* had coupled there (empty unless solved; for the
    /// recursive variants the union of the node's groups).
    pub coupled: Vec<Vec<u32>>,
    /// Search statistics. In a race ([`SolveOptions::race`]) the work (`expanded`,
    /// `generated`, `memory_bytes`, `runtime_s` and the policy's counts) is that of both
    /// searches, the rest the winner's.
    pub stats: Stats,
    /// In a race, which search returned the result: the first to find a solution or prove
    /// infeasibility (`None` without a race, or when both stopped on a limit).
    pub race_winner: Option<RaceWinner>,
    /// `(seconds since the start, sum of loss)` at the first solution and after every
    /// improvement (LaCAM; empty for the M* family).
    pub improvements: Vec<(f64, u64)>,
    /// Whether the search proved its solution optimal in sum of loss by exhausting its search
    /// space (LaCAM*; `false` for the M* family, whose bound follows from the inflation).
    pub proven_optimal: bool,
}

/// Solves `instance` with the chosen M* variant. `policy` is an external individual policy
/// asked about the uncoupled agents under the rules of `opts.policy`; `None` means the base
/// policy alone (`phi_i` by default).
///
/// Running out of time, nodes, expansions or memory, and proven infeasibility, are statuses of
/// the output; errors
/// are reserved for bad options and for a failing policy.
pub fn solve(
    instance: &Instance,
    opts: &SolveOptions,
    policy: Option<&mut dyn IndividualPolicy>,
) -> Result<SolveOutput> {
    solve_with_tables(instance, &instance.dist_tables(), opts, policy)
}

/// [`solve`] with the agents' distance tables already built: `tables[i]` towards agent `i`'s
/// goal, as [`Instance::dist_tables`] builds them, so that a caller whose policy keeps the same
/// tables (a [`crate::policy::learned::LearnedPolicy`] made with
/// [`crate::policy::learned::LearnedPolicy::with_tables`]) builds them once.
///
/// # Errors
/// As [`solve`], and [`CoreError::InvalidArgument`] if there is not one table per agent or a
/// table's goal is not its agent's.
pub fn solve_with_tables(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    policy: Option<&mut dyn IndividualPolicy>,
) -> Result<SolveOutput> {
    if tables.len() != instance.num_agents() {
        return Err(CoreError::InvalidArgument(format!(
            "{} distance tables for {} agents, expected one per agent",
            tables.len(),
            instance.num_agents()
        )));
    }
    if let Some(i) = tables.iter().zip(instance.goals()).position(|(t, &g)| t.goal() != g) {
        return Err(CoreError::InvalidArgument(format!(
            "distance table {i} leads to cell {}, not to agent {i}'s goal {}",
            tables[i].goal(),
            instance.goals()[i]
        )));
    }
    if !(opts.inflation.is_finite() && opts.inflation >= 1.0) {
        return Err(CoreError::InvalidArgument(format!(
            "inflation must be a finite number >= 1, got {}",
            opts.inflation
        )));
    }
    if opts.race == Some(0) || opts.race_slice == 0 {
        return Err(CoreError::InvalidArgument("race and race_slice must be positive (1 or more)".into()));
    }
    if opts.memory_limit == Some(0) || opts.expansion_limit == Some(0) {
        return Err(CoreError::InvalidArgument("memory and expansion limits must be positive".into()));
    }
    if let Some(t) = opts.time_limit {
        if t.is_zero() {
            return Err(CoreError::InvalidArgument("time limit must be positive".into()));
        }
    }
    opts.policy.check()?;
    if opts.planner == PlannerKind::LaCAM {
        return crate::lacam::solve(instance, tables, opts, policy);
    }
    let plain = policy.is_none() && opts.policy.base == BasePolicy::Optimal;
    let (raw, race_winner) = match opts.race {
        Some(k) if !plain => race::run(instance, tables, opts, policy, k)?,
        _ => (search::run(instance, tables, opts, policy)?, None),
    };
    let soc_lb = solution::soc_lb_from_tables(instance, tables);
    let (paths, costs) = match &raw.joint_path {
        Some(configs) => {
            let n = instance.num_agents();
            let paths: Vec<Vec<Cell>> = (0..n).map(|i| configs.iter().map(|c| c[i]).collect()).collect();
            debug_assert!(paths.iter().all(|p| p.iter().all(|&c| c != NO_CELL)));
            let costs = solution::costs(instance, &paths);
            (paths, Some(costs))
        }
        None => (Vec::new(), None),
    };
    Ok(SolveOutput {
        status: raw.status,
        paths,
        costs,
        soc_lb,
        search_cost: raw.search_cost,
        coupled: raw.coupled,
        stats: raw.stats,
        race_winner,
        improvements: Vec::new(),
        proven_optimal: false,
    })
}

//! LaCAM* (Okumura, AAAI 2023 and IJCAI 2023): search over configurations with PIBT as the
//! configuration generator, for hundreds to thousands of agents.
//!
//! - [`search`]: the high-level depth-first search, each node with its lazily grown tree of
//!   low-level constraints (complete: an exhausted search proves the instance infeasible), and
//!   LaCAM*'s refinement after the first solution (prune at the incumbent, relax `g` and parents
//!   through the known graph) that makes it eventually optimal in sum of loss;
//! - [`pibt`]: PIBT with the swap technique, its candidates ordered by a [`pibt::Ranking`]: the
//!   distance to the goal with a seeded tie-break (plain LaCAM), the `paths` policy's move first,
//!   or a policy's answers (`avoid`, the learned model, a callable), see [`order`];
//! - [`spread`]: anytime with the distance order, each agent's preferred path (meeting the
//!   others' least) ranked first;
//! - [`refine`]: anytime, the large-neighbourhood search over the incumbent.
//!
//! It runs through [`crate::mstar::solve`] with [`crate::PlannerKind::LaCAM`] and returns the
//! same [`SolveOutput`]: `expanded` counts configuration-generator calls (high-level visits),
//! `generated` distinct configurations. [`SolveOptions::anytime`] `false` returns the first
//! solution; `true` refines it until proven optimal or a limit ends the search, and the output
//! lists every improvement.

mod order;
mod pibt;
mod refine;
mod search;
mod spread;

use std::time::Instant;

use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::Cell;
use crate::instance::Instance;
use crate::mstar::{SolveOptions, SolveOutput};
use crate::policy::paths::Paths;
use crate::policy::{BasePolicy, IndividualPolicy, PolicyMode};
use crate::solution;
use order::{AvoidPolicy, PathsOrder, PolicyOrder};
use pibt::{DistanceOrder, Ranking};
use spread::{Spread, SpreadPolicy};

/// The spread pre-pass may take this part of the time limit at most (its first round ends
/// when past it, with no spread; the later ones are skipped).
const SPREAD_SHARE: u32 = 4;

/// A ranking that needs no preparation, borrowed.
struct Fixed<'a>(&'a dyn Ranking);

impl Ranking for Fixed<'_> {
    #[inline]
    fn rank(&self, i: usize, from: Cell, a: usize) -> (u8, u8) {
        self.0.rank(i, from, a)
    }
}

/// The spread pre-pass for anytime LaCAM\* ([`spread`]), its paths with or without waits:
/// within [`SPREAD_SHARE`] of the time limit from `from`, and where its table takes at most a
/// quarter of the memory limit; stopped by a cancel.
fn spread(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    from: Instant,
    waits: bool,
) -> Option<Spread> {
    let deadline = opts.time_limit.map(|d| from + d / SPREAD_SHARE);
    let cancel = opts.cancel.clone();
    let late = move || {
        deadline.is_some_and(|d| Instant::now() >= d)
            || cancel.as_ref().is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
    };
    let max_bytes = opts.memory_limit.map(|l| l / 4);
    Spread::plan(instance.grid(), tables, instance.starts(), instance.goals(), waits, max_bytes, &late)
}

/// The search with the spread's paths first in PIBT's order, stopped (stalled) past `patience`
/// generator calls without a solution.
fn with_spread(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    spread: Spread,
    patience: u64,
    t0: Instant,
) -> Result<search::Found> {
    let mut sp = SpreadPolicy(spread);
    let mut order =
        PolicyOrder::new(instance.grid(), instance.goals(), &DistanceOrder, &mut sp, PolicyMode::Free, None)?;
    order.patience = patience;
    search::run(instance, tables, opts, &mut order, t0)
}

/// Anytime LaCAM\* with the spread: paths without waits first; where the search stalls with
/// them ([`Spread::patience`]), again from the start with paths that may wait (or the distance
/// order where that spread does not fit), the counts and limits going on.
fn spread_search(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    spread: Spread,
    t0: Instant,
) -> Result<search::Found> {
    let patience = spread.patience();
    let first = with_spread(instance, tables, opts, spread, patience, t0)?;
    if !first.stalled {
        return Ok(first);
    }
    let mut rest = opts.clone();
    rest.expansion_limit = opts.expansion_limit.map(|l| l.saturating_sub(first.stats.expanded));
    rest.node_limit = opts.node_limit.map(|l| l.saturating_sub(first.stats.generated));
    let mut again = match self::spread(instance, tables, &rest, Instant::now(), true) {
        Some(waiting) => with_spread(instance, tables, &rest, waiting, u64::MAX, t0)?,
        None => search::run(instance, tables, &rest, &mut Fixed(&DistanceOrder), t0)?,
    };
    again.stats.expanded += first.stats.expanded;
    again.stats.generated += first.stats.generated;
    Ok(again)
}

/// Solves `instance` with LaCAM (see the module documentation). `tables[i]` leads to agent `i`'s
/// goal (checked by the caller).
///
/// # Errors
/// [`CoreError::InvalidArgument`] for an inflation other than 1, an external policy over the
/// `avoid` base policy, or bounded mode; [`CoreError::Cancelled`] when cancelled; the external policy's
/// errors.
pub(crate) fn solve(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    policy: Option<&mut dyn IndividualPolicy>,
) -> Result<SolveOutput> {
    if opts.inflation != 1.0 {
        return Err(CoreError::InvalidArgument(format!(
            "lacam has no inflation (got {}): its first solution carries no bound, and anytime refines it \
             until proven optimal",
            opts.inflation
        )));
    }
    let t0 = Instant::now();
    let grid = instance.grid();
    let paths;
    let base: &dyn Ranking = match opts.policy.base {
        BasePolicy::Optimal => &DistanceOrder,
        BasePolicy::Paths => {
            paths = PathsOrder { grid, paths: Paths::plan(grid, tables, instance.starts()), tables };
            &paths
        }
        BasePolicy::Avoid if policy.is_some() => {
            return Err(CoreError::InvalidArgument(
                "lacam takes an external policy over the distance order or 'paths', not over 'avoid'".into(),
            ))
        }
        BasePolicy::Avoid => &DistanceOrder,
    };
    // Anytime LaCAM* with the distance order starts from the spread pre-pass where it fits.
    let spread = (opts.anytime && opts.policy.base == BasePolicy::Optimal && policy.is_none())
        .then(|| spread(instance, tables, opts, t0, false))
        .flatten();
    let found = match policy {
        None if let Some(spread) = spread => spread_search(instance, tables, opts, spread, t0)?,
        None if opts.policy.base == BasePolicy::Avoid => {
            let mut avoid = AvoidPolicy::new(grid, tables, instance.starts(), opts.policy.avoid_horizon);
            let mut order = PolicyOrder::new(grid, instance.goals(), base, &mut avoid, PolicyMode::Free, None)?;
            search::run(instance, tables, opts, &mut order, t0)?
        }
        None => search::run(instance, tables, opts, &mut Fixed(base), t0)?,
        Some(p) => {
            let mut order =
                PolicyOrder::new(grid, instance.goals(), base, p, opts.policy.mode, opts.policy.gate_radius)?;
            let mut found = search::run(instance, tables, opts, &mut order, t0)?;
            let ps = order.stats;
            (found.stats.policy_queries, found.stats.policy_asked) = (ps.queries, ps.asked);
            (found.stats.policy_overrides, found.stats.policy_time_s) = (ps.overrides, ps.time_s);
            found
        }
    };
    let n = instance.num_agents();
    let (paths, costs) = match &found.joint_path {
        Some(configs) => {
            let paths: Vec<Vec<Cell>> = (0..n).map(|i| configs.iter().map(|c| c[i]).collect()).collect();
            let costs = solution::costs(instance, &paths);
            (paths, Some(costs))
        }
        None => (Vec::new(), None),
    };
    Ok(SolveOutput {
        status: found.status,
        paths,
        costs,
        soc_lb: solution::soc_lb_from_tables(instance, tables),
        search_cost: found.search_cost,
        coupled: Vec::new(),
        stats: found.stats,
        race_winner: None,
        improvements: found.improvements,
        proven_optimal: found.optimal,
    })
}

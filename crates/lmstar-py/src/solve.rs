//! `solve`: one M*-family search from Python, with the GIL released around it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use lmstar_core::dist::DistTable;
use lmstar_core::policy::{
    BasePolicy, IndividualPolicy, PolicyMode, PolicyOptions, DEFAULT_AVOID_HORIZON, DEFAULT_FALLBACK_SLACK,
    MAX_AVOID_HORIZON,
};
use lmstar_core::{Instance, PlannerKind, SolveOptions, SolveOutput};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert::{grid_from_py, pairs_from_py, paths_to_py, row_col};
use crate::errors::{invalid, Result};
use crate::learned::NativeModel;
use crate::policy::PyPolicy;
use lmstar_core::policy::learned::{LearnedPolicy, LearnedStats};

/// Builds a validated instance from Python values (`(row, col)` coordinates).
pub fn instance_from_py(
    grid: &Bound<'_, PyAny>,
    starts: &Bound<'_, PyAny>,
    goals: &Bound<'_, PyAny>,
) -> Result<Instance> {
    let grid = Arc::new(grid_from_py(grid, "grid")?);
    let starts = pairs_from_py(starts, "starts")?;
    let goals = pairs_from_py(goals, "goals")?;
    Ok(Instance::new(grid, &starts, &goals)?)
}

/// The time limit in seconds (`None`: no limit) as a duration.
pub fn time_limit_from(seconds: Option<f64>) -> Result<Option<Duration>> {
    match seconds {
        None => Ok(None),
        Some(s) if s.is_finite() && s > 0.0 => {
            Duration::try_from_secs_f64(s).map(Some).map_err(|_| invalid(format!("time_limit {s} is too large")))
        }
        Some(s) => Err(invalid(format!("time_limit must be a positive number of seconds or None, got {s}"))),
    }
}

/// A count limit such as `node_limit` (`None`: no limit); `name` is the argument's name.
pub fn limit_from(limit: Option<&Bound<'_, PyAny>>, name: &str) -> Result<Option<u64>> {
    let Some(obj) = limit.filter(|o| !o.is_none()) else { return Ok(None) };
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(invalid(format!("{name} must be a positive integer or None, got a bool")));
    }
    let value: i128 = obj.extract().map_err(|_| {
        invalid(format!(
            "{name} must be a positive integer or None, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })?;
    if value <= 0 || value > u64::MAX as i128 {
        return Err(invalid(format!("{name} must be a positive integer or None, got {value}")));
    }
    Ok(Some(value as u64))
}

/// The node limit (`None`: no limit).
pub fn node_limit_from(limit: Option<&Bound<'_, PyAny>>) -> Result<Option<u64>> {
    limit_from(limit, "node_limit")
}

fn output_to_py<'py>(
    py: Python<'py>,
    inst: &Instance,
    out: &SolveOutput,
    opts: &SolveOptions,
    learned: Option<LearnedStats>,
) -> Result<Bound<'py, PyDict>> {
    let grid = inst.grid();
    let d = PyDict::new(py);
    d.set_item("status", out.status.as_str())?;
    d.set_item("paths", paths_to_py(py, grid, &out.paths)?)?;
    let costs = out.costs.as_ref();
    d.set_item("soc", costs.map(|c| c.soc))?;
    d.set_item("sum_of_loss", costs.map(|c| c.sum_of_loss))?;
    d.set_item("makespan", costs.map(|c| c.makespan))?;
    d.set_item("soc_lb", out.soc_lb)?;
    d.set_item("search_cost", out.search_cost)?;
    d.set_item("coupled", &out.coupled)?;
    let s = &out.stats;
    d.set_item("runtime_s", s.runtime_s)?;
    d.set_item("expanded", s.expanded)?;
    d.set_item("generated", s.generated)?;
    d.set_item("max_collision_set", s.max_collision_set)?;
    d.set_item("conflicts", s.conflicts)?;
    let cells = s
        .conflict_cells
        .iter()
        .map(|&(c, n)| {
            let (r, col) = row_col(grid, c);
            PyTuple::new(py, [r, col, n as i64])
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("conflict_cells", PyList::new(py, cells)?)?;
    d.set_item("policy_time_s", s.policy_time_s)?;
    d.set_item("policy_queries", s.policy_queries)?;
    d.set_item("policy_asked", s.policy_asked)?;
    d.set_item("policy_overrides", s.policy_overrides)?;
    d.set_item("subplanners", s.subplanners)?;
    d.set_item("memory_bytes", s.memory_bytes)?;
    d.set_item("planner", opts.planner.name())?;
    d.set_item("inflation", opts.inflation)?;
    d.set_item("race_winner", out.race_winner.map(|w| w.as_str()))?;
    d.set_item("engine_improvements", &out.improvements)?;
    d.set_item("proven_optimal", out.proven_optimal)?;
    if let Some(l) = learned {
        d.set_item("predictions", l.predictions)?;
        d.set_item("cache_hits", l.cache_hits)?;
        d.set_item("model_time_s", l.model_s)?;
    }
    Ok(d)
}

/// One search's settings, read from the attributes of `lmstar.Search` (the Python caller passes
/// it with the planner resolved, `time_limit` `None` for none and `memory_limit` in bytes).
#[derive(FromPyObject)]
pub struct SearchArgs<'py> {
    planner: String,
    inflation: f64,
    time_limit: Option<f64>,
    node_limit: Option<Bound<'py, PyAny>>,
    expansion_limit: Option<Bound<'py, PyAny>>,
    memory_limit: Option<Bound<'py, PyAny>>,
    anytime: bool,
    seed: u64,
}

/// The policy rules, read from the attributes of `lmstar.PolicyOptions` (the Python caller
/// passes them resolved; `None` is the core's default): lmstar-core's `PolicyOptions` and the
/// M* family's race and heuristic learning.
#[derive(FromPyObject)]
pub struct RuleArgs {
    base_policy: Option<String>,
    policy_mode: Option<String>,
    gate_radius: Option<i64>,
    fallback_slack: Option<f64>,
    phi_prior: Option<f64>,
    avoid_horizon: Option<i64>,
    race: Option<i64>,
    race_parallel: bool,
    learn_heuristic: bool,
}

impl RuleArgs {
    /// lmstar-core's policy options, checked.
    fn policy_options(&self) -> Result<PolicyOptions> {
        let gate_radius = match self.gate_radius {
            None => None,
            Some(r) => Some(
                u32::try_from(r)
                    .map_err(|_| invalid(format!("gate_radius must be a positive integer or None, got {r}")))?,
            ),
        };
        let opts = PolicyOptions {
            base: BasePolicy::from_name(self.base_policy.as_deref().unwrap_or("optimal"))?,
            mode: PolicyMode::from_name(self.policy_mode.as_deref().unwrap_or("free"))?,
            gate_radius,
            fallback_slack: self.fallback_slack.unwrap_or(DEFAULT_FALLBACK_SLACK),
            avoid_horizon: match self.avoid_horizon {
                None => DEFAULT_AVOID_HORIZON,
                Some(h) => u32::try_from(h)
                    .map_err(|_| invalid(format!("avoid_horizon must be 1..={MAX_AVOID_HORIZON}, got {h}")))?,
            },
        };
        opts.check()?;
        Ok(opts)
    }

    /// `SolveOptions::race`: `None` or 0 is no race.
    fn race(&self) -> Result<Option<u32>> {
        match self.race {
            None | Some(0) => Ok(None),
            Some(k) => u32::try_from(k)
                .map(Some)
                .map_err(|_| invalid(format!("race must be a non-negative integer or None, got {k}"))),
        }
    }
}

/// Solves a MAPF instance with an M*-family planner or LaCAM*.
///
/// `grid` is an `(H, W)` bool array indexed `grid[row, col]` (True = free); `starts` and
/// `goals` are `(N, 2)` integer arrays or sequences of `(row, col)`. `search` carries the
/// planner, inflation, limits, anytime and seed ([`SearchArgs`]); `rules` the policy rules
/// ([`RuleArgs`]). `policy` is `None` (the base policy alone) or a callable
/// `policy(agents, positions, need)`, see `lmstar._lmstar.solve`'s stub; `model` a
/// `NativeModel` (the learned policy run in the core; `rules.fallback_slack` `None` is then the
/// learned policy's own: infinity, 20 in bounded mode). Returns a dict of the result, whose
/// `search_cost` is the sum of loss accumulated by the search (the goal node's `g`, `None`
/// unless solved); running out of time, nodes, expansions or memory is a status, not an error.
/// `memory_limit` counts bytes of the search graph, as `memory_bytes` does. `cost_bound`: the
/// M* family finds only solutions of a smaller sum of loss (`SolveOptions::cost_bound`).
#[pyfunction]
#[pyo3(signature = (grid, starts, goals, search, rules, policy=None, model=None, cost_bound=None))]
#[allow(clippy::too_many_arguments)]
pub fn solve<'py>(
    grid: &Bound<'py, PyAny>,
    starts: &Bound<'py, PyAny>,
    goals: &Bound<'py, PyAny>,
    search: SearchArgs<'py>,
    rules: RuleArgs,
    policy: Option<&Bound<'py, PyAny>>,
    model: Option<PyRef<'py, NativeModel>>,
    cost_bound: Option<u64>,
) -> Result<Bound<'py, PyDict>> {
    let py = grid.py();
    let inflation = search.inflation;
    let opts = SolveOptions {
        planner: PlannerKind::from_name(&search.planner)?,
        inflation,
        time_limit: time_limit_from(search.time_limit)?,
        node_limit: node_limit_from(search.node_limit.as_ref())?,
        expansion_limit: limit_from(search.expansion_limit.as_ref(), "expansion_limit")?,
        memory_limit: limit_from(search.memory_limit.as_ref(), "memory_limit")?,
        cancel: Some(Arc::new(AtomicBool::new(false))),
        policy: rules.policy_options()?,
        learn_heuristic: rules.learn_heuristic,
        race_slice: lmstar_core::mstar::RACE_SLICE,
        race_parallel: rules.race_parallel,
        seed: search.seed,
        anytime: search.anytime,
        race: rules.race()?,
        cost_bound,
    };
    let phi_prior = rules.phi_prior.unwrap_or(0.0);
    let fallback_slack = rules.fallback_slack;
    if !(inflation.is_finite() && inflation >= 1.0) {
        return Err(invalid(format!("inflation must be a finite number >= 1, got {inflation}")));
    }
    let inst = instance_from_py(grid, starts, goals)?;
    let mut py_policy = match policy.filter(|p| !p.is_none()) {
        None => None,
        Some(p) if p.is_callable() => Some(PyPolicy::new(p.clone().unbind(), inst.grid_arc().clone())?),
        Some(p) => {
            let ty = p.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            return Err(invalid(format!("policy must be None or a callable, got {ty}")));
        }
    };
    if let Some(model) = model {
        if py_policy.is_some() {
            return Err(invalid("give either a policy callable or a model, not both"));
        }
        if !(phi_prior.is_finite() && phi_prior >= 0.0) {
            return Err(invalid(format!("phi_prior must be a finite number >= 0, got {phi_prior}")));
        }
        let model = model.inner.clone();
        // One set of distance tables, for the search and the policy.
        let tables: Arc<[DistTable]> = inst.dist_tables().into();
        let mut learned = LearnedPolicy::with_tables(&model, inst.grid_arc().clone(), tables.clone(), phi_prior as f32);
        if let Some(slack) = fallback_slack {
            learned = learned.with_fallback_slack(slack);
        }
        let result = run_interruptibly(py, &inst, &tables, &opts, Some(&mut learned));
        return output_to_py(py, &inst, &result?, &opts, Some(learned.stats));
    }
    let result = run_interruptibly(
        py,
        &inst,
        &inst.dist_tables(),
        &opts,
        py_policy.as_mut().map(|p| p as &mut (dyn IndividualPolicy + Send)),
    );
    if let Some(raised) = py_policy.as_mut().and_then(PyPolicy::take_raised) {
        return Err(raised.into());
    }
    output_to_py(py, &inst, &result?, &opts, None)
}

/// The pairwise lower bound on the optimal sum of loss (lmstar-core's `bound`): a dict of
/// `value`, `soc_lb`, `candidates` (pairs whose `phi_i` paths meet), `solved`, `matched`,
/// `pairs_value` (the bound before the pairs grew into groups), `groups` (groups of three or more
/// agents), `infeasible` and `complete`. `time_limit` (seconds, `None`: none) bounds the pairs' searches; pairs not
/// solved in time add nothing, and the value stays a bound. Runs without the GIL.
#[pyfunction]
#[pyo3(signature = (grid, starts, goals, time_limit=None))]
pub fn lower_bound<'py>(
    grid: &Bound<'py, PyAny>,
    starts: &Bound<'py, PyAny>,
    goals: &Bound<'py, PyAny>,
    time_limit: Option<f64>,
) -> Result<Bound<'py, PyDict>> {
    let py = grid.py();
    let inst = instance_from_py(grid, starts, goals)?;
    let deadline = time_limit_from(time_limit)?.map(|d| std::time::Instant::now() + d);
    let tables = inst.dist_tables();
    let lb = py.detach(|| lmstar_core::bound::pairwise_lower_bound(&inst, &tables, deadline, None))?;
    let d = PyDict::new(py);
    d.set_item("value", lb.value)?;
    d.set_item("soc_lb", lb.soc_lb)?;
    d.set_item("candidates", lb.candidates)?;
    d.set_item("solved", lb.solved)?;
    d.set_item("matched", lb.matched)?;
    d.set_item("pairs_value", lb.pairs_value)?;
    d.set_item("groups", lb.groups)?;
    d.set_item("complete", lb.complete)?;
    d.set_item("infeasible", lb.infeasible)?;
    Ok(d)
}

/// The search thread's stack in bytes (reserved, not committed: pages are touched as used).
const SEARCH_STACK: usize = 512 << 20;

/// Runs the search on a worker thread while this thread waits without the GIL and checks for
/// signals every 50 ms: Ctrl-C cancels the search (through `opts.cancel`) and raises
/// `KeyboardInterrupt` instead of waiting for the time limit. `tables`: the agents' distance
/// tables (`Instance::dist_tables`), shared with the caller's policy where it keeps them.
fn run_interruptibly(
    py: Python<'_>,
    inst: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    policy: Option<&mut (dyn IndividualPolicy + Send)>,
) -> Result<SolveOutput> {
    let done = (Mutex::new(false), Condvar::new());
    std::thread::scope(|scope| {
        // A large stack: PIBT (LaCAM's generator) recurses once per pushed agent.
        let worker = std::thread::Builder::new().stack_size(SEARCH_STACK).spawn_scoped(scope, || {
            let p = policy.map(|p| p as &mut dyn IndividualPolicy);
            let out = lmstar_core::solve_with_tables(inst, tables, opts, p);
            *done.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
            done.1.notify_all();
            out
        });
        let worker = match worker {
            Ok(w) => w,
            Err(e) => {
                return Err(crate::errors::Error::Py(pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "could not start the search thread: {e}"
                ))))
            }
        };
        loop {
            let finished = py.detach(|| {
                let guard = done.0.lock().unwrap_or_else(|e| e.into_inner());
                let (guard, _) = done
                    .1
                    .wait_timeout_while(guard, Duration::from_millis(50), |d| !*d)
                    .unwrap_or_else(|e| e.into_inner());
                *guard
            });
            if finished {
                break;
            }
            if let Err(interrupt) = py.check_signals() {
                if let Some(c) = &opts.cancel {
                    c.store(true, Ordering::Relaxed);
                }
                // The worker stops at its next limit check; its result is dropped.
                let _ = py.detach(|| worker.join());
                return Err(interrupt.into());
            }
        }
        match py.detach(|| worker.join()) {
            Ok(out) => Ok(out?),
            Err(_) => Err(crate::errors::Error::Py(pyo3::exceptions::PyRuntimeError::new_err(
                "lmstar internal error: the search thread panicked (please report this)",
            ))),
        }
    })
}

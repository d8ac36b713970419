//! A Python callable as the individual policy of the uncoupled agents.
//!
//! The callable is `policy(agents, positions, need) -> actions`:
//! - `agents`: `int64 (n,)` global agent ids of the (sub)planner asking, ascending;
//! - `positions`: `int64 (n, 2)` `(row, col)` of those agents;
//! - `need`: `int64 (k,)` indices into `agents` of the agents that need an action;
//!
//! and returns either `(k,)` integer actions (`0 wait, 1 up, 2 down, 3 left, 4 right`) or
//! `(k, 5)` scores, one column per action. The core's policy rules (lmstar-core's `policy`
//! module) then apply: with scores the highest-scored allowed action is taken (ties go to the
//! lower action index; every score must be finite); in tie-break mode only shortest moves are
//! allowed. An integer action that is blocked, leaves the map or (in tie-break mode) leaves every
//! shortest path is replaced by the base policy's move; every replacement is counted in
//! `policy_overrides`.
//!
//! The GIL is held only for the call. An exception raised by the callable is stored and the
//! search is stopped with [`CoreError::Policy`]; the binding then re-raises the original
//! exception.

use std::sync::Arc;

use lmstar_core::grid::Cell;
use lmstar_core::policy::{Answer, IndividualPolicy, PolicyMode};
use lmstar_core::{CoreError, Grid};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyUntypedArray};
use pyo3::prelude::*;

use crate::convert::{describe, ints_to_py, pairs_to_py, row_col};

/// The number of actions (`0 wait, 1 up, 2 down, 3 left, 4 right`).
const NUM_ACTIONS: usize = 5;

/// Why one call of the callable failed.
enum Failure {
    /// The callable (or numpy on its output) raised: re-raise this exception unchanged.
    Raised(PyErr),
    /// It returned something unusable.
    Unusable(String),
}

impl From<PyErr> for Failure {
    fn from(e: PyErr) -> Self {
        Failure::Raised(e)
    }
}

/// A Python callable implementing [`IndividualPolicy`].
pub struct PyPolicy {
    callable: Py<PyAny>,
    grid: Arc<Grid>,
    raised: Option<PyErr>,
    slack: Option<f64>,
}

impl PyPolicy {
    /// Wraps `callable` for a search on `grid`. A `fallback_slack` attribute of the callable
    /// overrides the search's fallback slack: a number >= 0, or `None` for infinity (the base
    /// policy only once the open list is empty).
    pub fn new(callable: Py<PyAny>, grid: Arc<Grid>) -> crate::errors::Result<Self> {
        let slack = Python::attach(|py| -> crate::errors::Result<Option<f64>> {
            let obj = callable.bind(py);
            match obj.getattr("fallback_slack") {
                Err(_) => Ok(None),
                Ok(v) if v.is_none() => Ok(Some(f64::INFINITY)),
                Ok(v) => match v.extract::<f64>() {
                    Ok(x) if x >= 0.0 && !x.is_nan() => Ok(Some(x)),
                    _ => Err(crate::errors::invalid(format!(
                        "the policy's fallback_slack must be a number >= 0, got {v}"
                    ))),
                },
            }
        })?;
        Ok(PyPolicy { callable, grid, raised: None, slack })
    }

    /// The exception the callable raised, if the search was stopped by one.
    pub fn take_raised(&mut self) -> Option<PyErr> {
        self.raised.take()
    }

    fn call(
        &self,
        py: Python<'_>,
        agents: &[u32],
        config: &[Cell],
        need: &[u32],
        out: &mut [Answer],
    ) -> Result<(), Failure> {
        let k = need.len();
        let ids = ints_to_py(py, agents.iter().map(|&a| a as i64).collect());
        let positions: Vec<(i64, i64)> = config.iter().map(|&c| row_col(&self.grid, c)).collect();
        let positions =
            pairs_to_py(py, &positions).map_err(|_| Failure::Unusable("could not build positions".into()))?;
        let need_arr = ints_to_py(py, need.iter().map(|&j| j as i64).collect());
        let result = self.callable.bind(py).call1((ids, positions, need_arr))?;
        let arr = match result.cast::<PyUntypedArray>() {
            Ok(a) => a.clone(),
            Err(_) => py
                .import("numpy")?
                .call_method1("asarray", (&result,))
                .and_then(|a| Ok(a.cast_into::<PyUntypedArray>()?))
                .map_err(|_| {
                    Failure::Unusable(format!("the policy returned a {} that is not array-like", type_name(&result)))
                })?,
        };
        let expected =
            format!("expected ({k},) integer actions (0 wait, 1 up, 2 down, 3 left, 4 right) or ({k}, 5) scores");
        let kind = arr.dtype().kind();
        match arr.shape() {
            [n] if *n == k && matches!(kind, b'i' | b'u' | b'f') => {
                let values = arr.call_method1("astype", (numpy::dtype::<f64>(py),))?;
                let values = values
                    .cast::<PyArray1<f64>>()
                    .map_err(|_| Failure::Unusable(format!("the policy returned {}; {expected}", describe(&arr))))?
                    .to_vec()
                    .map_err(|_| Failure::Unusable("the policy's actions are not contiguous".into()))?;
                for (j, (&v, o)) in values.iter().zip(out.iter_mut()).enumerate() {
                    if !(v.fract() == 0.0 && (0.0..NUM_ACTIONS as f64).contains(&v)) {
                        return Err(Failure::Unusable(format!(
                            "the policy returned action {v} for agent {} (need[{j}]); actions are integers 0..4 (0 wait, 1 up, 2 down, 3 left, 4 right)",
                            agents[need[j] as usize]
                        )));
                    }
                    *o = Answer::Action(v as u8);
                }
                Ok(())
            }
            [n, NUM_ACTIONS] if *n == k && matches!(kind, b'i' | b'u' | b'f' | b'b') => {
                let scores = arr.call_method1("astype", (numpy::dtype::<f64>(py),))?;
                let scores = scores
                    .cast::<PyArray2<f64>>()
                    .map_err(|_| Failure::Unusable(format!("the policy returned {}; {expected}", describe(&arr))))?
                    .to_owned_array();
                for (row, o) in scores.rows().into_iter().zip(out.iter_mut()) {
                    let mut answer = [f32::NAN; NUM_ACTIONS];
                    for (x, &v) in answer.iter_mut().zip(row.iter()) {
                        *x = v as f32;
                    }
                    *o = Answer::Scores(answer);
                }
                Ok(())
            }
            _ => Err(Failure::Unusable(format!("the policy returned {}; {expected}", describe(&arr)))),
        }
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

impl IndividualPolicy for PyPolicy {
    fn fallback_slack(&self, _mode: PolicyMode) -> Option<f64> {
        self.slack
    }

    fn answer(&mut self, agents: &[u32], config: &[Cell], need: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        if need.is_empty() {
            return Ok(());
        }
        if self.raised.is_some() {
            return Err(CoreError::Policy("the policy callable raised an exception".into()));
        }
        Python::attach(|py| match self.call(py, agents, config, need, out) {
            Ok(()) => Ok(()),
            Err(Failure::Raised(e)) => {
                self.raised = Some(e);
                Err(CoreError::Policy("the policy callable raised an exception".into()))
            }
            Err(Failure::Unusable(msg)) => Err(CoreError::Policy(msg)),
        })
    }
}

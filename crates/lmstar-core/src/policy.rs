//! The individual-policy abstraction.
//!
//! M* moves every agent that is not in a collision set along its *individual policy*. With
//! [`OptimalPolicy`] that is `phi_i`, the BFS-optimal next cell; LM* plugs a learned model in
//! through the same trait. A policy answers for a whole batch of agents at once, and may fail
//! (a Python model can raise); the search then stops and returns the error.

use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::Cell;

/// Chooses the next cell of agents that are not coupled.
pub trait IndividualPolicy {
    /// `agents` are the global agent ids of the (sub)planner asking, ascending; `config` holds
    /// their current cells (same order). For every `k`, write into `out[k]` the next cell of
    /// local agent `need[k]` (an index into `agents`/`config`): its current cell or a free
    /// 4-neighbour. `out.len() == need.len()`.
    fn next_cells(&mut self, agents: &[u32], config: &[Cell], need: &[u32], out: &mut [Cell]) -> Result<()>;

    /// Whether the search should time the calls (the time is reported as `policy_time_s`).
    fn timed(&self) -> bool {
        true
    }

    /// How far the search follows this policy before it also tries `phi_i`. Where the policy's
    /// moves differ from `phi_i`, the node's `phi_i` expansion is deferred with the key
    /// `f + slack`: `0` explores `phi_i` alongside the policy (the search then covers M*'s
    /// nodes as they become best), infinity only once the open list is empty. Any value keeps
    /// the search complete. Default: infinity.
    fn fallback_slack(&self) -> f64 {
        f64::INFINITY
    }
}

/// The individual optimal policy `phi_i` of every agent (section 2 of the spec).
#[derive(Clone, Debug)]
pub struct OptimalPolicy<'a> {
    tables: &'a [DistTable],
}

impl<'a> OptimalPolicy<'a> {
    /// A policy over one distance table per global agent id.
    pub fn new(tables: &'a [DistTable]) -> Self {
        OptimalPolicy { tables }
    }
}

impl IndividualPolicy for OptimalPolicy<'_> {
    fn next_cells(&mut self, agents: &[u32], config: &[Cell], need: &[u32], out: &mut [Cell]) -> Result<()> {
        for (o, &j) in out.iter_mut().zip(need) {
            let j = j as usize;
            *o = self.tables[agents[j] as usize].phi(config[j]);
        }
        Ok(())
    }

    fn timed(&self) -> bool {
        false
    }
}

//! PLACEHOLDER (being written): the independent solution validator and costs.
use crate::dist::DistTable;
use crate::grid::Cell;
use crate::instance::Instance;

/// Costs of a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Costs {
    /// Sum of loss (the M* objective).
    pub sum_of_loss: u64,
    /// Sum of costs (MovingAI).
    pub soc: u64,
    /// Makespan.
    pub makespan: u64,
    /// Sum of individual shortest-path lengths.
    pub soc_lb: u64,
}

/// Costs of `paths` (placeholder).
pub fn costs(_instance: &Instance, _paths: &[Vec<Cell>]) -> Costs {
    Costs::default()
}

/// soc_lb from precomputed tables.
pub fn soc_lb_from_tables(instance: &Instance, tables: &[DistTable]) -> u64 {
    instance.starts().iter().zip(tables).map(|(&s, t)| t.dist(s) as u64).sum()
}

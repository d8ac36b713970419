//! PLACEHOLDER: the search engine is being written.
use super::{SolveOptions, Stats, Status};
use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::Cell;
use crate::instance::Instance;
use crate::policy::IndividualPolicy;

pub(crate) struct RawOutput {
    pub status: Status,
    pub joint_path: Option<Vec<Vec<Cell>>>,
    pub stats: Stats,
}

pub(crate) fn run(_i: &Instance, _t: &[DistTable], _o: &SolveOptions, _p: &mut dyn IndividualPolicy) -> Result<RawOutput> {
    Ok(RawOutput { status: Status::Infeasible, joint_path: None, stats: Stats::default() })
}

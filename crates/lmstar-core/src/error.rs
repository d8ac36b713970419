//! The one error type of the core crate.
//!
//! Bad input is an error; running out of time or nodes, or an instance that is proven
//! infeasible, is a [`crate::mstar::Status`] of a result, never an error.

use std::fmt;
use std::path::PathBuf;

use crate::grid::Cell;

/// Everything that can go wrong in `lmstar-core`.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A file (map, scenario, result) could not be parsed. `line` is 1-based; shown as
    /// `path:line: msg`, or `path: msg` when `line` is 0 (a problem of the whole file, such as a
    /// missing key).
    #[error("{}{}: {}", .path.display(), line_suffix(*.line), .msg)]
    Parse {
        /// The file, or `<string>` when parsing from memory.
        path: PathBuf,
        /// 1-based line number of the problem (0 when it concerns the whole file).
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// An instance (map + starts + goals) is not a valid MAPF instance.
    #[error("invalid instance: {0}")]
    InvalidInstance(#[from] InstanceError),
    /// An argument (inflation, limits, sizes, ...) is out of range.
    #[error("{0}")]
    InvalidArgument(String),
    /// An individual policy (for instance a learned model) failed or returned an illegal move.
    #[error("{0}")]
    Policy(String),
    /// The search was stopped through [`crate::mstar::SolveOptions::cancel`].
    #[error("the search was cancelled")]
    Cancelled,
    /// An I/O error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// `:line` of a parse error, nothing for line 0 (the whole file).
fn line_suffix(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}")
    }
}

impl CoreError {
    /// Shorthand for a parse error.
    pub fn parse(path: impl Into<PathBuf>, line: usize, msg: impl Into<String>) -> Self {
        CoreError::Parse { path: path.into(), line, msg: msg.into() }
    }
}

/// Which end of an agent's path a cell is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Endpoint {
    /// The start.
    Start,
    /// The goal.
    Goal,
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Endpoint::Start => "start",
            Endpoint::Goal => "goal",
        })
    }
}

/// What makes an instance invalid ([`CoreError::InvalidInstance`]): which check failed, for
/// which agent and where. Rows and columns are the instance's `(row, col)` coordinates.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InstanceError {
    /// No agents.
    #[error("an instance needs at least one agent")]
    NoAgents,
    /// Different numbers of starts and goals.
    #[error("{starts} starts but {goals} goals")]
    CountMismatch {
        /// Number of starts.
        starts: usize,
        /// Number of goals.
        goals: usize,
    },
    /// A `(row, col)` start or goal outside the map.
    #[error("agent {agent}: {end} (row {row}, col {col}) is outside the {height}x{width} map")]
    OutsideMap {
        /// The agent.
        agent: usize,
        /// Its start or its goal.
        end: Endpoint,
        /// The given row.
        row: i64,
        /// The given column.
        col: i64,
        /// The map's height.
        height: usize,
        /// The map's width.
        width: usize,
    },
    /// A `(row, col)` start or goal on a blocked cell.
    #[error("agent {agent}: {end} (row {row}, col {col}) is a blocked cell")]
    Blocked {
        /// The agent.
        agent: usize,
        /// Its start or its goal.
        end: Endpoint,
        /// The row.
        row: i64,
        /// The column.
        col: i64,
    },
    /// A start or goal given as a cell index that is outside the map or blocked.
    #[error("agent {agent}: {end} cell {cell} is outside the map or blocked")]
    BadCell {
        /// The agent.
        agent: usize,
        /// Its start or its goal.
        end: Endpoint,
        /// The dense cell index.
        cell: Cell,
    },
    /// Two agents share a start or a goal.
    #[error("agents {first} and {second} have the same {end} (row {row}, col {col})")]
    Shared {
        /// The lower agent.
        first: usize,
        /// The higher agent.
        second: usize,
        /// Whether they share a start or a goal.
        end: Endpoint,
        /// The row of the shared cell.
        row: usize,
        /// The column of the shared cell.
        col: usize,
    },
    /// An agent's goal is not in the connected component of its start.
    #[error(
        "agent {agent}: goal (row {}, col {}) is unreachable from start (row {}, col {})",
        goal.0, goal.1, start.0, start.1
    )]
    Unreachable {
        /// The agent.
        agent: usize,
        /// `(row, col)` of its start.
        start: (usize, usize),
        /// `(row, col)` of its goal.
        goal: (usize, usize),
    },
}

/// `Result` with [`CoreError`].
pub type Result<T, E = CoreError> = std::result::Result<T, E>;

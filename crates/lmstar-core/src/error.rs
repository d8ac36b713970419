//! The one error type of the core crate.
//!
//! Bad input is an error; running out of time or nodes, or an instance that is proven
//! infeasible, is a [`crate::mstar::Status`] of a result, never an error.

use std::path::PathBuf;

/// Everything that can go wrong in `lmstar-core`.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A file (map, scenario, result) could not be parsed. `line` is 1-based.
    #[error("{path}:{line}: {msg}")]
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
    InvalidInstance(String),
    /// An argument (inflation, limits, sizes, ...) is out of range.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// An individual policy (for instance a learned model) failed or returned an illegal move.
    #[error("policy error: {0}")]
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

impl CoreError {
    /// Shorthand for a parse error.
    pub fn parse(path: impl Into<PathBuf>, line: usize, msg: impl Into<String>) -> Self {
        CoreError::Parse { path: path.into(), line, msg: msg.into() }
    }
}

/// `Result` with [`CoreError`].
pub type Result<T, E = CoreError> = std::result::Result<T, E>;

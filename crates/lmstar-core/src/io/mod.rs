//! MovingAI `.map` / `.scen` files and the LaCAM-style `result.txt`.
//!
//! **Coordinates.** Inside the crate cells are `(row, col)`. MovingAI and LaCAM files write
//! `x = col, y = row`. This module is the only place where that conversion happens: every
//! `(row, col)` field below is converted on reading and writing, and every message about a file
//! names the file's own `x`/`y` (with the `(row, col)` next to it).
//!
//! Parsing errors are [`CoreError::Parse`] with the file and the 1-based line (0 when the
//! problem concerns the whole file); unreadable files are [`CoreError::Io`]. All three kinds of
//! file accept CRLF line ends. The `write_*_file` functions are atomic: they write a temporary
//! file next to the target and rename it over the target.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{CoreError, Result};

mod map;
mod result;
mod scen;

pub use map::{parse_map, read_map, write_map, write_map_file};
pub use result::{parse_result, read_result, write_result, write_result_file, Improvement, ResultFile};
pub use scen::{parse_scen, read_scen, scen_instance, scen_map_mismatch, write_scen, write_scen_file, ScenEntry};

// ---------------------------------------------------------------------------------------------
// Helpers

/// The lines of `text` with their 1-based numbers, without line ends (`\n` or `\r\n`).
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines().enumerate().map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

/// Reads a whole text file, with [`CoreError::Io`] for unreadable files and a parse error for
/// text that is not UTF-8.
fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| CoreError::Io { path: path.to_path_buf(), source })?;
    String::from_utf8(bytes).map_err(|e| {
        let line = 1 + e.as_bytes()[..e.utf8_error().valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        CoreError::parse(path, line, "the file is not valid UTF-8 text")
    })
}

/// Writes `contents` to `path` atomically: a temporary file in the same folder, then a rename.
fn write_atomic(path: &Path, contents: &str) -> Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let io_err = |source| CoreError::Io { path: path.to_path_buf(), source };
    let name = path.file_name().ok_or_else(|| {
        io_err(std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path does not name a file"))
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.{}.tmp", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    let tmp: PathBuf = path.with_file_name(tmp_name);
    if let Err(e) = std::fs::write(&tmp, contents) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(e));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(e));
    }
    Ok(())
}

/// Parses a non-negative integer field, with a message naming the field.
fn parse_uint<T: std::str::FromStr>(path: &Path, line: usize, what: &str, s: &str) -> Result<T> {
    s.trim()
        .parse::<T>()
        .map_err(|_| CoreError::parse(path, line, format!("{what} must be a non-negative integer, got '{}'", s.trim())))
}

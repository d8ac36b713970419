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

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid};
use crate::instance::{components, Instance};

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

// ---------------------------------------------------------------------------------------------
// .map

/// Whether a MovingAI terrain character is passable: `.` `G` `S` free, `@` `O` `T` `W`
/// blocked, anything else unknown (`None`).
fn terrain(ch: char) -> Option<bool> {
    match ch {
        '.' | 'G' | 'S' => Some(true),
        '@' | 'O' | 'T' | 'W' => Some(false),
        _ => None,
    }
}

/// Parses a MovingAI `.map` file held in `text`; `path` is only used in error messages.
///
/// Format: a header of `type <word>` (any word, usually `octile`), `height H`, `width W` in any
/// order, then a line `map`, then exactly `H` rows of exactly `W` characters. `.` `G` `S` are
/// free, `@` `O` `T` `W` are blocked. Row `y` of the file, character `x`, is cell
/// `(row y, col x)` of the grid. Blank lines in the header and after the rows are ignored.
///
/// # Errors
/// [`CoreError::Parse`] naming the 1-based line: a missing, repeated, unknown or malformed
/// header line, a missing `map` line, an unknown character (with its 1-based column), a row of
/// the wrong length, too few or too many rows, or a size the grid cannot hold.
pub fn parse_map(text: &str, path: &Path) -> Result<Grid> {
    let err = |line: usize, msg: String| CoreError::parse(path, line, msg);
    let mut lines = numbered_lines(text);
    // The line of the `type` header, and `(value, line)` of `height` and `width`.
    let mut ty: Option<usize> = None;
    let mut height: Option<(usize, usize)> = None;
    let mut width: Option<(usize, usize)> = None;
    let mut map_line = None;
    let mut last_line = 0;
    for (no, line) in lines.by_ref() {
        last_line = no;
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        let value = words.next();
        let extra = words.next();
        let key_lc = key.to_ascii_lowercase();
        if key_lc == "map" {
            if value.is_some() {
                return Err(err(no, format!("unexpected text after 'map': '{}'", line.trim())));
            }
            map_line = Some(no);
            break;
        }
        if extra.is_some() {
            return Err(err(no, format!("malformed header line '{}' (expected '<key> <value>')", line.trim())));
        }
        match key_lc.as_str() {
            "type" | "height" | "width" => {}
            _ => {
                return Err(err(
                    no,
                    format!("unknown header line '{}' (expected 'type', 'height', 'width' or 'map')", line.trim()),
                ))
            }
        }
        let Some(value) = value else {
            return Err(err(no, format!("header line '{key}' has no value")));
        };
        let seen = match key_lc.as_str() {
            "type" => ty.replace(no),
            "height" | "width" => {
                let n: usize = value
                    .parse()
                    .ok()
                    .filter(|&n| n > 0)
                    .ok_or_else(|| err(no, format!("{key_lc} must be a positive integer, got '{value}'")))?;
                let slot = if key_lc == "height" { &mut height } else { &mut width };
                slot.replace((n, no)).map(|(_, l)| l)
            }
            _ => unreachable!(),
        };
        if let Some(prev) = seen {
            return Err(err(no, format!("header line '{key_lc}' repeated (first on line {prev})")));
        }
    }
    let Some(map_no) = map_line else {
        return Err(err(last_line + 1, "missing 'map' line (the end of the header)".into()));
    };
    if ty.is_none() {
        return Err(err(map_no, "the header has no 'type' line (expected 'type octile')".into()));
    }
    let Some((h, _)) = height else {
        return Err(err(map_no, "the header has no 'height' line".into()));
    };
    let Some((w, _)) = width else {
        return Err(err(map_no, "the header has no 'width' line".into()));
    };
    if !matches!(h.checked_mul(w), Some(c) if c < crate::grid::MAX_CELLS) {
        return Err(err(map_no, format!("a {h}x{w} map is too large (at most {} cells)", crate::grid::MAX_CELLS - 1)));
    }
    let mut free = Vec::with_capacity((h * w).min(1 << 20));
    let mut rows = 0;
    let mut last = map_no;
    for (no, line) in lines {
        last = no;
        if rows == h {
            if line.trim().is_empty() {
                continue;
            }
            return Err(err(no, format!("too many rows: the header says height {h}, but there is more after row {h}")));
        }
        let mut len = 0;
        for (col, ch) in line.chars().enumerate() {
            len += 1;
            if len > w {
                break;
            }
            match terrain(ch) {
                Some(f) => free.push(f),
                None => {
                    return Err(err(
                        no,
                        format!(
                            "unknown terrain character {ch:?} at column {} (x = {col}); expected one of . G S @ O T W",
                            col + 1
                        ),
                    ))
                }
            }
        }
        if len != w {
            let len = line.chars().count();
            return Err(err(no, format!("map row {} (y = {rows}) has {len} characters, expected width {w}", rows + 1)));
        }
        rows += 1;
    }
    if rows < h {
        return Err(err(last + 1, format!("too few rows: the header says height {h}, found {rows}")));
    }
    Grid::new(h, w, free).map_err(|e| err(map_no, e.to_string()))
}

/// Reads a MovingAI `.map` file (see [`parse_map`]; file `x` = col, `y` = row).
///
/// # Errors
/// [`CoreError::Io`] if the file cannot be read, [`CoreError::Parse`] as in [`parse_map`].
pub fn read_map(path: impl AsRef<Path>) -> Result<Grid> {
    let path = path.as_ref();
    parse_map(&read_text(path)?, path)
}

/// The MovingAI text of `grid`: `type octile`, `height`, `width`, `map`, then one line per row
/// (row `r` of the grid is line `y = r`, col `c` is character `x = c`), `.` free and `@` blocked.
pub fn write_map(grid: &Grid) -> String {
    let (h, w) = (grid.height(), grid.width());
    let mut s = String::with_capacity(40 + h * (w + 1));
    let _ = write!(s, "type octile\nheight {h}\nwidth {w}\nmap\n");
    for row in grid.free_mask().chunks(w) {
        s.extend(row.iter().map(|&f| if f { '.' } else { '@' }));
        s.push('\n');
    }
    s
}

/// Writes [`write_map`]'s text to `path` atomically (temporary file, then rename).
///
/// # Errors
/// [`CoreError::Io`] naming `path`.
pub fn write_map_file(grid: &Grid, path: impl AsRef<Path>) -> Result<()> {
    write_atomic(path.as_ref(), &write_map(grid))
}

// ---------------------------------------------------------------------------------------------
// .scen

/// One line of a MovingAI `.scen` file. `start` and `goal` are `(row, col)`: the file's
/// `start_x`/`goal_x` are the columns and `start_y`/`goal_y` the rows.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenEntry {
    /// The bucket (MovingAI groups entries by optimal length).
    pub bucket: u32,
    /// The map file name as written in the scenario.
    pub map: String,
    /// Width of the map the entry was made for.
    pub width: usize,
    /// Height of the map the entry was made for.
    pub height: usize,
    /// Start `(row, col)` (the file's `(start_y, start_x)`).
    pub start: (usize, usize),
    /// Goal `(row, col)` (the file's `(goal_y, goal_x)`).
    pub goal: (usize, usize),
    /// The optimal length written in the file (MovingAI: octile distance; ours: the 4-connected
    /// BFS distance, see [`write_scen`]).
    pub optimal_length: f64,
}

/// The names of the nine scenario fields, in file order.
const SCEN_FIELDS: [&str; 9] =
    ["bucket", "map", "width", "height", "start_x", "start_y", "goal_x", "goal_y", "optimal_length"];

/// Parses a MovingAI `.scen` file held in `text`; `path` is only used in error messages.
///
/// Format: a first line `version 1` (or `version 1.0`), then one entry per line with nine
/// tab-separated fields `bucket map width height start_x start_y goal_x goal_y optimal_length`
/// (lines without a tab are split on whitespace). `x` is the column and `y` the row: the entry's
/// `start` is `(start_y, start_x)` as `(row, col)`. Blank lines are skipped.
///
/// # Errors
/// [`CoreError::Parse`] naming the 1-based line: a missing or unsupported version line, a wrong
/// number of fields, a malformed number, or a start/goal outside the entry's own width/height.
pub fn parse_scen(text: &str, path: &Path) -> Result<Vec<ScenEntry>> {
    let err = |line: usize, msg: String| CoreError::parse(path, line, msg);
    let mut lines = numbered_lines(text);
    match lines.next() {
        None => return Err(err(1, "empty scenario file (expected a first line 'version 1')".into())),
        Some((no, line)) => {
            let words: Vec<&str> = line.split_whitespace().collect();
            match words.as_slice() {
                ["version", "1" | "1.0"] => {}
                ["version", v] => {
                    return Err(err(no, format!("unsupported scenario version '{v}' (expected 'version 1')")))
                }
                _ => return Err(err(no, format!("the first line must be 'version 1', got '{}'", line.trim()))),
            }
        }
    }
    let mut entries = Vec::new();
    for (no, line) in lines {
        let line = line.trim_end();
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = if line.contains('\t') {
            line.split('\t').map(str::trim).collect()
        } else {
            line.split_whitespace().collect()
        };
        if fields.len() != 9 {
            return Err(err(no, format!("expected 9 fields ({}), found {}", SCEN_FIELDS.join(", "), fields.len())));
        }
        let u = |k: usize| parse_uint::<usize>(path, no, SCEN_FIELDS[k], fields[k]);
        let bucket = parse_uint::<u32>(path, no, "bucket", fields[0])?;
        let (width, height) = (u(2)?, u(3)?);
        let (sx, sy, gx, gy) = (u(4)?, u(5)?, u(6)?, u(7)?);
        let optimal_length: f64 = fields[8]
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| err(no, format!("optimal_length must be a non-negative number, got '{}'", fields[8])))?;
        for (role, x, y) in [("start", sx, sy), ("goal", gx, gy)] {
            if x >= width || y >= height {
                return Err(err(
                    no,
                    format!("{role} x={x} y={y} is outside the entry's own {width}x{height} (width x height) map"),
                ));
            }
        }
        entries.push(ScenEntry {
            bucket,
            map: fields[1].to_string(),
            width,
            height,
            start: (sy, sx),
            goal: (gy, gx),
            optimal_length,
        });
    }
    Ok(entries)
}

/// Reads a MovingAI `.scen` file (see [`parse_scen`]; file `x` = col, `y` = row).
///
/// # Errors
/// [`CoreError::Io`] if the file cannot be read, [`CoreError::Parse`] as in [`parse_scen`].
pub fn read_scen(path: impl AsRef<Path>) -> Result<Vec<ScenEntry>> {
    let path = path.as_ref();
    parse_scen(&read_text(path)?, path)
}

/// The MovingAI text of `entries`: `version 1`, then one tab-separated line per entry, with the
/// `(row, col)` start and goal written as `start_x = col`, `start_y = row` (same for the goal)
/// and `optimal_length` with 8 decimals.
///
/// The function writes `optimal_length` as given; callers that make scenarios for lmstar should
/// set it to the 4-connected BFS distance from start to goal (MovingAI's own files hold the
/// octile distance, which nothing in lmstar uses).
pub fn write_scen(entries: &[ScenEntry]) -> String {
    let mut s = String::from("version 1\n");
    for e in entries {
        let _ = writeln!(
            s,
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.8}",
            e.bucket, e.map, e.width, e.height, e.start.1, e.start.0, e.goal.1, e.goal.0, e.optimal_length
        );
    }
    s
}

/// Writes [`write_scen`]'s text to `path` atomically (temporary file, then rename).
///
/// # Errors
/// [`CoreError::Io`] naming `path`.
pub fn write_scen_file(entries: &[ScenEntry], path: impl AsRef<Path>) -> Result<()> {
    write_atomic(path.as_ref(), &write_scen(entries))
}

/// The file name of a path written in a scenario (after the last `/` or `\\`).
fn base_name(name: &str) -> &str {
    name.rsplit(['/', '\\']).next().unwrap_or(name)
}

/// The first of the first `k` entries whose map (its file name, compared case-sensitively) is
/// not `map_path`'s file name: `(entry index, the entry's map as written)`; `None` when they
/// all match. MovingAI scenarios name their map in the second field; a scenario made for
/// another map of the same size would otherwise load without complaint.
pub fn scen_map_mismatch(entries: &[ScenEntry], k: usize, map_path: &Path) -> Option<(usize, String)> {
    let file = map_path.file_name()?.to_string_lossy();
    entries.iter().take(k).enumerate().find(|(_, e)| base_name(&e.map) != file).map(|(i, e)| (i, e.map.clone()))
}

/// The instance made of the first `k` entries of a scenario on `grid` (agent `i` is entry `i`,
/// with start `(row, col) = (start_y, start_x)` and goal `(goal_y, goal_x)`).
///
/// Error messages name `scen_path` and the scenario line of the offending agent, counted as
/// `agent index + 2` (the `version` line is line 1 and MovingAI files have one entry per line;
/// blank lines before an entry would shift the count).
///
/// # Errors
/// - [`CoreError::InvalidArgument`] if `k == 0` or `k` exceeds the number of entries;
/// - [`CoreError::Parse`] (file `scen_path`, the agent's line) if an entry's width/height differ
///   from the map's, or a start/goal is off the map or blocked, two agents share a start or a
///   goal, or a goal is unreachable from its start.
pub fn scen_instance(grid: Arc<Grid>, entries: &[ScenEntry], k: usize, scen_path: &Path) -> Result<Instance> {
    if k == 0 {
        return Err(CoreError::InvalidArgument(format!(
            "{}: the number of agents must be at least 1",
            scen_path.display()
        )));
    }
    if k > entries.len() {
        return Err(CoreError::InvalidArgument(format!(
            "{}: scenario has only {} agents, asked for {k}",
            scen_path.display(),
            entries.len()
        )));
    }
    let line_of = |i: usize| i + 2;
    let err = |i: usize, msg: String| CoreError::parse(scen_path, line_of(i), format!("agent {i}: {msg}"));
    let xy = |(r, c): (usize, usize)| format!("x={c} y={r} (row {r}, col {c})");
    let (h, w) = (grid.height(), grid.width());
    let comp = components(&grid);
    let mut start_owner = vec![usize::MAX; grid.num_cells()];
    let mut goal_owner = vec![usize::MAX; grid.num_cells()];
    let mut starts: Vec<Cell> = Vec::with_capacity(k);
    let mut goals: Vec<Cell> = Vec::with_capacity(k);
    for (i, e) in entries[..k].iter().enumerate() {
        if (e.width, e.height) != (w, h) {
            return Err(err(
                i,
                format!(
                    "the entry is for a map of width {} and height {}, but the map is width {w}, height {h}",
                    e.width, e.height
                ),
            ));
        }
        let cell_of = |role: &str, rc: (usize, usize), owner: &mut Vec<usize>| -> Result<Cell> {
            if rc.0 >= h || rc.1 >= w {
                return Err(err(i, format!("{role} {} is outside the {w}x{h} (width x height) map", xy(rc))));
            }
            let c = (rc.0 * w + rc.1) as Cell;
            if !grid.is_free(c) {
                return Err(err(i, format!("{role} {} is a blocked cell", xy(rc))));
            }
            let prev = owner[c as usize];
            if prev != usize::MAX {
                return Err(err(
                    i,
                    format!("{role} {} is also the {role} of agent {prev} (line {})", xy(rc), line_of(prev)),
                ));
            }
            owner[c as usize] = i;
            Ok(c)
        };
        let s = cell_of("start", e.start, &mut start_owner)?;
        let g = cell_of("goal", e.goal, &mut goal_owner)?;
        if comp[s as usize] != comp[g as usize] {
            return Err(err(i, format!("goal {} is unreachable from start {}", xy(e.goal), xy(e.start))));
        }
        starts.push(s);
        goals.push(g);
    }
    Instance::from_cells(grid, starts, goals).map_err(|e| CoreError::parse(scen_path, 0, e.to_string()))
}

// ---------------------------------------------------------------------------------------------
// result.txt

/// A LaCAM-style `result.txt` (the format mapf-visualizer reads). All cells are `(row, col)`;
/// the file writes them as `(x,y)` = `(col,row)`.
///
/// Only `agents` and the solution are required of a file that is read: the other solvers that
/// write this format do not all write every key, and the costs are recomputed from the paths
/// by the validator anyway. `None` is a key the file does not have (and is not written).
#[derive(Clone, Debug, PartialEq)]
pub struct ResultFile {
    /// The map file (as the caller wants it written, usually the file name).
    pub map_file: Option<String>,
    /// Number of agents.
    pub agents: usize,
    /// The solver's name.
    pub solver: Option<String>,
    /// Whether a solution was found (read: the file's `solved=`, or whether it has solution
    /// lines when it has no `solved=`).
    pub solved: bool,
    /// Sum of costs.
    pub soc: Option<u64>,
    /// Sum of individual shortest-path lengths.
    pub soc_lb: Option<u64>,
    /// Makespan.
    pub makespan: Option<u64>,
    /// Sum of loss.
    pub sum_of_loss: Option<u64>,
    /// Computation time in milliseconds.
    pub comp_time_ms: Option<f64>,
    /// Starts, `(row, col)` (read: the file's `starts=`, or the first solution line).
    pub starts: Vec<(usize, usize)>,
    /// Goals, `(row, col)` (read: the file's `goals=`, or the last solution line).
    pub goals: Vec<(usize, usize)>,
    /// `solution[t][agent]`: the agent's `(row, col)` at time `t` (empty when unsolved).
    pub solution: Vec<Vec<(usize, usize)>>,
}

impl ResultFile {
    /// Builds the result of `paths` on `instance`. `paths[i]` is agent `i`'s dense cells
    /// (`row * width + col`), possibly of different lengths (an agent stays on its last cell);
    /// empty `paths` means unsolved. The solution is written up to the longest path, the costs
    /// come from [`crate::solution::costs`] and `soc_lb` from the instance's BFS distances.
    ///
    /// # Panics
    /// If `paths` is not empty but has a different number of paths than agents, or an empty path.
    pub fn from_paths(
        instance: &Instance,
        map_file: impl Into<String>,
        solver: impl Into<String>,
        paths: &[Vec<Cell>],
        comp_time_ms: f64,
    ) -> ResultFile {
        let grid = instance.grid();
        let rc = |c: Cell| grid.row_col(c);
        let solved = !paths.is_empty();
        let costs = if solved {
            assert_eq!(paths.len(), instance.num_agents(), "ResultFile::from_paths: one path per agent");
            assert!(paths.iter().all(|p| !p.is_empty()), "ResultFile::from_paths: empty path");
            crate::solution::costs(instance, paths)
        } else {
            crate::solution::Costs { soc_lb: crate::solution::soc_lb(instance), ..Default::default() }
        };
        let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
        let solution = (0..horizon).map(|t| paths.iter().map(|p| rc(p[t.min(p.len() - 1)])).collect()).collect();
        ResultFile {
            map_file: Some(map_file.into()),
            agents: instance.num_agents(),
            solver: Some(solver.into()),
            solved,
            soc: Some(costs.soc),
            soc_lb: Some(costs.soc_lb),
            makespan: Some(costs.makespan),
            sum_of_loss: Some(costs.sum_of_loss),
            comp_time_ms: Some(comp_time_ms),
            starts: instance.starts().iter().map(|&c| rc(c)).collect(),
            goals: instance.goals().iter().map(|&c| rc(c)).collect(),
            solution,
        }
    }
}

/// Appends `(x,y),` for each `(row, col)`: x = col, y = row.
fn push_xy_list(s: &mut String, cells: &[(usize, usize)]) {
    for &(r, c) in cells {
        let _ = write!(s, "({c},{r}),");
    }
}

/// The text of a result file: `agents=`, `map_file=`, `solver=`, `solved=` (1/0), `soc=`,
/// `soc_lb=`, `makespan=`, `sum_of_loss=`, `comp_time=` (milliseconds), `starts=`, `goals=`,
/// `solution=`, then one line `t:(x,y),(x,y),...,` per time step. Every `(row, col)` is written
/// `(x,y)` = `(col,row)`, each pair followed by a comma, as LaCAM writes it. Keys whose value is
/// `None` are left out.
pub fn write_result(r: &ResultFile) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "agents={}", r.agents);
    if let Some(m) = &r.map_file {
        let _ = writeln!(s, "map_file={m}");
    }
    if let Some(solver) = &r.solver {
        let _ = writeln!(s, "solver={solver}");
    }
    let _ = writeln!(s, "solved={}", u8::from(r.solved));
    for (key, value) in [("soc", r.soc), ("soc_lb", r.soc_lb), ("makespan", r.makespan), ("sum_of_loss", r.sum_of_loss)]
    {
        if let Some(v) = value {
            let _ = writeln!(s, "{key}={v}");
        }
    }
    if let Some(t) = r.comp_time_ms {
        let _ = writeln!(s, "comp_time={t:.3}");
    }
    s.push_str("starts=");
    push_xy_list(&mut s, &r.starts);
    s.push_str("\ngoals=");
    push_xy_list(&mut s, &r.goals);
    s.push_str("\nsolution=\n");
    for (t, config) in r.solution.iter().enumerate() {
        let _ = write!(s, "{t}:");
        push_xy_list(&mut s, config);
        s.push('\n');
    }
    s
}

/// Writes [`write_result`]'s text to `path` atomically (temporary file, then rename).
///
/// # Errors
/// [`CoreError::Io`] naming `path`.
pub fn write_result_file(r: &ResultFile, path: impl AsRef<Path>) -> Result<()> {
    write_atomic(path.as_ref(), &write_result(r))
}

/// Parses `(x,y),(x,y),...` (a trailing comma allowed) into `(row, col)` = `(y, x)` pairs.
fn parse_xy_list(s: &str) -> std::result::Result<Vec<(usize, usize)>, String> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        let pos = s.len() - rest.len() + 1;
        let inner = rest
            .strip_prefix('(')
            .and_then(|r| r.split_once(')'))
            .ok_or_else(|| format!("malformed coordinate list at character {pos}: expected '(x,y)'"))?;
        let (pair, after) = inner;
        let (x, y) = pair
            .split_once(',')
            .and_then(|(x, y)| Some((x.trim().parse::<usize>().ok()?, y.trim().parse::<usize>().ok()?)))
            .ok_or_else(|| format!("malformed coordinate pair '({pair})' at character {pos}"))?;
        out.push((y, x));
        rest = after.trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
    }
    Ok(out)
}

/// Parses a result file (see [`write_result`]; `(x,y)` is read as `(row, col) = (y, x)`).
///
/// Unknown keys (LaCAM writes more, e.g. `makespan_lb`, `seed`) are ignored. `path` is only used
/// in error messages. Required: `agents=` and `solution=` (with its lines, none when unsolved);
/// `starts=` / `goals=` default to the first / last solution line (required when there is no
/// solution), `solved=` to whether there are solution lines, and every other key is optional
/// (`None` when absent).
///
/// # Errors
/// [`CoreError::Parse`] naming the (1-based) line of a malformed line or value, a `starts`/`goals`/
/// solution line whose number of agents differs from `agents`, or solution lines out of order;
/// line 0 (shown as `path: msg`) for a missing key.
pub fn parse_result(text: &str, path: &Path) -> Result<ResultFile> {
    let err = |line: usize, msg: String| CoreError::parse(path, line, msg);
    let mut agents: Option<usize> = None;
    let mut map_file = None;
    let mut solver = None;
    let mut solved = None;
    let (mut soc, mut soc_lb, mut makespan, mut sum_of_loss) = (None, None, None, None);
    let mut comp_time_ms = None;
    // Coordinate lists with the line they came from.
    type Listed = (Vec<(usize, usize)>, usize);
    let mut starts: Option<Listed> = None;
    let mut goals: Option<Listed> = None;
    let mut solution: Vec<Listed> = Vec::new();
    let mut in_solution = false;
    for (no, line) in numbered_lines(text) {
        if line.trim().is_empty() {
            continue;
        }
        if in_solution {
            let (t, list) = line
                .split_once(':')
                .ok_or_else(|| err(no, format!("malformed solution line '{line}' (expected 't:(x,y),...')")))?;
            let t: usize = t
                .trim()
                .parse()
                .map_err(|_| err(no, format!("malformed time step '{}' in solution line", t.trim())))?;
            if t != solution.len() {
                return Err(err(no, format!("solution line for t = {t}, expected t = {}", solution.len())));
            }
            solution.push((parse_xy_list(list).map_err(|m| err(no, m))?, no));
            continue;
        }
        let (key, value) =
            line.split_once('=').ok_or_else(|| err(no, format!("malformed line '{line}' (expected 'key=value')")))?;
        let (key, value) = (key.trim(), value.trim());
        let num = |v: &str| -> Result<u64> { parse_uint(path, no, key, v) };
        match key {
            "agents" => agents = Some(parse_uint::<usize>(path, no, key, value)?),
            "map_file" => map_file = Some(value.to_string()),
            "solver" => solver = Some(value.to_string()),
            "solved" => {
                solved = Some(match value {
                    "1" | "true" => true,
                    "0" | "false" => false,
                    _ => return Err(err(no, format!("solved must be 1 or 0, got '{value}'"))),
                })
            }
            "soc" => soc = Some(num(value)?),
            "soc_lb" => soc_lb = Some(num(value)?),
            "makespan" => makespan = Some(num(value)?),
            "sum_of_loss" => sum_of_loss = Some(num(value)?),
            "comp_time" => {
                comp_time_ms =
                    Some(value.parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0).ok_or_else(|| {
                        err(no, format!("comp_time must be a non-negative number of milliseconds, got '{value}'"))
                    })?)
            }
            "starts" => starts = Some((parse_xy_list(value).map_err(|m| err(no, m))?, no)),
            "goals" => goals = Some((parse_xy_list(value).map_err(|m| err(no, m))?, no)),
            "solution" => {
                if !value.is_empty() {
                    return Err(err(no, format!("unexpected text after 'solution=': '{value}'")));
                }
                in_solution = true;
            }
            _ => {} // unknown keys are ignored
        }
    }
    let missing = |k: &str| err(0, format!("missing '{k}=' line"));
    let agents = agents.ok_or_else(|| missing("agents"))?;
    let check = |what: &str, list: &[(usize, usize)], no: usize| -> Result<()> {
        if list.len() != agents {
            return Err(err(no, format!("{what} has {} agents, but agents={agents}", list.len())));
        }
        Ok(())
    };
    if !in_solution {
        return Err(missing("solution"));
    }
    for (t, (config, no)) in solution.iter().enumerate() {
        check(&format!("the solution line for t = {t}"), config, *no)?;
    }
    let ends = |what: &str, given: Option<Listed>, from_solution: Option<&Listed>| -> Result<Vec<(usize, usize)>> {
        match given {
            Some((list, no)) => {
                check(what, &list, no)?;
                Ok(list)
            }
            None => from_solution
                .map(|(c, _)| c.clone())
                .ok_or_else(|| err(0, format!("missing '{what}=' line (needed when there is no solution)"))),
        }
    };
    let starts = ends("starts", starts, solution.first())?;
    let goals = ends("goals", goals, solution.last())?;
    Ok(ResultFile {
        map_file,
        agents,
        solver,
        solved: solved.unwrap_or(!solution.is_empty()),
        soc,
        soc_lb,
        makespan,
        sum_of_loss,
        comp_time_ms,
        starts,
        goals,
        solution: solution.into_iter().map(|(c, _)| c).collect(),
    })
}

/// Reads a result file (see [`parse_result`]; `(x,y)` is `(row, col) = (y, x)`).
///
/// # Errors
/// [`CoreError::Io`] if the file cannot be read, [`CoreError::Parse`] as in [`parse_result`].
pub fn read_result(path: impl AsRef<Path>) -> Result<ResultFile> {
    let path = path.as_ref();
    parse_result(&read_text(path)?, path)
}

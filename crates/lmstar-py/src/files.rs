//! MovingAI `.map` / `.scen` files and the LaCAM-style `result.txt`.
//!
//! Everything returned here is `(row, col)`: the files' `x` is the column and `y` the row,
//! converted by the core at the file boundary.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use lmstar_core::grid::Cell;
use lmstar_core::io::{self, ResultFile, ScenEntry};
use lmstar_core::{Grid, Instance};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert::{agents_arg, cells_to_pairs, grid_from_py, grid_to_py, pairs_to_py, paths_from_py, Pairs};
use crate::errors::{invalid, Result};

/// Reads a MovingAI `.map` file: an `(H, W)` bool array indexed `[row, col]` (file `y`, `x`),
/// True = free.
#[pyfunction]
pub fn read_map<'py>(py: Python<'py>, path: PathBuf) -> Result<Bound<'py, PyArray2<bool>>> {
    let grid = io::read_map(&path)?;
    grid_to_py(py, &grid)
}

/// Parses the text of a MovingAI `.map` file (see `read_map`).
#[pyfunction]
pub fn parse_map<'py>(py: Python<'py>, text: &str) -> Result<Bound<'py, PyArray2<bool>>> {
    let grid = io::parse_map(text, Path::new("<string>"))?;
    grid_to_py(py, &grid)
}

/// Writes `grid` (`(H, W)` bool, True = free) as a MovingAI `.map` file, atomically.
#[pyfunction]
pub fn write_map(path: PathBuf, grid: &Bound<'_, PyAny>) -> Result<()> {
    let grid = grid_from_py(grid, "grid")?;
    Ok(io::write_map_file(&grid, &path)?)
}

fn entry_to_py<'py>(py: Python<'py>, e: &ScenEntry) -> Result<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("bucket", e.bucket)?;
    d.set_item("map", &e.map)?;
    d.set_item("width", e.width)?;
    d.set_item("height", e.height)?;
    d.set_item("start", PyTuple::new(py, [e.start.0, e.start.1])?)?;
    d.set_item("goal", PyTuple::new(py, [e.goal.0, e.goal.1])?)?;
    d.set_item("optimal_length", e.optimal_length)?;
    Ok(d)
}

fn entries_to_py<'py>(py: Python<'py>, entries: &[ScenEntry]) -> Result<Bound<'py, PyList>> {
    let items = entries.iter().map(|e| entry_to_py(py, e)).collect::<Result<Vec<_>>>()?;
    Ok(PyList::new(py, items)?)
}

/// Reads a MovingAI `.scen` file: one dict per entry with keys `bucket, map, width, height,
/// start, goal, optimal_length`; `start`/`goal` are `(row, col)` = the file's `(y, x)`.
#[pyfunction]
pub fn read_scen<'py>(py: Python<'py>, path: PathBuf) -> Result<Bound<'py, PyList>> {
    entries_to_py(py, &io::read_scen(&path)?)
}

/// Parses the text of a MovingAI `.scen` file (see `read_scen`).
#[pyfunction]
pub fn parse_scen<'py>(py: Python<'py>, text: &str) -> Result<Bound<'py, PyList>> {
    entries_to_py(py, &io::parse_scen(text, Path::new("<string>"))?)
}

/// Loads the instance made of the first `n` entries of a scenario on a map: returns
/// `(grid, starts, goals)` with `starts`/`goals` `(n, 2)` int64 `(row, col)`. Errors name
/// the scenario line of the offending agent. With `check_map` (the default), the map named in
/// the scenario's entries (their file name) must be the map file's name.
#[pyfunction]
#[pyo3(signature = (map_path, scen_path, n, check_map=true))]
pub fn load_instance<'py>(
    py: Python<'py>,
    map_path: PathBuf,
    scen_path: PathBuf,
    n: &Bound<'py, PyAny>,
    check_map: bool,
) -> Result<(Bound<'py, PyArray2<bool>>, Pairs<'py>, Pairs<'py>)> {
    let n = agents_arg(n, i64::MAX as i128)?;
    let grid = Arc::new(io::read_map(&map_path)?);
    let entries = io::read_scen(&scen_path)?;
    if check_map {
        if let Some((i, scen_map)) = io::scen_map_mismatch(&entries, n, &map_path) {
            let file = |p: &Path| p.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
            return Err(invalid(format!(
                "scenario {} is for map '{scen_map}', not '{}' (line {}; check_map=False, or lmstar solve \
                 --no-map-check, loads it anyway)",
                file(&scen_path),
                file(&map_path),
                i + 2
            )));
        }
    }
    let inst = io::scen_instance(grid, &entries, n, &scen_path)?;
    let g = inst.grid();
    Ok((
        grid_to_py(py, g)?,
        pairs_to_py(py, &cells_to_pairs(g, inst.starts()))?,
        pairs_to_py(py, &cells_to_pairs(g, inst.goals()))?,
    ))
}

/// Writes a MovingAI `.scen` file for an instance (`(row, col)` starts/goals, written as
/// `x = col`, `y = row`), with `optimal_length` = the 4-connected BFS distance and
/// `bucket` = `optimal_length // 4`.
#[pyfunction]
pub fn write_scen(
    path: PathBuf,
    map_name: &str,
    grid: &Bound<'_, PyAny>,
    starts: &Bound<'_, PyAny>,
    goals: &Bound<'_, PyAny>,
) -> Result<()> {
    let inst = crate::solve::instance_from_py(grid, starts, goals)?;
    let g = inst.grid();
    let entries: Vec<ScenEntry> = inst
        .dist_tables()
        .iter()
        .zip(inst.starts().iter().zip(inst.goals()))
        .map(|(table, (&s, &goal))| {
            let d = table.dist(s);
            ScenEntry {
                bucket: d / 4,
                map: map_name.to_string(),
                width: g.width(),
                height: g.height(),
                start: g.row_col(s),
                goal: g.row_col(goal),
                optimal_length: f64::from(d),
            }
        })
        .collect();
    Ok(io::write_scen_file(&entries, &path)?)
}

/// `(row, col)` paths to dense cells, rejecting cells outside the grid.
fn dense_in_bounds(grid: &Grid, paths: &[Vec<(i64, i64)>]) -> Result<Vec<Vec<Cell>>> {
    paths
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if p.is_empty() {
                return Err(invalid(format!("paths[{i}] is empty")));
            }
            p.iter()
                .enumerate()
                .map(|(t, &(r, c))| {
                    grid.cell(r, c).ok_or_else(|| {
                        invalid(format!(
                            "paths[{i}][{t}] = (row {r}, col {c}) is outside the {}x{} map",
                            grid.height(),
                            grid.width()
                        ))
                    })
                })
                .collect()
        })
        .collect()
}

/// Writes a LaCAM-style `result.txt` (mapf-visualizer's format; cells written `(x,y)` =
/// `(col,row)`), atomically. `paths` has one `(row, col)` path per agent, or is empty for an
/// unsolved instance; the costs are computed from the paths. `proven_bound` and `improvements`
/// (`(seconds, sum_of_loss, bound)` each) are written as lmstar's own keys where given.
#[pyfunction]
#[pyo3(signature = (path, map_file, grid, starts, goals, paths, solver="lmstar", comp_time_ms=0.0, proven_bound=None,
                    improvements=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub fn write_result(
    path: PathBuf,
    map_file: &str,
    grid: &Bound<'_, PyAny>,
    starts: &Bound<'_, PyAny>,
    goals: &Bound<'_, PyAny>,
    paths: &Bound<'_, PyAny>,
    solver: &str,
    comp_time_ms: f64,
    proven_bound: Option<f64>,
    improvements: Vec<(f64, u64, f64)>,
) -> Result<()> {
    let inst: Instance = crate::solve::instance_from_py(grid, starts, goals)?;
    let pairs = paths_from_py(paths, "paths")?;
    if !pairs.is_empty() && pairs.len() != inst.num_agents() {
        return Err(invalid(format!(
            "{} paths for {} agents (give one per agent, or none if unsolved)",
            pairs.len(),
            inst.num_agents()
        )));
    }
    if !(comp_time_ms.is_finite() && comp_time_ms >= 0.0) {
        return Err(invalid(format!("comp_time_ms must be a non-negative number, got {comp_time_ms}")));
    }
    if map_file.contains('\n') || solver.contains('\n') {
        return Err(invalid("map_file and solver must be one line each"));
    }
    let is_bound = |b: f64| b >= 1.0; // false for NaN; inf is a bound (none proven)
    if proven_bound.is_some_and(|b| !is_bound(b)) || improvements.iter().any(|&(_, _, b)| !is_bound(b)) {
        return Err(invalid("proven bounds must be numbers >= 1 (or inf)"));
    }
    if improvements.iter().any(|&(t, _, _)| !(t.is_finite() && t >= 0.0)) {
        return Err(invalid("improvement times must be non-negative numbers of seconds"));
    }
    let dense = dense_in_bounds(inst.grid(), &pairs)?;
    let mut r = ResultFile::from_paths(&inst, map_file, solver, &dense, comp_time_ms);
    r.proven_bound = proven_bound;
    r.improvements = improvements;
    Ok(io::write_result_file(&r, &path)?)
}

fn usize_pairs(v: &[(usize, usize)]) -> Vec<(i64, i64)> {
    v.iter().map(|&(r, c)| (r as i64, c as i64)).collect()
}

/// Reads a LaCAM-style `result.txt`: a dict with `map_file, agents, solver, solved, soc,
/// soc_lb, makespan, sum_of_loss, comp_time_ms, proven_bound` (each `None` where the file has no
/// such key), `improvements` (a list of `(seconds, sum_of_loss, bound)`; only `agents=` and
/// `solution=` are required of the file;
/// `starts`/`goals` `(N, 2)` int64 `(row, col)`
/// (the first / last solution line where the file has no `starts=` / `goals=`) and `paths`
/// (one list of `(row, col)` tuples per agent; empty when unsolved).
#[pyfunction]
pub fn read_result<'py>(py: Python<'py>, path: PathBuf) -> Result<Bound<'py, PyDict>> {
    let r = io::read_result(&path)?;
    let d = PyDict::new(py);
    d.set_item("map_file", r.map_file.as_deref())?;
    d.set_item("agents", r.agents)?;
    d.set_item("solver", r.solver.as_deref())?;
    d.set_item("solved", r.solved)?;
    d.set_item("soc", r.soc)?;
    d.set_item("soc_lb", r.soc_lb)?;
    d.set_item("makespan", r.makespan)?;
    d.set_item("sum_of_loss", r.sum_of_loss)?;
    d.set_item("comp_time_ms", r.comp_time_ms)?;
    d.set_item("proven_bound", r.proven_bound)?;
    d.set_item("improvements", &r.improvements)?;
    d.set_item("starts", pairs_to_py(py, &usize_pairs(&r.starts))?)?;
    d.set_item("goals", pairs_to_py(py, &usize_pairs(&r.goals))?)?;
    let paths = (0..r.agents)
        .map(|i| {
            let cells = r
                .solution
                .iter()
                .map(|config| PyTuple::new(py, [config[i].0, config[i].1]))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, cells)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("paths", if r.solution.is_empty() { PyList::empty(py) } else { PyList::new(py, paths)? })?;
    Ok(d)
}

//! The solution validator and the seeded generators.

use std::collections::HashMap;
use std::sync::Arc;

use lmstar_core::grid::{Cell, MAX_CELLS};
use lmstar_core::rng::Rng;
use lmstar_core::solution::{self, Costs};
use lmstar_core::{gen, Grid};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{
    agents_arg, cells_to_pairs, grid_from_py, grid_to_py, int_arg, pairs_to_py, paths_from_py, Pairs,
};
use crate::errors::{invalid, Result};
use crate::solve::instance_from_py;

/// Costs as a dict `{soc, sum_of_loss, makespan, soc_lb}`.
pub fn costs_to_py<'py>(py: Python<'py>, c: &Costs) -> Result<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("soc", c.soc)?;
    d.set_item("sum_of_loss", c.sum_of_loss)?;
    d.set_item("makespan", c.makespan)?;
    d.set_item("soc_lb", c.soc_lb)?;
    Ok(d)
}

/// `(row, col)` paths to dense cells. Off-map cells get ids past the last cell (one per
/// distinct coordinate, so two agents on one off-map cell still conflict); `fakes` maps the
/// validator's text for such an id back to the real coordinate.
fn dense_paths(grid: &Grid, paths: &[Vec<(i64, i64)>]) -> (Vec<Vec<Cell>>, Vec<(String, String)>) {
    let (h, w) = (grid.height(), grid.width());
    let mut off_map: HashMap<(i64, i64), Cell> = HashMap::new();
    let mut fakes = Vec::new();
    let dense = paths
        .iter()
        .map(|p| {
            p.iter()
                .map(|&(r, c)| match grid.cell(r, c) {
                    Some(cell) => cell,
                    None => {
                        let next = (h * w + off_map.len()) as Cell;
                        *off_map.entry((r, c)).or_insert_with(|| {
                            let (fr, fc) = (next as usize / w, next as usize % w);
                            fakes.push((format!("(row {fr}, col {fc})"), format!("(row {r}, col {c})")));
                            next
                        })
                    }
                })
                .collect()
        })
        .collect();
    (dense, fakes)
}

/// Checks a solution independently of the planners.
///
/// `grid` is `(H, W)` bool (True = free); `starts`, `goals` are `(N, 2)` `(row, col)`;
/// `paths` has one `(T_i, 2)` array or sequence of `(row, col)` per agent (an agent stays on
/// its last cell after its path ends). Returns `{valid, violations: [str], costs}`; `costs`
/// is `None` unless valid.
#[pyfunction]
pub fn validate<'py>(
    py: Python<'py>,
    grid: &Bound<'py, PyAny>,
    starts: &Bound<'py, PyAny>,
    goals: &Bound<'py, PyAny>,
    paths: &Bound<'py, PyAny>,
) -> Result<Bound<'py, PyDict>> {
    let inst = instance_from_py(grid, starts, goals)?;
    let pairs = paths_from_py(paths, "paths")?;
    let (dense, fakes) = dense_paths(inst.grid(), &pairs);
    let report = solution::validate(&inst, &dense);
    let violations: Vec<String> = report
        .violations
        .iter()
        .map(|v| fakes.iter().fold(v.to_string(), |text, (fake, real)| text.replace(fake, real)))
        .collect();
    let d = PyDict::new(py);
    d.set_item("valid", report.is_valid())?;
    d.set_item("violations", PyList::new(py, violations)?)?;
    match &report.costs {
        Some(c) => d.set_item("costs", costs_to_py(py, c)?)?,
        None => d.set_item("costs", py.None())?,
    }
    Ok(d)
}

/// A seeded random `(height, width)` map, every cell blocked with probability `p`
/// (`exact=True`: exactly `round(p * height * width)` blocked cells). Returns a bool array
/// indexed `[row, col]`, True = free.
#[pyfunction]
#[pyo3(signature = (height, width, p, seed, exact=false))]
pub fn random_map<'py>(
    py: Python<'py>,
    height: &Bound<'py, PyAny>,
    width: &Bound<'py, PyAny>,
    p: f64,
    seed: &Bound<'py, PyAny>,
    exact: bool,
) -> Result<Bound<'py, PyArray2<bool>>> {
    let height = int_arg(height, "height", 1, MAX_CELLS as i128)?;
    let width = int_arg(width, "width", 1, MAX_CELLS as i128)?;
    let seed = int_arg(seed, "seed", 0, u64::MAX as i128)? as u64;
    if height * width >= MAX_CELLS as i128 {
        return Err(invalid(format!("map {height}x{width} is too large (at most {MAX_CELLS} cells)")));
    }
    if !(0.0..=1.0).contains(&p) {
        return Err(invalid(format!("obstacle probability p must be in [0, 1], got {p}")));
    }
    let (h, w) = (height as usize, width as usize);
    let mut rng = Rng::new(seed);
    let grid =
        py.detach(|| if exact { gen::random_map_exact(h, w, p, &mut rng) } else { gen::random_map(h, w, p, &mut rng) });
    grid_to_py(py, &grid)
}

/// A seeded random instance of `n` agents on `grid`: distinct starts, distinct goals, each
/// goal reachable from its start. Returns `(starts, goals)` as `(n, 2)` int64 `(row, col)`.
#[pyfunction]
pub fn random_instance<'py>(
    py: Python<'py>,
    grid: &Bound<'py, PyAny>,
    n: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
) -> Result<(Pairs<'py>, Pairs<'py>)> {
    let grid = Arc::new(grid_from_py(grid, "grid")?);
    let n = agents_arg(n, MAX_CELLS as i128)?;
    let seed = int_arg(seed, "seed", 0, u64::MAX as i128)? as u64;
    let mut rng = Rng::new(seed);
    let inst = gen::random_instance(grid, n, &mut rng)?;
    let g = inst.grid();
    Ok((pairs_to_py(py, &cells_to_pairs(g, inst.starts()))?, pairs_to_py(py, &cells_to_pairs(g, inst.goals()))?))
}

/// The seed of sub-stream `stream` of `seed` (distinct streams give unrelated seeds), so one
/// user seed can seed many maps and instances reproducibly.
#[pyfunction]
pub fn derive_seed(seed: &Bound<'_, PyAny>, stream: &Bound<'_, PyAny>) -> Result<u64> {
    let seed = int_arg(seed, "seed", 0, u64::MAX as i128)? as u64;
    let stream = int_arg(stream, "stream", 0, u64::MAX as i128)? as u64;
    Ok(lmstar_core::rng::derive(seed, stream))
}

//! Conversions between numpy / Python values and core types, with errors that name the
//! argument and the shape or dtype that was wrong.
//!
//! Coordinates are `(row, col)` everywhere on this side; grids are `(H, W)` bool arrays
//! indexed `grid[row, col]`, `True` = free.

use lmstar_core::grid::Cell;
use lmstar_core::Grid;
use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyUntypedArray};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::errors::{invalid, Result};

/// An `(N, 2)` int64 array of `(row, col)` pairs.
pub type Pairs<'py> = Bound<'py, PyArray2<i64>>;

/// `(3, 4)`-style text of a shape.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// Describes an array for error messages: `"shape (3,) and dtype float64"`.
pub fn describe(arr: &Bound<'_, PyUntypedArray>) -> String {
    let dtype = arr.dtype().str().map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
    format!("shape {} and dtype {dtype}", shape_text(arr.shape()))
}

/// A `(H, W)` numpy bool array (True = free) to a [`Grid`].
pub fn grid_from_py(obj: &Bound<'_, PyAny>, name: &str) -> Result<Grid> {
    let arr = obj.cast::<PyUntypedArray>().map_err(|_| {
        invalid(format!("{name} must be a numpy bool array of shape (H, W) (True = free), got {}", type_name(obj)))
    })?;
    if arr.ndim() != 2 {
        return Err(invalid(format!(
            "{name} must be a numpy bool array of shape (H, W) (True = free), got {}",
            describe(arr)
        )));
    }
    let typed = arr.cast::<PyArray2<bool>>().map_err(|_| {
        invalid(format!(
            "{name} must be a numpy bool array of shape (H, W) (True = free), got {}; convert it with grid.astype(bool)",
            describe(arr)
        ))
    })?;
    let values = typed.to_owned_array();
    let (h, w) = values.dim();
    Ok(Grid::new(h, w, values.iter().copied().collect())?)
}

/// A grid to a fresh `(H, W)` numpy bool array.
pub fn grid_to_py<'py>(py: Python<'py>, grid: &Grid) -> Result<Bound<'py, PyArray2<bool>>> {
    let arr = Array2::from_shape_vec((grid.height(), grid.width()), grid.free_mask().to_vec())
        .map_err(|e| invalid(format!("grid: {e}")))?;
    Ok(PyArray2::from_owned_array(py, arr))
}

/// `(N, 2)` `(row, col)` pairs from an integer array or a sequence of pairs.
pub fn pairs_from_py(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vec<(i64, i64)>> {
    let py = obj.py();
    let expected = "an (N, 2) integer array or a sequence of (row, col) pairs";
    let arr = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let np = py.import("numpy")?;
            let converted = np.call_method1("asarray", (obj,)).map_err(|_| {
                invalid(format!("{name} must be {expected}, got a {} that numpy cannot convert", type_name(obj)))
            })?;
            converted
                .cast_into::<PyUntypedArray>()
                .map_err(|_| invalid(format!("{name} must be {expected}, got {}", type_name(obj))))?
        }
    };
    let shape = arr.shape().to_vec();
    // An empty sequence has no agents; let the instance check say so.
    if shape == [0] {
        return Ok(Vec::new());
    }
    if shape.len() != 2 || shape[1] != 2 {
        return Err(invalid(format!("{name} must be {expected}, got {}", describe(&arr))));
    }
    let kind = arr.dtype().kind();
    if kind != b'i' && kind != b'u' {
        return Err(invalid(format!("{name} must hold integers (row, col), got {}", describe(&arr))));
    }
    let as_i64 = arr.call_method1("astype", (numpy::dtype::<i64>(py),))?;
    let typed = as_i64
        .cast::<PyArray2<i64>>()
        .map_err(|_| invalid(format!("{name}: could not convert {} to int64", describe(&arr))))?;
    let values = typed.to_owned_array();
    Ok(values.rows().into_iter().map(|r| (r[0], r[1])).collect())
}

/// `(row, col)` pairs to a fresh `(N, 2)` int64 array.
pub fn pairs_to_py<'py>(py: Python<'py>, pairs: &[(i64, i64)]) -> Result<Bound<'py, PyArray2<i64>>> {
    let flat: Vec<i64> = pairs.iter().flat_map(|&(r, c)| [r, c]).collect();
    let arr = Array2::from_shape_vec((pairs.len(), 2), flat).map_err(|e| invalid(format!("pairs: {e}")))?;
    Ok(PyArray2::from_owned_array(py, arr))
}

/// A cell index to `(row, col)`.
pub fn row_col(grid: &Grid, cell: Cell) -> (i64, i64) {
    let (r, c) = grid.row_col(cell);
    (r as i64, c as i64)
}

/// Cells to `(row, col)` pairs.
pub fn cells_to_pairs(grid: &Grid, cells: &[Cell]) -> Vec<(i64, i64)> {
    cells.iter().map(|&c| row_col(grid, c)).collect()
}

/// One path (cells) to a Python list of `(row, col)` tuples.
pub fn path_to_py<'py>(py: Python<'py>, grid: &Grid, path: &[Cell]) -> Result<Bound<'py, PyList>> {
    let items: Vec<Bound<'py, PyTuple>> = path
        .iter()
        .map(|&c| {
            let (r, col) = row_col(grid, c);
            PyTuple::new(py, [r, col])
        })
        .collect::<PyResult<_>>()?;
    Ok(PyList::new(py, items)?)
}

/// Paths (cells) to a list of lists of `(row, col)` tuples.
pub fn paths_to_py<'py>(py: Python<'py>, grid: &Grid, paths: &[Vec<Cell>]) -> Result<Bound<'py, PyList>> {
    let lists = paths.iter().map(|p| path_to_py(py, grid, p)).collect::<Result<Vec<_>>>()?;
    Ok(PyList::new(py, lists)?)
}

/// Paths given as a sequence (one per agent) of `(T_i, 2)` arrays or sequences of pairs.
pub fn paths_from_py(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vec<Vec<(i64, i64)>>> {
    if obj.cast::<PyUntypedArray>().is_err() && (obj.is_instance_of::<pyo3::types::PyString>() || obj.len().is_err()) {
        return Err(invalid(format!("{name} must be a sequence with one path per agent, got {}", type_name(obj))));
    }
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        out.push(pairs_from_py(&item?, &format!("{name}[{i}]"))?);
    }
    Ok(out)
}

/// A 1-D int64 array.
pub fn ints_to_py<'py>(py: Python<'py>, values: Vec<i64>) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, values)
}

/// The number of agents `n` of an instance to load or generate, in `[1, max]`; 0 gets its own
/// message (an instance needs at least one agent).
pub fn agents_arg(obj: &Bound<'_, PyAny>, max: i128) -> Result<usize> {
    let name = "n (the number of agents)";
    if !obj.is_instance_of::<pyo3::types::PyBool>() && obj.extract::<i128>().is_ok_and(|v| v == 0) {
        return Err(invalid(format!("{name} is 0: an instance needs at least one agent")));
    }
    Ok(int_arg(obj, name, 1, max)? as usize)
}

/// An integer argument in `[min, max]` (bools and non-integers are rejected), with an error
/// naming the argument instead of Python's bare `OverflowError`/`TypeError`.
pub fn int_arg(obj: &Bound<'_, PyAny>, name: &str, min: i128, max: i128) -> Result<i128> {
    let value = if obj.is_instance_of::<pyo3::types::PyBool>() { None } else { obj.extract::<i128>().ok() };
    match value {
        Some(v) if (min..=max).contains(&v) => Ok(v),
        Some(v) => Err(invalid(format!("{name} must be an integer in [{min}, {max}], got {v}"))),
        None => Err(invalid(format!(
            "{name} must be an integer, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| type_name(obj))
        ))),
    }
}

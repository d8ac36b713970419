//! `lmstar._lmstar`: the Python bindings of `lmstar-core`.
//!
//! A thin layer: every function validates and converts its arguments, calls one core
//! function and maps errors (see [`errors`]). Coordinates are `(row, col)`; grids are numpy
//! bool arrays `(H, W)` indexed `grid[row, col]`, `True` = free. MovingAI files use
//! `x = col, y = row`; the core converts at the file boundary.

mod checks;
mod convert;
mod errors;
mod files;
mod learned;
mod obs;
mod policy;
mod solve;

use pyo3::prelude::*;

/// The private extension module; `lmstar/__init__.py` re-exports it.
#[pymodule]
fn _lmstar(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_AVOID_HORIZON", lmstar_core::policy::MAX_AVOID_HORIZON)?;
    errors::register(m)?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve::lower_bound, m)?)?;
    m.add_function(wrap_pyfunction!(checks::validate, m)?)?;
    m.add_function(wrap_pyfunction!(checks::random_map, m)?)?;
    m.add_function(wrap_pyfunction!(checks::random_instance, m)?)?;
    m.add_function(wrap_pyfunction!(checks::derive_seed, m)?)?;
    m.add_function(wrap_pyfunction!(files::read_map, m)?)?;
    m.add_function(wrap_pyfunction!(files::parse_map, m)?)?;
    m.add_function(wrap_pyfunction!(files::write_map, m)?)?;
    m.add_function(wrap_pyfunction!(files::read_scen, m)?)?;
    m.add_function(wrap_pyfunction!(files::parse_scen, m)?)?;
    m.add_function(wrap_pyfunction!(files::load_instance, m)?)?;
    m.add_function(wrap_pyfunction!(files::write_scen, m)?)?;
    m.add_function(wrap_pyfunction!(files::write_result, m)?)?;
    m.add_function(wrap_pyfunction!(files::read_result, m)?)?;
    m.add_function(wrap_pyfunction!(obs::observations, m)?)?;
    m.add_function(wrap_pyfunction!(obs::training_map, m)?)?;
    m.add_function(wrap_pyfunction!(obs::unseen_map, m)?)?;
    m.add_function(wrap_pyfunction!(obs::dataset_instance, m)?)?;
    m.add_class::<obs::ObservationBuilder>()?;
    m.add_class::<obs::SampleBuilder>()?;
    m.add_class::<learned::NativeModel>()?;
    m.add_function(wrap_pyfunction!(learned::learned_fallback_slack, m)?)?;
    m.add_function(wrap_pyfunction!(learned::native_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(obs::local_observations, m)?)?;
    Ok(())
}

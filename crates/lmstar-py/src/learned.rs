//! `NativeModel`: an exported agent-centred model loaded into the core (tract), for LM* with no
//! Python call per query (`lmstar.solve(..., policy="model")` with such a model).

use std::path::PathBuf;
use std::sync::Arc;

use lmstar_core::obs::local::{LOCAL_CHANNELS, LOCAL_LEN, LOCAL_SIDE};
use lmstar_core::policy::learned::{Kernel, PolicyModel};
use lmstar_core::policy::PolicyMode;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray4};
use pyo3::prelude::*;

use crate::errors::{invalid, Result};

/// An ONNX model over the `(B, 8, 11, 11)` agent-centred observation, loaded and optimised once.
#[pyclass(module = "lmstar._lmstar", frozen)]
pub struct NativeModel {
    pub(crate) inner: Arc<PolicyModel>,
}

#[pymethods]
impl NativeModel {
    #[new]
    fn new(path: PathBuf) -> Result<Self> {
        Ok(NativeModel { inner: Arc::new(PolicyModel::load(&path)?) })
    }

    /// The file the model was loaded from.
    #[getter]
    fn path(&self) -> String {
        self.inner.name().to_string()
    }

    /// Whether the model runs on the core's native MLP evaluator (a plain exported MLP) rather
    /// than on tract.
    #[getter]
    fn native(&self) -> bool {
        self.inner.native()
    }

    /// The instruction set of the native evaluator's sums (`"avx512"`, `"avx2"` or
    /// `"portable"`: the widest this CPU runs; every kernel gives the same bits), `None` on
    /// tract.
    #[getter]
    fn kernel(&self) -> Option<&'static str> {
        self.inner.kernel().map(Kernel::as_str)
    }

    /// Logits `(B, 5)` float32 of observations `(B, 8, 11, 11)` float32.
    fn predict_logits<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray4<'py, f32>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        let shape = obs.shape().to_vec();
        if shape[1..] != [LOCAL_CHANNELS, LOCAL_SIDE, LOCAL_SIDE] {
            return Err(invalid(format!(
                "obs must have shape (B, {LOCAL_CHANNELS}, {LOCAL_SIDE}, {LOCAL_SIDE}), got {shape:?}"
            )));
        }
        let b = shape[0];
        let values: Vec<f32> = obs.as_array().iter().copied().collect();
        debug_assert_eq!(values.len(), b * LOCAL_LEN);
        if b == 0 {
            return Ok(PyArray1::from_vec(py, Vec::<f32>::new()).reshape([0, 5])?);
        }
        let model = self.inner.clone();
        let logits = py.detach(|| model.run(&values, b))?;
        Ok(PyArray1::from_vec(py, logits).reshape([b, 5])?)
    }
}

/// The native MLP evaluator's kernel on this CPU (`"avx512"`, `"avx2"` or `"portable"`), as
/// every native model loaded here runs it.
#[pyfunction]
pub fn native_kernel() -> &'static str {
    Kernel::detect().as_str()
}

/// The learned policy's default fallback slack in `policy_mode` (`"tie-break"`, `"free"` or
/// `"bounded"`): the core's rule, for a model run in Python (the paper observation).
#[pyfunction]
pub fn learned_fallback_slack(policy_mode: &str) -> Result<f64> {
    Ok(lmstar_core::policy::learned::learned_fallback_slack(PolicyMode::from_name(policy_mode)?))
}

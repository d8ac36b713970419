//! The learned policy's model: an exported ONNX graph loaded into `tract` (pure Rust) and, where
//! it is a plain MLP, the native sparse evaluator of `model/mlp.rs` checked against it. The policy that
//! runs it in the search is [`crate::policy::learned`].

use std::path::Path;
use std::sync::Arc;

use tract_onnx::prelude::*;

mod mlp;

use crate::error::{CoreError, Result};
use crate::obs::local::{LOCAL_CHANNELS, LOCAL_LEN, LOCAL_SIDE};
pub use mlp::Kernel;
use mlp::Mlp;
pub(crate) use mlp::Scratch;

/// A loaded, optimised model: `obs (B, 8, 11, 11) f32 -> logits (B, 5)`.
///
/// A plain MLP graph (what `lmstar export` writes for the `local` preset) runs on the native
/// sparse evaluator (`model/mlp.rs`) once its logits agree with tract's at load; any other
/// graph runs on tract.
pub struct PolicyModel {
    plan: Arc<TypedRunnableModel>,
    pub(crate) mlp: Option<Mlp>,
    name: String,
}

impl std::fmt::Debug for PolicyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyModel").field("name", &self.name).finish()
    }
}

fn load_error(name: &str, e: impl std::fmt::Display) -> CoreError {
    let text = e.to_string();
    let first = text.lines().next().unwrap_or("").trim().to_string();
    CoreError::InvalidArgument(format!("{name}: not a usable lmstar model ({first})"))
}

impl PolicyModel {
    /// Loads an ONNX file exported by `lmstar export` for the agent-centred observation.
    ///
    /// # Errors
    /// [`CoreError::Io`] if the file cannot be read, [`CoreError::InvalidArgument`] if it is
    /// not an ONNX graph with one input `(B, 8, 11, 11)` and an output of 5 logits per row.
    pub fn load(path: &Path) -> Result<PolicyModel> {
        let bytes = std::fs::read(path).map_err(|source| CoreError::Io { path: path.to_path_buf(), source })?;
        PolicyModel::from_bytes(&bytes, &path.display().to_string())
    }

    /// Loads a model from the bytes of an ONNX file; `name` appears in error messages.
    ///
    /// # Errors
    /// As [`PolicyModel::load`].
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<PolicyModel> {
        let onnx = tract_onnx::onnx();
        let proto = onnx.proto_model_for_read(&mut &bytes[..]).map_err(|e| load_error(name, e))?;
        let mlp = Mlp::from_proto(&proto, LOCAL_LEN).filter(|m| m.n_out() == 5);
        let model = onnx.model_for_proto_model(&proto).map_err(|e| load_error(name, e))?;
        if model.inputs.len() != 1 || model.outputs.is_empty() {
            return Err(load_error(
                name,
                format!("{} inputs and {} outputs, expected 1 input", model.inputs.len(), model.outputs.len()),
            ));
        }
        let plan = model.into_optimized().and_then(|m| m.into_runnable()).map_err(|e| load_error(name, e))?;
        let mut m = PolicyModel { plan, mlp: None, name: name.to_string() };
        // One zero observation checks the input and output shapes.
        let logits = m.run(&vec![0.0; LOCAL_LEN], 1).map_err(|e| load_error(name, e))?;
        if logits.len() != 5 {
            return Err(load_error(name, format!("{} outputs for one observation, expected 5 logits", logits.len())));
        }
        m.mlp = mlp.filter(|mlp| m.agrees(mlp));
        Ok(m)
    }

    /// Whether the native evaluator's logits match tract's (within `1e-4` relative) on a zero
    /// observation and on a few sparse pseudo-random ones.
    fn agrees(&self, mlp: &Mlp) -> bool {
        const B: usize = 4;
        let mut obs = vec![0f32; B * LOCAL_LEN];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for x in obs[LOCAL_LEN..].iter_mut() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            if state % 5 == 0 {
                *x = (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
            }
        }
        let Ok(reference) = self.run_tract(&obs, B) else { return false };
        let native = mlp.run(&obs, B);
        native.len() == reference.len()
            && native.iter().zip(&reference).all(|(a, b)| (a - b).abs() <= 1e-4 * (1.0 + b.abs()))
    }

    /// Whether the model runs on the native MLP evaluator (rather than on tract).
    pub fn native(&self) -> bool {
        self.mlp.is_some()
    }

    /// The same model run on tract only (for comparisons and benchmarks).
    pub fn tract_only(mut self) -> PolicyModel {
        self.mlp = None;
        self
    }

    /// The instruction set of the native evaluator's sums ([`Kernel::detect`] at load), `None`
    /// on tract.
    pub fn kernel(&self) -> Option<Kernel> {
        self.mlp.as_ref().map(Mlp::kernel)
    }

    /// The same model with the native evaluator's sums in `kernel` (for comparisons and
    /// benchmarks: every kernel gives the same bits; one the CPU lacks runs the portable one).
    pub fn with_kernel(mut self, kernel: Kernel) -> PolicyModel {
        self.mlp = self.mlp.map(|m| m.with_kernel(kernel));
        self
    }

    /// The name given at load (the file's path).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Logits of `b` observations (`obs.len() == b * LOCAL_LEN`), row-major `(b, 5)`.
    ///
    /// # Errors
    /// [`CoreError::Policy`] if the model fails or returns another shape.
    pub fn run(&self, obs: &[f32], b: usize) -> Result<Vec<f32>> {
        if obs.len() != b * LOCAL_LEN {
            return Err(CoreError::Policy(format!(
                "model {}: {} values for {b} observations, expected {}",
                self.name,
                obs.len(),
                b * LOCAL_LEN
            )));
        }
        match &self.mlp {
            Some(mlp) => Ok(mlp.run(obs, b)),
            None => self.run_tract(obs, b),
        }
    }

    /// [`PolicyModel::run`] on tract.
    pub(crate) fn run_tract(&self, obs: &[f32], b: usize) -> Result<Vec<f32>> {
        let fail = |e: String| CoreError::Policy(format!("model {}: {e}", self.name));
        let input =
            Tensor::from_shape(&[b, LOCAL_CHANNELS, LOCAL_SIDE, LOCAL_SIDE], obs).map_err(|e| fail(e.to_string()))?;
        let out = self.plan.run(tvec!(input.into())).map_err(|e| fail(e.to_string()))?;
        let view = out[0].to_plain_array_view::<f32>().map_err(|e| fail(e.to_string()))?;
        if view.shape() != [b, 5] {
            return Err(fail(format!("output shape {:?}, expected [{b}, 5]", view.shape())));
        }
        Ok(view.iter().copied().collect())
    }
}

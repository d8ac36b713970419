//! The learned individual policy (LM*), run in the core: an exported ONNX model over the
//! agent-centred observation ([`crate::obs::local`]), executed by `tract` (pure Rust).
//!
//! The search asks it only about the agents its [`super::PolicyOptions`] let through (the gate,
//! and in tie-break mode only agents with a choice). For each such agent the observation is
//! built, and its content keys a cache of scores, so a local situation seen before costs no
//! inference; the rest are run through the model in one batch. Scores are the model's
//! log-probabilities plus `phi_prior` on `phi_i`'s action.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use hashbrown::HashMap;
use tract_onnx::prelude::*;

use super::{Answer, IndividualPolicy};
use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid};
use crate::obs::local::{LocalObs, LOCAL_CHANNELS, LOCAL_LEN, LOCAL_SIDE};

/// A loaded, optimised model: `obs (B, 8, 11, 11) f32 -> logits (B, 5)`.
pub struct PolicyModel {
    plan: Arc<TypedRunnableModel>,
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
        let model = tract_onnx::onnx().model_for_read(&mut &bytes[..]).map_err(|e| load_error(name, e))?;
        if model.inputs.len() != 1 || model.outputs.is_empty() {
            return Err(load_error(
                name,
                format!("{} inputs and {} outputs, expected 1 input", model.inputs.len(), model.outputs.len()),
            ));
        }
        let plan = model.into_optimized().and_then(|m| m.into_runnable()).map_err(|e| load_error(name, e))?;
        let m = PolicyModel { plan, name: name.to_string() };
        // One zero observation checks the input and output shapes.
        let logits = m.run(&vec![0.0; LOCAL_LEN], 1).map_err(|e| load_error(name, e))?;
        if logits.len() != 5 {
            return Err(load_error(name, format!("{} outputs for one observation, expected 5 logits", logits.len())));
        }
        Ok(m)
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

/// Counters of a [`LearnedPolicy`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LearnedStats {
    /// Observations run through the model.
    pub predictions: u64,
    /// Answers served from the cache.
    pub cache_hits: u64,
    /// Seconds inside the model.
    pub model_s: f64,
}

/// The learned policy of one instance (see the module documentation).
pub struct LearnedPolicy<'m> {
    model: &'m PolicyModel,
    grid: Arc<Grid>,
    tables: Vec<DistTable>,
    phi_prior: f32,
    cache: HashMap<(u64, u64), [f32; 5]>,
    cache_limit: usize,
    obs: Vec<f32>,
    scratch: Vec<f32>,
    pending: Vec<(usize, (u64, u64), u8)>,
    /// Counters over the policy's life.
    pub stats: LearnedStats,
}

/// Two independently mixed 64-bit hashes of an observation's non-zero values and their
/// positions (its cache key; the observation is mostly zeros, so this is a few hundred steps).
fn key_of(obs: &[f32]) -> (u64, u64) {
    let (mut h1, mut h2) = (0x243f_6a88_85a3_08d3u64, 0x1319_8a2e_0370_7344u64);
    for (i, &x) in obs.iter().enumerate() {
        let bits = x.to_bits();
        if bits != 0 {
            let v = ((i as u64) << 32) | u64::from(bits);
            h1 = (h1.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
            h2 = (h2 ^ v.rotate_left(17)).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29);
        }
    }
    (h1, h2)
}

impl<'m> LearnedPolicy<'m> {
    /// The policy of an instance on `grid` with these goals (dense cells), using `model`, with
    /// `phi_prior >= 0` added to the optimal policy's action.
    pub fn new(model: &'m PolicyModel, grid: Arc<Grid>, goals: &[Cell], phi_prior: f32) -> LearnedPolicy<'m> {
        let tables = goals.iter().map(|&g| DistTable::new(&grid, g)).collect();
        LearnedPolicy {
            model,
            grid,
            tables,
            phi_prior,
            cache: HashMap::new(),
            cache_limit: 1 << 20,
            obs: Vec::new(),
            scratch: vec![0.0; LOCAL_LEN],
            pending: Vec::new(),
            stats: LearnedStats::default(),
        }
    }
}

impl IndividualPolicy for LearnedPolicy<'_> {
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> Result<()> {
        let builder = LocalObs::new(&self.grid, &self.tables);
        self.pending.clear();
        self.obs.resize((ask.len() + 1) * LOCAL_LEN, 0.0);
        let scratch = &mut self.scratch;
        for (k, &j) in ask.iter().enumerate() {
            let j = j as usize;
            builder.fill(agents, config, j, scratch);
            let key = key_of(scratch);
            if let Some(&s) = self.cache.get(&key) {
                self.stats.cache_hits += 1;
                out[k] = Answer::Scores(s);
                continue;
            }
            let slot = self.pending.len();
            self.obs[slot * LOCAL_LEN..(slot + 1) * LOCAL_LEN].copy_from_slice(scratch);
            let here = config[j];
            let phi = self.tables[agents[j] as usize].phi(here);
            let phi_action = self.grid.action_between(here, phi).map_or(0, |a| a as u8);
            self.pending.push((k, key, phi_action));
        }
        if self.pending.is_empty() {
            return Ok(());
        }
        let b = self.pending.len();
        let t0 = Instant::now();
        let logits = self.model.run(&self.obs[..b * LOCAL_LEN], b)?;
        self.stats.model_s += t0.elapsed().as_secs_f64();
        self.stats.predictions += b as u64;
        if self.cache.len() + b > self.cache_limit {
            self.cache.clear();
        }
        for (row, &(k, key, phi_action)) in logits.chunks_exact(5).zip(&self.pending) {
            let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let lse = max + row.iter().map(|&x| (x - max).exp()).sum::<f32>().ln();
            let mut s = [0f32; 5];
            for (o, &x) in s.iter_mut().zip(row) {
                *o = x - lse;
            }
            s[phi_action as usize] += self.phi_prior;
            self.cache.insert(key, s);
            out[k] = Answer::Scores(s);
        }
        Ok(())
    }
}

//! The learned individual policy (LM*), run in the core: an exported ONNX model over the
//! agent-centred observation ([`crate::obs::local`]), executed by `tract` (pure Rust).
//!
//! The search asks it only about the agents its [`super::PolicyOptions`] let through (the gate,
//! and in tie-break mode only agents with a choice). For each such agent the observation is
//! built, and its content keys a cache of scores, so a local situation seen before costs no
//! inference; the rest are run through the model in one batch. Scores are the model's
//! log-probabilities plus `phi_prior` on `phi_i`'s action. On the native evaluator the first
//! layer's sum over the observation's agent-and-cell part (channels 0-2, most of its non-zero
//! values) is kept per agent and cell, so an agent seen on a cell before, among other
//! neighbours, costs only the sum over the other agents' channels; the logits are the same bit
//! for bit.
//!
//! Its completeness fallback waits for the open list to run dry by default in free mode
//! ([`LEARNED_FALLBACK_SLACK`]), as in the paper's LM*, and is keyed
//! `min(f + 20, eps * (g + h))` in bounded mode ([`LEARNED_BOUNDED_FALLBACK_SLACK`]).

use std::sync::Arc;
use std::time::Instant;

use hashbrown::HashMap;

use super::{Answer, IndividualPolicy, PolicyMode};
use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::{Cell, Grid};
use crate::model::Scratch;
pub use crate::model::{Kernel, PolicyModel};
use crate::obs::local::{LocalObs, LOCAL_LEN, LOCAL_PLANE};

/// The learned policy's own [`super::PolicyOptions::fallback_slack`] (its
/// [`IndividualPolicy::fallback_slack`]; [`LearnedPolicy::with_fallback_slack`] sets another):
/// infinity, so that in free mode a node's base-policy expansion comes only once the open list
/// runs dry, as in the paper's LM*. Measured against the slack 1 of other external policies
/// ([`super::DEFAULT_FALLBACK_SLACK`]) with the shipped models: more instances solved and smaller
/// collision sets at every inflation, at about the same cost (docs/results.md, "The fallback
/// slack"). A policy that leads nowhere new (always up, random moves) can stall the search that
/// way, which is why it is not the default for every external policy. Bounded mode has its own
/// default, [`LEARNED_BOUNDED_FALLBACK_SLACK`].
pub const LEARNED_FALLBACK_SLACK: f64 = f64::INFINITY;

/// The learned policy's own fallback slack in [`PolicyMode::Bounded`]: 20, so the base-policy
/// expansion of a node is keyed `min(f + 20, eps * (g + h))`. An infinite slack leaves the key
/// at `eps * (g + h)`, which gives the model room to wait where the bound is loose; measured
/// under ODrM*, slack 20 solved more (unseen 36 / 36 against 34 / 36, the larger maps 48 / 48
/// against 47 / 48) with the same count on the 32 x 32 MovingAI maps (docs/results.md,
/// "Bounded mode").
pub const LEARNED_BOUNDED_FALLBACK_SLACK: f64 = 20.0;

/// The learned policy's default fallback slack in `mode`: [`LEARNED_BOUNDED_FALLBACK_SLACK`] in
/// bounded mode, [`LEARNED_FALLBACK_SLACK`] in tie-break and free mode. The one statement of that
/// rule: [`LearnedPolicy`] takes it, and so does a model run outside the core (the binding exports
/// it for the paper-observation model run in Python).
pub fn learned_fallback_slack(mode: PolicyMode) -> f64 {
    match mode {
        PolicyMode::Bounded => LEARNED_BOUNDED_FALLBACK_SLACK,
        PolicyMode::TieBreak | PolicyMode::Free => LEARNED_FALLBACK_SLACK,
    }
}

/// Values of the observation that depend only on the agent and its cell (channels 0-2).
const STATIC_LEN: usize = 3 * LOCAL_PLANE;

/// The most `f32`s of first-layer sums a [`LearnedPolicy`] keeps (16 MiB; all are dropped when
/// a batch would pass it).
const PARTIAL_FLOATS: usize = 1 << 22;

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
    tables: Arc<[DistTable]>,
    phi_prior: f32,
    /// Set by [`LearnedPolicy::with_fallback_slack`]; `None`: the default of the mode.
    fallback_slack: Option<f64>,
    cache: HashMap<(u64, u64), [f32; 5]>,
    /// `(global agent, cell)` -> the key of the observation's channels 0-2 there.
    static_keys: HashMap<(u32, Cell), (u64, u64)>,
    cache_limit: usize,
    obs: Vec<f32>,
    scratch: Vec<f32>,
    pending: Vec<(usize, (u64, u64), u8)>,
    /// `(global agent, cell)` -> the offset in `partials` of the native model's first-layer
    /// sum over the observation's channels 0-2 there, which depend on nothing else.
    partial_at: HashMap<(u32, Cell), usize>,
    partials: Vec<f32>,
    starts: Vec<usize>,
    /// The native evaluator's buffers and the logits of the last batch, kept between calls.
    scratch_mlp: Scratch,
    logits: Vec<f32>,
    /// Counters over the policy's life.
    pub stats: LearnedStats,
}

/// Two independently mixed 64-bit hashes of an observation's non-zero values and their
/// positions (the cache key of its agent-and-cell part, channels 0-2).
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

/// A 64-bit finaliser (splitmix64's) of `x` under `seed`.
#[inline]
fn mix(x: u64, seed: u64) -> u64 {
    let mut z = x.wrapping_add(seed).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl<'m> LearnedPolicy<'m> {
    /// The policy of an instance on `grid` with these goals (dense cells), using `model`, with
    /// `phi_prior >= 0` added to the optimal policy's action.
    pub fn new(model: &'m PolicyModel, grid: Arc<Grid>, goals: &[Cell], phi_prior: f32) -> LearnedPolicy<'m> {
        let tables = goals.iter().map(|&g| DistTable::new(&grid, g)).collect();
        LearnedPolicy::with_tables(model, grid, tables, phi_prior)
    }

    /// [`LearnedPolicy::new`] with the agents' distance tables already built (`tables[i]`
    /// towards agent `i`'s goal, as [`crate::Instance::dist_tables`] builds them), to share
    /// with the search through [`crate::solve_with_tables`] instead of building them twice.
    pub fn with_tables(
        model: &'m PolicyModel,
        grid: Arc<Grid>,
        tables: Arc<[DistTable]>,
        phi_prior: f32,
    ) -> LearnedPolicy<'m> {
        LearnedPolicy {
            model,
            grid,
            tables,
            phi_prior,
            fallback_slack: None,
            cache: HashMap::new(),
            static_keys: HashMap::new(),
            cache_limit: 1 << 20,
            obs: Vec::new(),
            scratch: vec![0.0; LOCAL_LEN],
            pending: Vec::new(),
            partial_at: HashMap::new(),
            partials: Vec::new(),
            starts: Vec::new(),
            scratch_mlp: Scratch::default(),
            logits: Vec::new(),
            stats: LearnedStats::default(),
        }
    }
}

impl LearnedPolicy<'_> {
    /// The same policy with another fallback slack (`>= 0`; checked by the search), in every
    /// mode.
    pub fn with_fallback_slack(mut self, slack: f64) -> Self {
        self.fallback_slack = Some(slack);
        self
    }

    /// The cache key of local agent `j`'s observation, built from its content without building
    /// it: the agent-and-cell part (channels 0-2) is hashed once per agent and cell, the other
    /// agents' entries (channels 3-7) are summed as a multiset of mixed (index, value) pairs.
    /// Equal observations give equal keys.
    fn key(&mut self, agents: &[u32], config: &[Cell], j: usize) -> (u64, u64) {
        let builder = LocalObs::new(&self.grid, &self.tables);
        let (global, here) = (agents[j], config[j]);
        let scratch = &mut self.scratch;
        let (mut h1, mut h2) = *self.static_keys.entry((global, here)).or_insert_with(|| {
            builder.fill_static(global, here, scratch);
            key_of(scratch)
        });
        builder.others(agents, config, j, |i, v| {
            let x = ((i as u64) << 32) | u64::from(v.to_bits());
            h1 = h1.wrapping_add(mix(x, 0x6a09_e667_f3bc_c908));
            h2 = h2.wrapping_add(mix(x, 0xbb67_ae85_84ca_a73b));
        });
        (h1, h2)
    }
}

impl IndividualPolicy for LearnedPolicy<'_> {
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> Result<()> {
        self.pending.clear();
        self.obs.resize((ask.len() + 1) * LOCAL_LEN, 0.0);
        if self.static_keys.len() + ask.len() > self.cache_limit {
            self.static_keys.clear();
        }
        for (k, &j) in ask.iter().enumerate() {
            let j = j as usize;
            let (global, here) = (agents[j], config[j]);
            let key = self.key(agents, config, j);
            if let Some(&s) = self.cache.get(&key) {
                self.stats.cache_hits += 1;
                out[k] = Answer::Scores(s);
                continue;
            }
            let slot = self.pending.len();
            LocalObs::new(&self.grid, &self.tables).fill(
                agents,
                config,
                j,
                &mut self.obs[slot * LOCAL_LEN..(slot + 1) * LOCAL_LEN],
            );
            let phi = self.tables[global as usize].phi(here);
            let phi_action = self.grid.action_between(here, phi).map_or(0, |a| a as u8);
            self.pending.push((k, key, phi_action));
        }
        if self.pending.is_empty() {
            return Ok(());
        }
        let b = self.pending.len();
        let t0 = Instant::now();
        match &self.model.mlp {
            Some(mlp) => {
                // The first layer's sum over channels 0-2 is kept per agent and cell: a repeat
                // sums only the other agents' channels (the same logits, bit for bit).
                let len = mlp.partial_len();
                if self.partials.len() + b * len > PARTIAL_FLOATS {
                    self.partials.clear();
                    self.partial_at.clear();
                }
                self.starts.clear();
                for (slot, &(k, _, _)) in self.pending.iter().enumerate() {
                    let j = ask[k] as usize;
                    let at = *self.partial_at.entry((agents[j], config[j])).or_insert_with(|| {
                        let at = self.partials.len();
                        let x = &self.obs[slot * LOCAL_LEN..slot * LOCAL_LEN + STATIC_LEN];
                        mlp.partial(x, &mut self.partials, &mut self.scratch_mlp);
                        at
                    });
                    self.starts.push(at);
                }
                let (partials, starts) = (&self.partials, &self.starts);
                mlp.run_from(
                    &self.obs[..b * LOCAL_LEN],
                    b,
                    STATIC_LEN,
                    |k| &partials[starts[k]..starts[k] + len],
                    &mut self.scratch_mlp,
                    &mut self.logits,
                );
            }
            None => self.logits = self.model.run(&self.obs[..b * LOCAL_LEN], b)?,
        }
        self.stats.model_s += t0.elapsed().as_secs_f64();
        self.stats.predictions += b as u64;
        if self.cache.len() + b > self.cache_limit {
            self.cache.clear();
        }
        for (row, &(k, key, phi_action)) in self.logits.chunks_exact(5).zip(&self.pending) {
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

    fn fallback_slack(&self, mode: PolicyMode) -> Option<f64> {
        Some(self.fallback_slack.unwrap_or_else(|| learned_fallback_slack(mode)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use std::collections::HashMap as StdMap;
    use std::path::Path;

    /// The 968 -> 128 -> 64 -> 5 model, the default before the 32-wide one, no longer shipped:
    /// archived beside its experiment page (docs/model-card.md, "Archived models").
    const WIDE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/experiments/defaults/lmstar-local.onnx");

    fn shipped() -> PolicyModel {
        PolicyModel::load(Path::new(WIDE)).expect("the archived wide model loads")
    }

    /// A 10 x 10 map with a few walls, `n` goals and random distinct cells for `n` agents.
    fn setup(rng: &mut Rng, n: usize) -> (Arc<Grid>, Vec<Cell>) {
        let free: Vec<bool> = (0..100).map(|c| !matches!(c, 23 | 24 | 25 | 56 | 66 | 76)).collect();
        let grid = Arc::new(Grid::new(10, 10, free).unwrap());
        let mut cells: Vec<Cell> = (0..100).filter(|&c| grid.is_free(c)).collect();
        rng.shuffle(&mut cells);
        (grid, cells[..n].to_vec())
    }

    /// The observations of agents 0-11 (`obs.len() == 12 * LOCAL_LEN`) on 12 random distinct
    /// cells of `free` (shuffled in place).
    fn random_batch(rng: &mut Rng, grid: &Grid, tables: &[DistTable], free: &mut [Cell], obs: &mut [f32]) {
        let agents: Vec<u32> = (0..12).collect();
        rng.shuffle(free);
        for (j, o) in obs.chunks_exact_mut(LOCAL_LEN).enumerate() {
            LocalObs::new(grid, tables).fill(&agents, &free[..12], j, o);
        }
    }

    #[test]
    fn the_fallback_slack_defaults_by_mode_and_a_set_one_holds_in_every_mode() {
        let model = shipped();
        let (grid, goals) = setup(&mut Rng::new(1), 2);
        let policy = LearnedPolicy::new(&model, grid.clone(), &goals, 0.0);
        assert_eq!(policy.fallback_slack(PolicyMode::Free), Some(f64::INFINITY));
        assert_eq!(policy.fallback_slack(PolicyMode::TieBreak), Some(f64::INFINITY));
        assert_eq!(policy.fallback_slack(PolicyMode::Bounded), Some(20.0));
        let policy = policy.with_fallback_slack(3.0);
        for mode in [PolicyMode::Free, PolicyMode::TieBreak, PolicyMode::Bounded] {
            assert_eq!(policy.fallback_slack(mode), Some(3.0));
        }
    }

    #[test]
    fn cache_keys_are_equal_exactly_when_observations_are() {
        let model = shipped();
        let mut rng = Rng::new(7);
        let (grid, goals) = setup(&mut rng, 4);
        let mut policy = LearnedPolicy::new(&model, grid.clone(), &goals, 0.0);
        let free: Vec<Cell> = (0..100).filter(|&c| grid.is_free(c)).collect();
        let agents: Vec<u32> = (0..4).collect();
        let (mut by_key, mut by_obs) = (StdMap::new(), StdMap::new());
        let mut obs = vec![0f32; LOCAL_LEN];
        let mut repeated = 0;
        for _ in 0..20_000 {
            // Agents 0-3 on distinct cells of the top-left 5 x 5 corner (many repeated windows).
            let mut corner: Vec<Cell> = free.iter().copied().filter(|&c| c % 10 < 5 && c / 10 < 5).collect();
            rng.shuffle(&mut corner);
            let config = &corner[..4];
            for j in 0..4 {
                let key = policy.key(&agents, config, j);
                LocalObs::new(&grid, &policy.tables).fill(&agents, config, j, &mut obs);
                let bits: Vec<u32> = obs.iter().map(|x| x.to_bits()).collect();
                if let Some(seen) = by_key.insert(key, bits.clone()) {
                    assert_eq!(seen, bits, "two different observations share a cache key");
                    repeated += 1;
                }
                if let Some(seen) = by_obs.insert(bits, key) {
                    assert_eq!(seen, key, "one observation has two cache keys");
                }
            }
        }
        assert!(repeated > 1000, "the test should see repeated observations ({repeated})");
    }

    #[test]
    fn the_native_mlp_matches_tract_on_real_observations() {
        let model = shipped();
        assert!(model.native(), "the shipped MLP should run natively");
        let mut rng = Rng::new(3);
        let (grid, goals) = setup(&mut rng, 12);
        let tables: Vec<DistTable> = goals.iter().map(|&g| DistTable::new(&grid, g)).collect();
        let mut free: Vec<Cell> = (0..100).filter(|&c| grid.is_free(c)).collect();
        let mut obs = vec![0f32; 12 * LOCAL_LEN];
        for _ in 0..20 {
            random_batch(&mut rng, &grid, &tables, &mut free, &mut obs);
            for b in [1, 5, 12] {
                let native = model.run(&obs[..b * LOCAL_LEN], b).unwrap();
                let reference = model.run_tract(&obs[..b * LOCAL_LEN], b).unwrap();
                for (a, r) in native.iter().zip(&reference) {
                    assert!((a - r).abs() <= 1e-4 * (1.0 + r.abs()), "native {a} vs tract {r}");
                }
            }
        }
    }

    #[test]
    fn every_kernel_gives_the_same_logits_bit_for_bit_on_real_observations() {
        // Two widths (the archived 128 / 64 model and the shipped 32 / 32 one), 40 batches of up
        // to 12 agents' observations on a walled map; each kernel the CPU has against the
        // portable one (on a CPU without AVX2 this checks only that asking for a missing kernel
        // falls back to the portable one).
        let shipped32 = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/lmstar/models/lmstar-local-32.onnx");
        for name in [WIDE, shipped32] {
            let load = || PolicyModel::load(Path::new(name)).expect("the model loads");
            let portable = load().with_kernel(Kernel::Portable);
            assert_eq!(portable.kernel(), Some(Kernel::Portable));
            assert_eq!(load().kernel(), Some(Kernel::detect()));
            let mut rng = Rng::new(9);
            let (grid, goals) = setup(&mut rng, 12);
            let tables: Vec<DistTable> = goals.iter().map(|&g| DistTable::new(&grid, g)).collect();
            let mut free: Vec<Cell> = (0..100).filter(|&c| grid.is_free(c)).collect();
            let mut obs = vec![0f32; 12 * LOCAL_LEN];
            for kernel in [Kernel::Avx2, Kernel::Avx512] {
                let other = load().with_kernel(kernel);
                for round in 0..40 {
                    random_batch(&mut rng, &grid, &tables, &mut free, &mut obs);
                    let b = 1 + round % 12;
                    let bits = |m: &PolicyModel| -> Vec<u32> {
                        m.run(&obs[..b * LOCAL_LEN], b).unwrap().iter().map(|x| x.to_bits()).collect()
                    };
                    assert_eq!(bits(&other), bits(&portable), "{name}, {}, round {round}", kernel.as_str());
                }
            }
        }
    }

    #[test]
    fn kept_first_layer_sums_give_the_scores_of_whole_observations_bit_for_bit() {
        // Agents 0-5 on cells of the top-left 5 x 5 corner: each agent comes back to the same
        // cell among other neighbours, so most predictions start from a kept sum.
        let model = shipped();
        let mut rng = Rng::new(5);
        let (grid, goals) = setup(&mut rng, 6);
        let mut policy = LearnedPolicy::new(&model, grid.clone(), &goals, 0.5);
        let tables: Vec<DistTable> = goals.iter().map(|&g| DistTable::new(&grid, g)).collect();
        let agents: Vec<u32> = (0..6).collect();
        let ask: Vec<u32> = (0..6).collect();
        let mut obs = vec![0f32; LOCAL_LEN];
        let mut out = [Answer::Action(0); 6];
        for _ in 0..300 {
            let mut corner: Vec<Cell> = (0..100).filter(|&c| grid.is_free(c) && c % 10 < 5 && c / 10 < 5).collect();
            rng.shuffle(&mut corner);
            let config = &corner[..6];
            policy.answer(&agents, config, &ask, &mut out).unwrap();
            for j in 0..6 {
                LocalObs::new(&grid, &tables).fill(&agents, config, j, &mut obs);
                let logits = model.mlp.as_ref().unwrap().run(&obs, 1);
                let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let lse = max + logits.iter().map(|&x| (x - max).exp()).sum::<f32>().ln();
                let mut want = [0f32; 5];
                for (w, &x) in want.iter_mut().zip(&logits) {
                    *w = x - lse;
                }
                let phi = grid.action_between(config[j], tables[j].phi(config[j])).map_or(0, |a| a as usize);
                want[phi] += 0.5;
                let Answer::Scores(got) = out[j] else { panic!("agent {j}: not scores") };
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "agent {j} at {}", config[j]);
            }
        }
        let kept = policy.partial_at.len() as u64;
        assert!(policy.stats.predictions > 2 * kept, "{} predictions, {kept} kept sums", policy.stats.predictions);
    }

    #[test]
    fn tables_shared_with_the_search_give_the_solve_of_tables_built_twice() {
        use crate::mstar::{solve, solve_with_tables, PlannerKind, SolveOptions};
        use crate::policy::{BasePolicy, PolicyOptions};
        use crate::Instance;
        let model = shipped();
        let mut rng = Rng::new(9);
        let (grid, cells) = setup(&mut rng, 12);
        let inst = Instance::from_cells(grid.clone(), cells[..6].to_vec(), cells[6..].to_vec()).unwrap();
        for (planner, mode, race) in [
            (PlannerKind::MStar, PolicyMode::Bounded, None),
            (PlannerKind::ODRMStar, PolicyMode::TieBreak, None),
            (PlannerKind::ODRMStar, PolicyMode::Bounded, Some(1)),
        ] {
            let opts = SolveOptions {
                planner,
                inflation: 1.1,
                race,
                policy: PolicyOptions {
                    base: BasePolicy::Avoid,
                    mode,
                    gate_radius: Some(2),
                    ..PolicyOptions::default()
                },
                ..SolveOptions::default()
            };
            let mut own = LearnedPolicy::new(&model, grid.clone(), inst.goals(), 0.0);
            let built_twice = solve(&inst, &opts, Some(&mut own)).unwrap();
            let tables: Arc<[DistTable]> = inst.dist_tables().into();
            let mut shared = LearnedPolicy::with_tables(&model, grid.clone(), tables.clone(), 0.0);
            let once = solve_with_tables(&inst, &tables, &opts, Some(&mut shared)).unwrap();
            assert_eq!(once.status, built_twice.status, "{planner:?} {mode:?}");
            assert_eq!(once.paths, built_twice.paths, "{planner:?} {mode:?}");
            assert_eq!(once.stats.expanded, built_twice.stats.expanded, "{planner:?} {mode:?}");
            assert_eq!(shared.stats.predictions, own.stats.predictions, "{planner:?} {mode:?}");
            assert!(shared.stats.predictions > 0, "{planner:?} {mode:?}: the model should be asked");
        }
        // Tables that are not the instance's are errors, not wrong answers.
        let opts = SolveOptions::default();
        let tables = inst.dist_tables();
        let err = solve_with_tables(&inst, &tables[..5], &opts, None).unwrap_err().to_string();
        assert!(err.contains("5 distance tables for 6 agents"), "{err}");
        let mut swapped = inst.dist_tables();
        swapped.swap(1, 2);
        let err = solve_with_tables(&inst, &swapped, &opts, None).unwrap_err().to_string();
        assert!(err.contains("distance table 1 leads to cell"), "{err}");
    }

    #[test]
    fn a_wrong_number_of_values_is_an_error() {
        let model = shipped();
        assert!(model.run(&[0.0; 10], 1).is_err());
    }
}

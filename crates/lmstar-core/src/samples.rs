//! Training samples rebuilt on the fly from solved instances (spec section 5).
//!
//! A sample is `(instance, t, agent)`: the observation of `agent` in the expert's joint
//! configuration at time `t`, labelled with the expert's move from `t` to `t + 1`. Only solved
//! instances are stored (map, goals, joint path); [`SampleBuilder`] keeps the observation
//! tables of the most recently used instances, so a batch drawn from instances already seen
//! costs copies only. Batches grouped by instance (the data set's shuffle windows) hit the
//! cache almost always.

use std::sync::Arc;

use hashbrown::HashMap;

use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid};
use crate::obs::{ObsTables, OBS_LEN};

/// One solved instance.
#[derive(Clone, Debug)]
struct Solved {
    grid: Arc<Grid>,
    goals: Vec<Cell>,
    /// Joint configurations, time-major: `steps * n` cells.
    cells: Vec<Cell>,
    steps: usize,
}

/// Builds batches of training observations and labels from solved instances.
#[derive(Debug)]
pub struct SampleBuilder {
    instances: Vec<Solved>,
    cache: HashMap<u32, (Arc<ObsTables>, u64)>,
    capacity: usize,
    clock: u64,
}

/// The expert's action between two cells of a grid of width `w` (`None` if not a legal move).
fn action(from: Cell, to: Cell, w: usize) -> Option<u8> {
    match to as i64 - from as i64 {
        0 => Some(0),
        d if d == -(w as i64) => Some(1),
        d if d == w as i64 => Some(2),
        -1 if from as usize % w != 0 => Some(3),
        1 if (from as usize + 1) % w != 0 => Some(4),
        _ => None,
    }
}

impl SampleBuilder {
    /// An empty builder caching the tables of up to `capacity` instances (at least 1).
    pub fn new(capacity: usize) -> SampleBuilder {
        SampleBuilder { instances: Vec::new(), cache: HashMap::new(), capacity: capacity.max(1), clock: 0 }
    }

    /// Number of instances added.
    pub fn len(&self) -> usize {
        self.instances.len()
    }

    /// Whether no instance was added.
    pub fn is_empty(&self) -> bool {
        self.instances.is_empty()
    }

    /// Adds a solved instance: `paths[t][i]` is agent `i`'s dense cell at time `t`
    /// (`t = 0..=T`, every agent's path padded to the makespan). Returns its index.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if the map is larger than the observation, the shapes
    /// disagree, a cell is blocked or off the map, or a step is not a legal move.
    pub fn add(&mut self, grid: Arc<Grid>, goals: Vec<Cell>, cells: Vec<Cell>, steps: usize) -> Result<usize> {
        let n = goals.len();
        let bad = |msg: String| Err(CoreError::InvalidArgument(format!("instance {}: {msg}", self.instances.len())));
        if n == 0 || steps < 2 || cells.len() != steps * n {
            return bad(format!("{} cells for {n} agents over {steps} time steps (need at least 2 steps)", cells.len()));
        }
        let w = grid.width();
        for (k, &c) in cells.iter().enumerate() {
            if c as usize >= grid.num_cells() || !grid.is_free(c) {
                return bad(format!("agent {} at t = {} is not on a free cell", k % n, k / n));
            }
            if k >= n && action(cells[k - n], c, w).is_none() {
                return bad(format!("agent {} does not make a legal move from t = {} to t = {}", k % n, k / n - 1, k / n));
            }
        }
        for (i, &g) in goals.iter().enumerate() {
            if cells[(steps - 1) * n + i] != g {
                return bad(format!("agent {i} does not end on its goal"));
            }
        }
        // Checks the size and the goals once, here, rather than at the first batch.
        if let Err(e) = ObsTables::new(&grid, &goals) {
            return bad(e.to_string());
        }
        self.instances.push(Solved { grid, goals, cells, steps });
        Ok(self.instances.len() - 1)
    }

    /// `(agents, time steps including t = 0)` of instance `k`.
    pub fn shape(&self, k: usize) -> Option<(usize, usize)> {
        self.instances.get(k).map(|s| (s.goals.len(), s.steps))
    }

    fn tables(&mut self, k: u32) -> Result<Arc<ObsTables>> {
        self.clock += 1;
        if let Some((t, used)) = self.cache.get_mut(&k) {
            *used = self.clock;
            return Ok(t.clone());
        }
        if self.cache.len() >= self.capacity {
            if let Some(oldest) = self.cache.iter().min_by_key(|(_, (_, used))| *used).map(|(&key, _)| key) {
                self.cache.remove(&oldest);
            }
        }
        let s = &self.instances[k as usize];
        let t = Arc::new(ObsTables::new(&s.grid, &s.goals)?);
        self.cache.insert(k, (t.clone(), self.clock));
        Ok(t)
    }

    /// Fills a batch: sample `b` is `(instance[b], t[b], agent[b])`. Writes its observation to
    /// `obs[b * OBS_LEN..]`, the expert's action `t -> t + 1` to `expert[b]` and the individual
    /// optimal policy's action to `optimal[b]`.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for an index out of range (`t` must be below the last
    /// time step) or output buffers of the wrong length.
    pub fn fill(
        &mut self,
        instance: &[u32],
        t: &[u32],
        agent: &[u32],
        obs: &mut [f32],
        expert: &mut [u8],
        optimal: &mut [u8],
    ) -> Result<()> {
        obs.fill(0.0);
        self.fill_zeroed(instance, t, agent, obs, expert, optimal)
    }

    /// [`SampleBuilder::fill`] into an `obs` that is already all zeros (skips clearing it).
    ///
    /// # Errors
    /// As [`SampleBuilder::fill`].
    pub fn fill_zeroed(
        &mut self,
        instance: &[u32],
        t: &[u32],
        agent: &[u32],
        obs: &mut [f32],
        expert: &mut [u8],
        optimal: &mut [u8],
    ) -> Result<()> {
        let b = instance.len();
        if t.len() != b || agent.len() != b || obs.len() != b * OBS_LEN || expert.len() != b || optimal.len() != b {
            return Err(CoreError::InvalidArgument("sample index arrays and outputs must have one entry per sample".into()));
        }
        for j in 0..b {
            let (k, tt, a) = (instance[j] as usize, t[j] as usize, agent[j] as usize);
            let Some((n, steps)) = self.shape(k) else {
                return Err(CoreError::InvalidArgument(format!("sample {j}: instance {k} out of range ({} instances)", self.len())));
            };
            if a >= n || tt + 1 >= steps {
                return Err(CoreError::InvalidArgument(format!(
                    "sample {j}: (t = {tt}, agent = {a}) out of range for instance {k} ({n} agents, t < {})",
                    steps - 1
                )));
            }
        }
        for j in 0..b {
            let (k, tt, a) = (instance[j] as usize, t[j] as usize, agent[j] as usize);
            let tables = self.tables(k as u32)?;
            let s = &self.instances[k];
            let n = s.goals.len();
            let now = &s.cells[tt * n..(tt + 1) * n];
            let members: Vec<usize> = (0..n).collect();
            tables.fill_zeroed(&members, now, &[a], &mut obs[j * OBS_LEN..(j + 1) * OBS_LEN]);
            expert[j] = action(now[a], s.cells[(tt + 1) * n + a], s.grid.width()).unwrap_or(0);
            optimal[j] = tables.optimal_action(a, now[a]);
        }
        Ok(())
    }
}

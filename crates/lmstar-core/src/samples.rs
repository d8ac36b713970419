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

use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid, NO_CELL};
use crate::obs::local::{LocalObs, LOCAL_LEN};
use crate::obs::{ObsTables, OBS_LEN};
use crate::policy::avoid::Avoid;
use crate::policy::is_shortest;
use crate::policy::paths::Paths;

/// One solved instance.
#[derive(Clone, Debug)]
struct Solved {
    grid: Arc<Grid>,
    goals: Vec<Cell>,
    /// Joint configurations, time-major: `steps * n` cells.
    cells: Vec<Cell>,
    steps: usize,
}

/// Which observation a [`SampleBuilder`] builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsKind {
    /// The paper's 10 x 32 x 32 observation ([`SampleBuilder::fill`]; maps up to 32 x 32).
    Paper,
    /// The agent-centred window ([`SampleBuilder::fill_local`]; any map size).
    Local,
}

/// Per-instance tables of a [`SampleBuilder`].
#[derive(Debug)]
enum Tables {
    Paper(Arc<ObsTables>),
    Local(Arc<Vec<DistTable>>),
}

/// The labels of a batch of agent-centred samples ([`SampleBuilder::fill_local`]), one entry
/// per sample (`shortest`: five per sample).
#[derive(Debug)]
pub struct LocalLabels<'a> {
    /// The expert's action `t -> t + 1`.
    pub expert: &'a mut [u8],
    /// `phi_i`'s action.
    pub optimal: &'a mut [u8],
    /// The `avoid` policy's action at its defaults (all agents of the configuration free, the
    /// paths it follows chosen from this configuration).
    pub avoid: &'a mut [u8],
    /// `shortest[5 b + a]`: whether action `a` is a shortest move (waiting on the goal included).
    pub shortest: &'a mut [u8],
    /// Whether another agent is within the radius given to `fill_local`.
    pub interacting: &'a mut [u8],
}

/// Builds batches of training observations and labels from solved instances.
#[derive(Debug)]
pub struct SampleBuilder {
    instances: Vec<Solved>,
    cache: HashMap<u32, (Tables, u64)>,
    capacity: usize,
    clock: u64,
    kind: ObsKind,
}

/// The label of the move `from -> to` between free cells of `grid`: its action index (0 wait,
/// 1 up, 2 down, 3 left, 4 right), or 0 if it is not a legal move.
fn label(grid: &Grid, from: Cell, to: Cell) -> u8 {
    grid.action_between(from, to).map_or(0, |a| a as u8)
}

impl SampleBuilder {
    /// An empty builder of the paper's observation caching the tables of up to `capacity`
    /// instances (at least 1).
    pub fn new(capacity: usize) -> SampleBuilder {
        SampleBuilder::with_kind(capacity, ObsKind::Paper)
    }

    /// An empty builder of observations of `kind`.
    pub fn with_kind(capacity: usize, kind: ObsKind) -> SampleBuilder {
        SampleBuilder { instances: Vec::new(), cache: HashMap::new(), capacity: capacity.max(1), clock: 0, kind }
    }

    /// The observation this builder builds.
    pub fn kind(&self) -> ObsKind {
        self.kind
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
            return bad(format!(
                "{} cells for {n} agents over {steps} time steps (need at least 2 steps)",
                cells.len()
            ));
        }
        for (k, &c) in cells.iter().enumerate() {
            if c as usize >= grid.num_cells() || !grid.is_free(c) {
                return bad(format!("agent {} at t = {} is not on a free cell", k % n, k / n));
            }
            if k >= n && grid.action_between(cells[k - n], c).is_none() {
                return bad(format!(
                    "agent {} does not make a legal move from t = {} to t = {}",
                    k % n,
                    k / n - 1,
                    k / n
                ));
            }
        }
        for (i, &g) in goals.iter().enumerate() {
            if cells[(steps - 1) * n + i] != g {
                return bad(format!("agent {i} does not end on its goal"));
            }
        }
        // Checks the size and the goals once, here, rather than at the first batch.
        if self.kind == ObsKind::Paper {
            if let Err(e) = ObsTables::new(&grid, &goals) {
                return bad(e.to_string());
            }
        }
        self.instances.push(Solved { grid, goals, cells, steps });
        Ok(self.instances.len() - 1)
    }

    /// `(agents, time steps including t = 0)` of instance `k`.
    pub fn shape(&self, k: usize) -> Option<(usize, usize)> {
        self.instances.get(k).map(|s| (s.goals.len(), s.steps))
    }

    fn tables(&mut self, k: u32) -> Result<&Tables> {
        self.clock += 1;
        let clock = self.clock;
        if !self.cache.contains_key(&k) {
            if self.cache.len() >= self.capacity {
                if let Some(oldest) = self.cache.iter().min_by_key(|(_, (_, used))| *used).map(|(&key, _)| key) {
                    self.cache.remove(&oldest);
                }
            }
            let s = &self.instances[k as usize];
            let t = match self.kind {
                ObsKind::Paper => Tables::Paper(Arc::new(ObsTables::new(&s.grid, &s.goals)?)),
                ObsKind::Local => {
                    Tables::Local(Arc::new(s.goals.iter().map(|&g| DistTable::new(&s.grid, g)).collect()))
                }
            };
            self.cache.insert(k, (t, clock));
        }
        let entry = self.cache.get_mut(&k).expect("inserted above");
        entry.1 = clock;
        Ok(&entry.0)
    }

    /// The per-agent distance tables of instance `k` (a builder of [`ObsKind::Local`]).
    fn local_tables(&mut self, k: usize) -> Result<Arc<Vec<DistTable>>> {
        match self.tables(k as u32)? {
            Tables::Local(t) => Ok(t.clone()),
            Tables::Paper(_) => unreachable!("a local builder holds local tables"),
        }
    }

    /// `InvalidArgument(msg)` unless this builder builds observations of `kind`.
    fn require(&self, kind: ObsKind, msg: &str) -> Result<()> {
        if self.kind == kind {
            Ok(())
        } else {
            Err(CoreError::InvalidArgument(msg.into()))
        }
    }

    /// Checks sample indices against the stored instances.
    fn check_samples(&self, instance: &[u32], t: &[u32], agent: &[u32]) -> Result<()> {
        for j in 0..instance.len() {
            let (k, tt, a) = (instance[j] as usize, t[j] as usize, agent[j] as usize);
            let Some((n, steps)) = self.shape(k) else {
                return Err(CoreError::InvalidArgument(format!(
                    "sample {j}: instance {k} out of range ({} instances)",
                    self.len()
                )));
            };
            if a >= n || tt + 1 >= steps {
                return Err(CoreError::InvalidArgument(format!(
                    "sample {j}: (t = {tt}, agent = {a}) out of range for instance {k} ({n} agents, t < {})",
                    steps - 1
                )));
            }
        }
        Ok(())
    }

    /// Look-ahead training targets (a builder of [`ObsKind::Local`]): for sample `b`, among the
    /// agent's shortest moves, one after which following `phi` for `horizon - 1` more steps meets
    /// no other agent's expert path (no vertex or swap conflict within `horizon` steps): the
    /// expert's own move if it is such a move, else the first one in action order; where there
    /// is none, the expert's move. It labels what the search needs from an uncoupled agent (a
    /// shortest move that stays out of the others' way) rather than the expert's arbitrary tie.
    ///
    /// # Errors
    /// As [`SampleBuilder::fill_local`].
    pub fn lookahead_targets(
        &mut self,
        instance: &[u32],
        t: &[u32],
        agent: &[u32],
        horizon: usize,
        out: &mut [u8],
    ) -> Result<()> {
        let b = instance.len();
        self.require(ObsKind::Local, "look-ahead targets need a builder of the local observation")?;
        if t.len() != b || agent.len() != b || out.len() != b {
            return Err(CoreError::InvalidArgument(
                "sample index arrays and outputs must have one entry per sample".into(),
            ));
        }
        self.check_samples(instance, t, agent)?;
        let horizon = horizon.max(1);
        let mut path = Vec::with_capacity(horizon + 1);
        for j in 0..b {
            let (k, tt, a) = (instance[j] as usize, t[j] as usize, agent[j] as usize);
            let tables = self.local_tables(k)?;
            let s = &self.instances[k];
            let n = s.goals.len();
            let at = |time: usize, i: usize| s.cells[time.min(s.steps - 1) * n + i];
            let here = at(tt, a);
            let expert = label(&s.grid, here, at(tt + 1, a));
            let clear = |first: Cell, path: &mut Vec<Cell>| -> bool {
                path.clear();
                path.push(here);
                path.push(first);
                for _ in 1..horizon {
                    let last = *path.last().expect("non-empty");
                    path.push(tables[a].phi(last));
                }
                (1..=horizon).all(|step| {
                    (0..n).all(|i| {
                        i == a || {
                            let (now, before) = (at(tt + step, i), at(tt + step - 1, i));
                            now != path[step] && !(now == path[step - 1] && before == path[step])
                        }
                    })
                })
            };
            let moves = *s.grid.moves(here);
            let candidates: Vec<u8> = (0..5u8)
                .filter(|&x| moves[x as usize] != NO_CELL && is_shortest(&tables[a], here, moves[x as usize]))
                .collect();
            out[j] = if candidates.contains(&expert) && clear(moves[expert as usize], &mut path) {
                expert
            } else {
                candidates.iter().copied().find(|&x| clear(moves[x as usize], &mut path)).unwrap_or(expert)
            };
        }
        Ok(())
    }

    /// Fills a batch of agent-centred samples (a builder of [`ObsKind::Local`]): sample `b` is
    /// `(instance[b], t[b], agent[b])`; its observation goes to `obs[b * LOCAL_LEN..]` and its
    /// labels to `labels`; `radius` is the "interacting" distance.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for an index out of range, outputs of the wrong length, or
    /// a builder of the paper's observation.
    pub fn fill_local(
        &mut self,
        instance: &[u32],
        t: &[u32],
        agent: &[u32],
        radius: u32,
        obs: &mut [f32],
        labels: LocalLabels<'_>,
    ) -> Result<()> {
        let b = instance.len();
        let l = &labels;
        self.require(ObsKind::Local, "this sample builder builds the paper's observation, not the local one")?;
        if t.len() != b
            || agent.len() != b
            || obs.len() != b * LOCAL_LEN
            || l.expert.len() != b
            || l.optimal.len() != b
            || l.avoid.len() != b
            || l.shortest.len() != 5 * b
            || l.interacting.len() != b
        {
            return Err(CoreError::InvalidArgument(
                "sample index arrays and outputs must have one entry per sample".into(),
            ));
        }
        self.check_samples(instance, t, agent)?;
        let LocalLabels { expert, optimal, avoid, shortest, interacting } = labels;
        let mut av = Avoid::new(0);
        let (mut moves, mut ids) = (Vec::new(), Vec::new());
        for j in 0..b {
            let (k, tt, a) = (instance[j] as usize, t[j] as usize, agent[j] as usize);
            let tables = self.local_tables(k)?;
            let s = &self.instances[k];
            let n = s.goals.len();
            let now = &s.cells[tt * n..(tt + 1) * n];
            ids.clear();
            ids.extend(0..n as u32);
            let builder = LocalObs::new(&s.grid, &tables);
            builder.fill(&ids, now, a, &mut obs[j * LOCAL_LEN..(j + 1) * LOCAL_LEN]);
            let here = now[a];
            expert[j] = label(&s.grid, here, s.cells[(tt + 1) * n + a]);
            optimal[j] = label(&s.grid, here, tables[a].phi(here));
            if av.cells() != s.grid.num_cells() {
                av = Avoid::new(s.grid.num_cells());
            }
            moves.resize(n, NO_CELL);
            // `avoid` at its defaults, as a search started from this configuration runs it: it
            // follows the paths chosen from here.
            av.paths = Some(Paths::plan(&s.grid, &tables, now));
            av.moves(&s.grid, &tables, &ids, now, &ids, &mut moves);
            avoid[j] = label(&s.grid, here, moves[a]);
            for (x, &q) in s.grid.moves(here).iter().enumerate() {
                shortest[5 * j + x] = u8::from(q != NO_CELL && is_shortest(&tables[a], here, q));
            }
            interacting[j] = u8::from(builder.interacting(now, a, radius));
        }
        Ok(())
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
            return Err(CoreError::InvalidArgument(
                "sample index arrays and outputs must have one entry per sample".into(),
            ));
        }
        self.require(ObsKind::Paper, "this sample builder builds the local observation, not the paper's")?;
        self.check_samples(instance, t, agent)?;
        for j in 0..b {
            let (k, tt, a) = (instance[j] as usize, t[j] as usize, agent[j] as usize);
            let Tables::Paper(tables) = self.tables(k as u32)? else {
                unreachable!("a paper builder holds paper tables")
            };
            let tables = tables.clone();
            let s = &self.instances[k];
            let n = s.goals.len();
            let now = &s.cells[tt * n..(tt + 1) * n];
            let members: Vec<usize> = (0..n).collect();
            tables.fill_zeroed(&members, now, &[a], &mut obs[j * OBS_LEN..(j + 1) * OBS_LEN]);
            expert[j] = label(&s.grid, now[a], s.cells[(tt + 1) * n + a]);
            optimal[j] = tables.optimal_action(a, now[a]);
        }
        Ok(())
    }
}

//! Observations of the learned policy, training-sample batches and the data-set generators.
//!
//! Coordinates are `(row, col)`; observations are `(B, 10, 32, 32)` (the paper's) or
//! `(B, 8, 11, 11)` (agent-centred) float32 arrays.

use std::sync::Arc;

use lmstar_core::dist::DistTable;
use lmstar_core::gen;
use lmstar_core::grid::{Cell, Grid};
use lmstar_core::obs::local::{LocalObs, LOCAL_CHANNELS, LOCAL_LEN, LOCAL_SIDE};
use lmstar_core::obs::{ObsTables, OBS_CHANNELS, OBS_LEN, OBS_SIDE};
use lmstar_core::samples::{self, LocalLabels, ObsKind};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray4, PyReadonlyArray1, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::convert::{
    agents_arg, cells_to_pairs, grid_from_py, grid_to_py, int_arg, pairs_from_py, pairs_to_py, Pairs,
};
use crate::errors::{invalid, Result};

type Obs<'py> = Bound<'py, PyArray4<f32>>;

/// Dense cells of `(row, col)` pairs, each a free cell of `grid`.
fn free_cells(grid: &Grid, pairs: &[(i64, i64)], name: &str) -> Result<Vec<Cell>> {
    pairs
        .iter()
        .enumerate()
        .map(|(i, &(r, c))| match grid.cell(r, c) {
            Some(cell) if grid.is_free(cell) => Ok(cell),
            Some(_) => Err(invalid(format!("{name}[{i}] = ({r}, {c}) is a blocked cell"))),
            None => Err(invalid(format!(
                "{name}[{i}] = ({r}, {c}) is outside the {}x{} map (rows x columns)",
                grid.height(),
                grid.width()
            ))),
        })
        .collect()
}

/// Indices `0 <= i < bound` from an optional sequence (default: all).
fn indices(obj: Option<&Bound<'_, PyAny>>, bound: usize, name: &str, what: &str) -> Result<Vec<usize>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok((0..bound).collect());
    };
    let values: Vec<i64> =
        obj.extract().map_err(|_| invalid(format!("{name} must be a sequence of integer indices")))?;
    values
        .iter()
        .map(|&v| {
            if v < 0 || v as usize >= bound {
                Err(invalid(format!("{name} holds {v}, outside 0..{bound} ({what})")))
            } else {
                Ok(v as usize)
            }
        })
        .collect()
}

fn to_obs<'py>(py: Python<'py>, values: Vec<f32>, b: usize) -> Result<Obs<'py>> {
    Ok(PyArray1::from_vec(py, values).reshape([b, OBS_CHANNELS, OBS_SIDE, OBS_SIDE])?)
}

fn to_local_obs<'py>(py: Python<'py>, values: Vec<f32>, b: usize) -> Result<Obs<'py>> {
    Ok(PyArray1::from_vec(py, values).reshape([b, LOCAL_CHANNELS, LOCAL_SIDE, LOCAL_SIDE])?)
}

/// Sample index arrays as `u32`.
fn sample_indices(a: &PyReadonlyArray1<'_, i64>, name: &str) -> Result<Vec<u32>> {
    a.as_array()
        .iter()
        .map(|&v| u32::try_from(v).map_err(|_| invalid(format!("{name} holds {v}, not a valid index"))))
        .collect()
}

/// The local-sample batch returned to Python: obs, expert, optimal, avoid, shortest, interacting.
type LocalBatch<'py> = (
    Obs<'py>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray1<bool>>,
);

/// The observation tables of one instance (map + goals), computed once; builds the
/// `(B, 10, 32, 32)` observations of any joint configuration of it.
#[pyclass(module = "lmstar._lmstar", frozen)]
pub struct ObservationBuilder {
    grid: Grid,
    tables: ObsTables,
}

#[pymethods]
impl ObservationBuilder {
    #[new]
    fn new(grid: &Bound<'_, PyAny>, goals: &Bound<'_, PyAny>) -> Result<Self> {
        let grid = grid_from_py(grid, "grid")?;
        let goals = free_cells(&grid, &pairs_from_py(goals, "goals")?, "goals")?;
        let tables = ObsTables::new(&grid, &goals)?;
        Ok(ObservationBuilder { grid, tables })
    }

    /// Number of agents (goals).
    #[getter]
    fn num_agents(&self) -> usize {
        self.tables.num_agents()
    }

    /// Observations of the agents `agents` (indices into `members`, default all) in the joint
    /// configuration where `members[k]` (default `0..N`) stands on `positions[k]`.
    #[pyo3(signature = (positions, agents=None, members=None))]
    fn build<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        agents: Option<&Bound<'py, PyAny>>,
        members: Option<&Bound<'py, PyAny>>,
    ) -> Result<Obs<'py>> {
        let n = self.tables.num_agents();
        let members = indices(members, n, "members", "agent ids")?;
        let mut seen = vec![false; n];
        for &m in &members {
            if std::mem::replace(&mut seen[m], true) {
                return Err(invalid(format!("members holds agent {m} twice")));
            }
        }
        let pairs = pairs_from_py(positions, "positions")?;
        if pairs.len() != members.len() {
            return Err(invalid(format!(
                "positions has {} rows but there are {} members (one (row, col) per member)",
                pairs.len(),
                members.len()
            )));
        }
        let cells = free_cells(&self.grid, &pairs, "positions")?;
        let who = indices(agents, members.len(), "agents", "indices into the members")?;
        let mut out = vec![0.0f32; who.len() * OBS_LEN];
        py.detach(|| self.tables.fill_zeroed(&members, &cells, &who, &mut out));
        to_obs(py, out, who.len())
    }

    /// Actions (0 wait, 1 up, 2 down, 3 left, 4 right) of the individual optimal policies of
    /// `members` (default all agents) from `positions` (one `(row, col)` per member).
    #[pyo3(signature = (positions, members=None))]
    fn optimal_actions<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        members: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyArray1<i64>>> {
        let members = indices(members, self.tables.num_agents(), "members", "agent ids")?;
        let pairs = pairs_from_py(positions, "positions")?;
        if pairs.len() != members.len() {
            return Err(invalid(format!("positions has {} rows for {} agents", pairs.len(), members.len())));
        }
        let cells = free_cells(&self.grid, &pairs, "positions")?;
        let acts: Vec<i64> =
            members.iter().zip(&cells).map(|(&m, &c)| self.tables.optimal_action(m, c) as i64).collect();
        Ok(PyArray1::from_vec(py, acts))
    }
}

/// Training samples rebuilt from solved instances; keeps the tables of up to `capacity`
/// instances. `observation` is `"paper"` (`fill`: 10 x 32 x 32, maps up to 32 x 32) or
/// `"local"` (`fill_local`: the agent-centred 8 x 11 x 11 window, any map size).
#[pyclass(module = "lmstar._lmstar")]
pub struct SampleBuilder {
    inner: samples::SampleBuilder,
}

#[pymethods]
impl SampleBuilder {
    #[new]
    #[pyo3(signature = (capacity=1024, observation="paper"))]
    fn new(capacity: usize, observation: &str) -> Result<Self> {
        let kind = match observation {
            "paper" => ObsKind::Paper,
            "local" => ObsKind::Local,
            other => return Err(invalid(format!("observation must be 'paper' or 'local', got {other:?}"))),
        };
        Ok(SampleBuilder { inner: samples::SampleBuilder::with_kind(capacity, kind) })
    }

    /// Look-ahead targets `(B,)` int64 of the samples: the expert's move if it is a shortest
    /// move that stays clear of the other agents' expert paths for `horizon` steps (following
    /// `phi` after it), else the first such shortest move, else the expert's move (local
    /// builders only).
    #[pyo3(signature = (instance, t, agent, horizon=3))]
    fn lookahead_targets<'py>(
        &mut self,
        py: Python<'py>,
        instance: PyReadonlyArray1<'py, i64>,
        t: PyReadonlyArray1<'py, i64>,
        agent: PyReadonlyArray1<'py, i64>,
        horizon: usize,
    ) -> Result<Bound<'py, PyArray1<i64>>> {
        let (inst, tt, ag) =
            (sample_indices(&instance, "instance")?, sample_indices(&t, "t")?, sample_indices(&agent, "agent")?);
        let mut out = vec![0u8; inst.len()];
        let inner = &mut self.inner;
        py.detach(|| inner.lookahead_targets(&inst, &tt, &ag, horizon, &mut out))?;
        Ok(PyArray1::from_vec(py, out.into_iter().map(i64::from).collect()))
    }

    /// `(obs (B, 8, 11, 11), expert (B,), optimal (B,), avoid (B,), shortest (B, 5) bool,
    /// interacting (B,) bool)` for the samples `(instance[b], t[b], agent[b])`: the
    /// agent-centred observation, the expert's, `phi_i`'s and `avoid`'s actions, which actions
    /// are shortest moves, and whether another agent is within `radius` steps.
    #[pyo3(signature = (instance, t, agent, radius=2))]
    fn fill_local<'py>(
        &mut self,
        py: Python<'py>,
        instance: PyReadonlyArray1<'py, i64>,
        t: PyReadonlyArray1<'py, i64>,
        agent: PyReadonlyArray1<'py, i64>,
        radius: u32,
    ) -> Result<LocalBatch<'py>> {
        let (inst, tt, ag) =
            (sample_indices(&instance, "instance")?, sample_indices(&t, "t")?, sample_indices(&agent, "agent")?);
        let b = inst.len();
        let mut obs = vec![0.0f32; b * LOCAL_LEN];
        let (mut expert, mut optimal, mut avoid, mut shortest, mut interacting) =
            (vec![0u8; b], vec![0u8; b], vec![0u8; b], vec![0u8; 5 * b], vec![0u8; b]);
        let inner = &mut self.inner;
        py.detach(|| {
            let labels = LocalLabels {
                expert: &mut expert,
                optimal: &mut optimal,
                avoid: &mut avoid,
                shortest: &mut shortest,
                interacting: &mut interacting,
            };
            inner.fill_local(&inst, &tt, &ag, radius, &mut obs, labels)
        })?;
        let widen = |v: Vec<u8>| PyArray1::from_vec(py, v.into_iter().map(i64::from).collect());
        let shortest = PyArray1::from_vec(py, shortest.into_iter().map(|x| x != 0).collect()).reshape([b, 5])?;
        let interacting = PyArray1::from_vec(py, interacting.into_iter().map(|x| x != 0).collect());
        Ok((to_local_obs(py, obs, b)?, widen(expert), widen(optimal), widen(avoid), shortest, interacting))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Adds a solved instance; `paths` is `(T + 1, N, 2)` int64 `(row, col)`, time-major.
    /// Returns its index.
    fn add(
        &mut self,
        grid: &Bound<'_, PyAny>,
        goals: &Bound<'_, PyAny>,
        paths: PyReadonlyArray3<'_, i64>,
    ) -> Result<usize> {
        let grid = grid_from_py(grid, "grid")?;
        let goals = free_cells(&grid, &pairs_from_py(goals, "goals")?, "goals")?;
        let arr = paths.as_array();
        let (steps, n, two) = arr.dim();
        if two != 2 || n != goals.len() {
            return Err(invalid(format!(
                "paths must have shape (T + 1, {}, 2), got ({steps}, {n}, {two})",
                goals.len()
            )));
        }
        let mut cells = Vec::with_capacity(steps * n);
        for t in 0..steps {
            for i in 0..n {
                let (r, c) = (arr[[t, i, 0]], arr[[t, i, 1]]);
                let cell = grid
                    .cell(r, c)
                    .ok_or_else(|| invalid(format!("paths[{t}, {i}] = ({r}, {c}) is outside the map")))?;
                cells.push(cell);
            }
        }
        Ok(self.inner.add(Arc::new(grid), goals, cells, steps)?)
    }

    /// `(obs (B, 10, 32, 32) float32, expert action (B,), optimal-policy action (B,))` for the
    /// samples `(instance[b], t[b], agent[b])`.
    #[allow(clippy::type_complexity)]
    fn fill<'py>(
        &mut self,
        py: Python<'py>,
        instance: PyReadonlyArray1<'py, i64>,
        t: PyReadonlyArray1<'py, i64>,
        agent: PyReadonlyArray1<'py, i64>,
    ) -> Result<(Obs<'py>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>)> {
        let (inst, tt, ag) =
            (sample_indices(&instance, "instance")?, sample_indices(&t, "t")?, sample_indices(&agent, "agent")?);
        let b = inst.len();
        let mut obs = vec![0.0f32; b * OBS_LEN];
        let (mut expert, mut optimal) = (vec![0u8; b], vec![0u8; b]);
        let inner = &mut self.inner;
        py.detach(|| inner.fill_zeroed(&inst, &tt, &ag, &mut obs, &mut expert, &mut optimal))?;
        let widen = |v: Vec<u8>| PyArray1::from_vec(py, v.into_iter().map(i64::from).collect());
        Ok((to_obs(py, obs, b)?, widen(expert), widen(optimal)))
    }
}

/// Observations `(len(agents), 10, 32, 32)` float32 of `agents` (default all) in the joint
/// configuration `positions` with goals `goals` (both `(N, 2)` `(row, col)`).
#[pyfunction]
#[pyo3(signature = (grid, positions, goals, agents=None))]
pub fn observations<'py>(
    py: Python<'py>,
    grid: &Bound<'py, PyAny>,
    positions: &Bound<'py, PyAny>,
    goals: &Bound<'py, PyAny>,
    agents: Option<&Bound<'py, PyAny>>,
) -> Result<Obs<'py>> {
    let builder = ObservationBuilder::new(grid, goals)?;
    let n = builder.tables.num_agents();
    let pairs = pairs_from_py(positions, "positions")?;
    if pairs.len() != n {
        return Err(invalid(format!(
            "positions has {} rows but goals has {n} (one (row, col) per agent)",
            pairs.len()
        )));
    }
    builder.build(py, positions, agents, None)
}

/// Agent-centred observations `(len(agents), 8, 11, 11)` float32 of `agents` (default all) in
/// the joint configuration `positions` with goals `goals` (both `(N, 2)` `(row, col)`), on a map
/// of any size.
#[pyfunction]
#[pyo3(signature = (grid, positions, goals, agents=None))]
pub fn local_observations<'py>(
    py: Python<'py>,
    grid: &Bound<'py, PyAny>,
    positions: &Bound<'py, PyAny>,
    goals: &Bound<'py, PyAny>,
    agents: Option<&Bound<'py, PyAny>>,
) -> Result<Obs<'py>> {
    let grid = grid_from_py(grid, "grid")?;
    let goals = free_cells(&grid, &pairs_from_py(goals, "goals")?, "goals")?;
    let cells = free_cells(&grid, &pairs_from_py(positions, "positions")?, "positions")?;
    let n = goals.len();
    if cells.len() != n {
        return Err(invalid(format!(
            "positions has {} rows but goals has {n} (one (row, col) per agent)",
            cells.len()
        )));
    }
    let who = indices(agents, n, "agents", "agent indices")?;
    let tables: Vec<DistTable> = goals.iter().map(|&g| DistTable::new(&grid, g)).collect();
    let ids: Vec<u32> = (0..n as u32).collect();
    let builder = LocalObs::new(&grid, &tables);
    let mut obs = vec![0.0f32; who.len() * LOCAL_LEN];
    for (k, &j) in who.iter().enumerate() {
        builder.fill(&ids, &cells, j, &mut obs[k * LOCAL_LEN..(k + 1) * LOCAL_LEN]);
    }
    to_local_obs(py, obs, who.len())
}

/// Training map `index` of the data set with seed `seed`: `(p, grid)`. Kind `"random"` (every
/// cell blocked with probability p, p drawn from {0, 0.1, ..., 0.5}; at 32 x 32 the paper's
/// maps), `"room"` or `"maze"` (p is then the blocked fraction); `height x width` cells (32 x 32
/// when not given).
#[pyfunction]
#[pyo3(signature = (seed, index, kind = "random", height = None, width = None))]
pub fn training_map<'py>(
    py: Python<'py>,
    seed: &Bound<'py, PyAny>,
    index: &Bound<'py, PyAny>,
    kind: &str,
    height: Option<&Bound<'py, PyAny>>,
    width: Option<&Bound<'py, PyAny>>,
) -> Result<(f64, Bound<'py, PyArray2<bool>>)> {
    let (seed, index) = (u64_arg(seed, "seed")?, u64_arg(index, "index")?);
    let kind = gen::MapKind::from_name(kind)
        .ok_or_else(|| invalid(format!("map kind must be 'random', 'room' or 'maze', got {kind:?}")))?;
    let size = |v: Option<&Bound<'py, PyAny>>, name: &str| match v {
        Some(v) => int_arg(v, name, 1, 1 << 20).map(|v| v as usize),
        None => Ok(gen::MAP_SIZE),
    };
    let (h, w) = (size(height, "height")?, size(width, "width")?);
    let (p, grid) = gen::training_map_of(kind, h, w, seed, index)?;
    Ok((p, grid_to_py(py, &grid)?))
}

/// The unseen test map `index`: 32 x 32 with exactly 20 % blocked cells.
#[pyfunction]
pub fn unseen_map<'py>(
    py: Python<'py>,
    seed: &Bound<'py, PyAny>,
    index: &Bound<'py, PyAny>,
) -> Result<Bound<'py, PyArray2<bool>>> {
    grid_to_py(py, &gen::unseen_map(u64_arg(seed, "seed")?, u64_arg(index, "index")?))
}

/// The `(starts, goals)` of the data-set instance `kind` (`"training"`, `"seen"` or
/// `"unseen"`) with `n` agents on map `index` of the set with seed `seed`.
#[pyfunction]
pub fn dataset_instance<'py>(
    py: Python<'py>,
    kind: &str,
    seed: &Bound<'py, PyAny>,
    index: &Bound<'py, PyAny>,
    grid: &Bound<'py, PyAny>,
    n: &Bound<'py, PyAny>,
) -> Result<(Pairs<'py>, Pairs<'py>)> {
    let (seed, index) = (u64_arg(seed, "seed")?, u64_arg(index, "index")?);
    let grid = Arc::new(grid_from_py(grid, "grid")?);
    let n = agents_arg(n, u32::MAX as i128)?;
    let inst = match kind {
        "training" => gen::training_instance(seed, index, grid, n)?,
        "seen" => gen::seen_instance(seed, index, grid, n)?,
        "unseen" => gen::unseen_instance(seed, index, grid, n)?,
        _ => return Err(invalid(format!("kind must be 'training', 'seen' or 'unseen', got {kind:?}"))),
    };
    let g = inst.grid();
    Ok((pairs_to_py(py, &cells_to_pairs(g, inst.starts()))?, pairs_to_py(py, &cells_to_pairs(g, inst.goals()))?))
}

fn u64_arg(obj: &Bound<'_, PyAny>, name: &str) -> Result<u64> {
    Ok(int_arg(obj, name, 0, u64::MAX as i128)? as u64)
}

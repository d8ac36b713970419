//! A validated MAPF instance: a grid, N starts and N goals.

use std::sync::Arc;

use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid};

/// A validated instance. Starts are pairwise distinct, goals are pairwise distinct, every
/// start and goal is a free cell and every goal is reachable from its start.
#[derive(Clone, Debug)]
pub struct Instance {
    grid: Arc<Grid>,
    starts: Vec<Cell>,
    goals: Vec<Cell>,
}

/// Converts `(row, col)` pairs to cells, with an error naming the agent and role on failure.
fn to_cells(grid: &Grid, cells: &[(i64, i64)], role: &str) -> Result<Vec<Cell>> {
    cells
        .iter()
        .enumerate()
        .map(|(i, &(r, c))| {
            let cell = grid.cell(r, c).ok_or_else(|| {
                CoreError::InvalidInstance(format!(
                    "agent {i}: {role} (row {r}, col {c}) is outside the {}x{} map",
                    grid.height(),
                    grid.width()
                ))
            })?;
            if !grid.is_free(cell) {
                return Err(CoreError::InvalidInstance(format!(
                    "agent {i}: {role} (row {r}, col {c}) is a blocked cell"
                )));
            }
            Ok(cell)
        })
        .collect()
}

fn check_distinct(grid: &Grid, cells: &[Cell], role: &str) -> Result<()> {
    let mut owner = vec![u32::MAX; grid.num_cells()];
    for (i, &c) in cells.iter().enumerate() {
        let o = &mut owner[c as usize];
        if *o != u32::MAX {
            let (r, col) = grid.row_col(c);
            return Err(CoreError::InvalidInstance(format!(
                "agents {} and {i} have the same {role} (row {r}, col {col})",
                *o
            )));
        }
        *o = i as u32;
    }
    Ok(())
}

impl Instance {
    /// Builds and validates an instance from `(row, col)` starts and goals.
    pub fn new(grid: Arc<Grid>, starts: &[(i64, i64)], goals: &[(i64, i64)]) -> Result<Instance> {
        if starts.len() != goals.len() {
            return Err(CoreError::InvalidInstance(format!("{} starts but {} goals", starts.len(), goals.len())));
        }
        let s = to_cells(&grid, starts, "start")?;
        let g = to_cells(&grid, goals, "goal")?;
        Instance::from_cells(grid, s, g)
    }

    /// Builds and validates an instance from cell indices.
    pub fn from_cells(grid: Arc<Grid>, starts: Vec<Cell>, goals: Vec<Cell>) -> Result<Instance> {
        if starts.is_empty() {
            return Err(CoreError::InvalidInstance("an instance needs at least one agent".into()));
        }
        if starts.len() != goals.len() {
            return Err(CoreError::InvalidInstance(format!("{} starts but {} goals", starts.len(), goals.len())));
        }
        for (role, cells) in [("start", &starts), ("goal", &goals)] {
            for (i, &c) in cells.iter().enumerate() {
                if c as usize >= grid.num_cells() || !grid.is_free(c) {
                    return Err(CoreError::InvalidInstance(format!(
                        "agent {i}: {role} cell {c} is outside the map or blocked"
                    )));
                }
            }
        }
        check_distinct(&grid, &starts, "start")?;
        check_distinct(&grid, &goals, "goal")?;
        let comp = components(&grid);
        for (i, (&s, &g)) in starts.iter().zip(&goals).enumerate() {
            if comp[s as usize] != comp[g as usize] {
                let (sr, sc) = grid.row_col(s);
                let (gr, gc) = grid.row_col(g);
                return Err(CoreError::InvalidInstance(format!(
                    "agent {i}: goal (row {gr}, col {gc}) is unreachable from start (row {sr}, col {sc})"
                )));
            }
        }
        Ok(Instance { grid, starts, goals })
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// The shared grid handle.
    pub fn grid_arc(&self) -> &Arc<Grid> {
        &self.grid
    }
    /// Number of agents.
    pub fn num_agents(&self) -> usize {
        self.starts.len()
    }
    /// Start cells.
    pub fn starts(&self) -> &[Cell] {
        &self.starts
    }
    /// Goal cells.
    pub fn goals(&self) -> &[Cell] {
        &self.goals
    }
    /// A copy of this instance keeping only the first `k` agents.
    pub fn first_agents(&self, k: usize) -> Result<Instance> {
        if k == 0 || k > self.num_agents() {
            return Err(CoreError::InvalidArgument(format!(
                "asked for the first {k} agents of an instance with {}",
                self.num_agents()
            )));
        }
        Ok(Instance { grid: self.grid.clone(), starts: self.starts[..k].to_vec(), goals: self.goals[..k].to_vec() })
    }
    /// One BFS distance table per agent (towards its goal).
    pub fn dist_tables(&self) -> Vec<DistTable> {
        self.goals.iter().map(|&g| DistTable::new(&self.grid, g)).collect()
    }
}

/// Connected-component label of every cell (blocked cells get `u32::MAX`).
pub fn components(grid: &Grid) -> Vec<u32> {
    let n = grid.num_cells();
    let mut label = vec![u32::MAX; n];
    let mut next = 0u32;
    let mut stack = Vec::new();
    for s in 0..n as Cell {
        if !grid.is_free(s) || label[s as usize] != u32::MAX {
            continue;
        }
        label[s as usize] = next;
        stack.push(s);
        while let Some(c) = stack.pop() {
            for &m in &grid.moves(c)[1..] {
                if m != crate::grid::NO_CELL && label[m as usize] == u32::MAX {
                    label[m as usize] = next;
                    stack.push(m);
                }
            }
        }
        next += 1;
    }
    label
}

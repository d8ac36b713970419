//! A validated MAPF instance: a grid, N starts and N goals.

use std::sync::Arc;

use crate::dist::DistTable;
use crate::error::{CoreError, Endpoint, InstanceError, Result};
use crate::grid::{Cell, Grid};

/// A validated instance. Starts are pairwise distinct, goals are pairwise distinct, every
/// start and goal is a free cell and every goal is reachable from its start.
#[derive(Clone, Debug)]
pub struct Instance {
    grid: Arc<Grid>,
    starts: Vec<Cell>,
    goals: Vec<Cell>,
}

/// Converts `(row, col)` pairs to cells, with an error naming the agent and endpoint on failure.
fn to_cells(grid: &Grid, cells: &[(i64, i64)], end: Endpoint) -> Result<Vec<Cell>, InstanceError> {
    cells
        .iter()
        .enumerate()
        .map(|(agent, &(row, col))| {
            let cell = grid.cell(row, col).ok_or(InstanceError::OutsideMap {
                agent,
                end,
                row,
                col,
                height: grid.height(),
                width: grid.width(),
            })?;
            if !grid.is_free(cell) {
                return Err(InstanceError::Blocked { agent, end, row, col });
            }
            Ok(cell)
        })
        .collect()
}

fn check_distinct(grid: &Grid, cells: &[Cell], end: Endpoint) -> Result<(), InstanceError> {
    let mut owner = vec![u32::MAX; grid.num_cells()];
    for (i, &c) in cells.iter().enumerate() {
        let o = &mut owner[c as usize];
        if *o != u32::MAX {
            let (row, col) = grid.row_col(c);
            return Err(InstanceError::Shared { first: *o as usize, second: i, end, row, col });
        }
        *o = i as u32;
    }
    Ok(())
}

impl Instance {
    /// Builds and validates an instance from `(row, col)` starts and goals.
    pub fn new(grid: Arc<Grid>, starts: &[(i64, i64)], goals: &[(i64, i64)]) -> Result<Instance> {
        if starts.len() != goals.len() {
            return Err(InstanceError::CountMismatch { starts: starts.len(), goals: goals.len() }.into());
        }
        let s = to_cells(&grid, starts, Endpoint::Start)?;
        let g = to_cells(&grid, goals, Endpoint::Goal)?;
        Instance::from_cells(grid, s, g)
    }

    /// Builds and validates an instance from cell indices.
    pub fn from_cells(grid: Arc<Grid>, starts: Vec<Cell>, goals: Vec<Cell>) -> Result<Instance> {
        if starts.is_empty() {
            return Err(InstanceError::NoAgents.into());
        }
        if starts.len() != goals.len() {
            return Err(InstanceError::CountMismatch { starts: starts.len(), goals: goals.len() }.into());
        }
        for (end, cells) in [(Endpoint::Start, &starts), (Endpoint::Goal, &goals)] {
            for (agent, &cell) in cells.iter().enumerate() {
                if cell as usize >= grid.num_cells() || !grid.is_free(cell) {
                    return Err(InstanceError::BadCell { agent, end, cell }.into());
                }
            }
        }
        check_distinct(&grid, &starts, Endpoint::Start)?;
        check_distinct(&grid, &goals, Endpoint::Goal)?;
        let comp = components(&grid);
        for (agent, (&s, &g)) in starts.iter().zip(&goals).enumerate() {
            if comp[s as usize] != comp[g as usize] {
                let (start, goal) = (grid.row_col(s), grid.row_col(g));
                return Err(InstanceError::Unreachable { agent, start, goal }.into());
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

#[cfg(test)]
mod tests {
    use super::*;

    fn message(r: Result<Instance>) -> String {
        match r {
            Err(e @ CoreError::InvalidInstance(_)) => e.to_string(),
            other => panic!("expected an invalid instance, got {other:?}"),
        }
    }

    /// The typed errors keep the text of the former string messages (Python shows it).
    #[test]
    fn invalid_instances_name_what_and_where() {
        let grid = Arc::new(Grid::from_ascii(&["..@", "...", "@.@"]).unwrap());
        let new = |s: &[(i64, i64)], g: &[(i64, i64)]| message(Instance::new(grid.clone(), s, g));
        let cells = |s: Vec<Cell>, g: Vec<Cell>| message(Instance::from_cells(grid.clone(), s, g));
        assert_eq!(new(&[(0, 0)], &[]), "invalid instance: 1 starts but 0 goals");
        assert_eq!(new(&[(3, 0)], &[(0, 0)]), "invalid instance: agent 0: start (row 3, col 0) is outside the 3x3 map");
        assert_eq!(new(&[(0, 0)], &[(0, 2)]), "invalid instance: agent 0: goal (row 0, col 2) is a blocked cell");
        assert_eq!(
            new(&[(0, 0), (1, 1)], &[(1, 0), (1, 0)]),
            "invalid instance: agents 0 and 1 have the same goal (row 1, col 0)"
        );
        assert_eq!(cells(vec![], vec![]), "invalid instance: an instance needs at least one agent");
        assert_eq!(cells(vec![0, 1], vec![3]), "invalid instance: 2 starts but 1 goals");
        assert_eq!(cells(vec![0], vec![9]), "invalid instance: agent 0: goal cell 9 is outside the map or blocked");
        assert_eq!(
            cells(vec![0, 0], vec![3, 4]),
            "invalid instance: agents 0 and 1 have the same start (row 0, col 0)"
        );
        let split = Arc::new(Grid::from_ascii(&[".@."]).unwrap());
        assert_eq!(
            message(Instance::new(split, &[(0, 0)], &[(0, 2)])),
            "invalid instance: agent 0: goal (row 0, col 2) is unreachable from start (row 0, col 0)"
        );
        let e = Instance::new(grid.clone(), &[(0, 0)], &[(0, 2)]).unwrap_err();
        assert!(matches!(
            e,
            CoreError::InvalidInstance(InstanceError::Blocked { agent: 0, end: Endpoint::Goal, row: 0, col: 2 })
        ));
    }
}

//! BFS distance tables and the individual optimal policies `phi_i`.

use std::collections::VecDeque;

use crate::grid::{Cell, Grid, NO_CELL};

/// Distance value for cells that cannot reach the goal (and blocked cells).
pub const UNREACHABLE: u32 = u32::MAX;

/// Shortest-path distances to one goal, and the individual optimal policy towards it.
///
/// `phi(cell)` is the first neighbour in action order (up, down, left, right) whose distance is
/// one less; at the goal (and on unreachable cells) `phi` stays put.
#[derive(Clone, Debug)]
pub struct DistTable {
    goal: Cell,
    dist: Vec<u32>,
    phi: Vec<Cell>,
}

impl DistTable {
    /// Backward BFS from `goal`.
    pub fn new(grid: &Grid, goal: Cell) -> DistTable {
        let n = grid.num_cells();
        let mut dist = vec![UNREACHABLE; n];
        let mut queue = VecDeque::new();
        dist[goal as usize] = 0;
        queue.push_back(goal);
        while let Some(c) = queue.pop_front() {
            let d = dist[c as usize] + 1;
            for &m in &grid.moves(c)[1..] {
                if m != NO_CELL && dist[m as usize] == UNREACHABLE {
                    dist[m as usize] = d;
                    queue.push_back(m);
                }
            }
        }
        let phi = (0..n as Cell)
            .map(|c| {
                let d = dist[c as usize];
                if d == UNREACHABLE || d == 0 {
                    return c;
                }
                grid.moves(c)[1..].iter().copied().find(|&m| m != NO_CELL && dist[m as usize] == d - 1).unwrap_or(c)
            })
            .collect();
        DistTable { goal, dist, phi }
    }

    /// The goal cell.
    pub fn goal(&self) -> Cell {
        self.goal
    }
    /// Distance from `cell` to the goal ([`UNREACHABLE`] if none).
    #[inline]
    pub fn dist(&self, cell: Cell) -> u32 {
        self.dist[cell as usize]
    }
    /// The individual optimal next cell from `cell`.
    #[inline]
    pub fn phi(&self, cell: Cell) -> Cell {
        self.phi[cell as usize]
    }
    /// All distances, row-major.
    pub fn distances(&self) -> &[u32] {
        &self.dist
    }
    /// The largest finite distance (`D_i` of the observation's channel 3).
    pub fn max_finite(&self) -> u32 {
        self.dist.iter().copied().filter(|&d| d != UNREACHABLE).max().unwrap_or(0)
    }
}

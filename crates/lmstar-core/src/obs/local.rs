//! The agent-centred observation: `LOCAL_CHANNELS x LOCAL_SIDE x LOCAL_SIDE` `f32` around one
//! agent, on any map size (docs/model-card.md, docs/deviations.md).
//!
//! The window is centred on the agent's cell (radius [`LOCAL_RADIUS`]); cells off the map read
//! as blocked.
//!
//! | channel | content |
//! |---|---|
//! | 0 | blocked (or off the map) |
//! | 1 | the agent's cost-to-go relative to its cell: `clamp(d(here) - d(q), -R, R) / R` (0 on blocked or unreachable cells), so each shortest move reads `1 / R` |
//! | 2 | the agent's goal (one-hot, where inside the window) |
//! | 3 | the other agents' cells |
//! | 4 | the other agents' next cells along `phi_j` (counts) |
//! | 5 | the other agents that stand on their goals |
//! | 6 | the other agents' goals |
//! | 7 | the other agents' number of shortest moves / 4, at their cells |
//!
//! "The other agents" are the other members of the configuration (all agents at the top level,
//! a sub-planner's agents in recursive variants), as in the paper's observation. Everything is a
//! function of what lies inside the window, so the observation itself can key a cache.

use crate::dist::{DistTable, UNREACHABLE};
use crate::grid::{Cell, Grid, NO_CELL};

/// Radius `R` of the window.
pub const LOCAL_RADIUS: usize = 5;
/// Side of the window (`2 R + 1`).
pub const LOCAL_SIDE: usize = 2 * LOCAL_RADIUS + 1;
/// Channels.
pub const LOCAL_CHANNELS: usize = 8;
/// Cells of one channel.
pub const LOCAL_PLANE: usize = LOCAL_SIDE * LOCAL_SIDE;
/// `f32` values of one observation.
pub const LOCAL_LEN: usize = LOCAL_CHANNELS * LOCAL_PLANE;

/// Number of shortest moves from `from` towards `table`'s goal (0 on the goal).
pub fn shortest_move_count(grid: &Grid, table: &DistTable, from: Cell) -> usize {
    let d = table.dist(from);
    if d == 0 || d == UNREACHABLE {
        return 0;
    }
    grid.moves(from)[1..].iter().filter(|&&q| q != NO_CELL && table.dist(q) == d - 1).count()
}

/// Builds agent-centred observations on one grid.
#[derive(Clone, Copy, Debug)]
pub struct LocalObs<'a> {
    grid: &'a Grid,
    /// One distance table per global agent id.
    tables: &'a [DistTable],
}

impl<'a> LocalObs<'a> {
    /// A builder over `grid` and one distance table per global agent id.
    pub fn new(grid: &'a Grid, tables: &'a [DistTable]) -> LocalObs<'a> {
        LocalObs { grid, tables }
    }

    /// The window index of `cell` seen from `center`, if inside the window.
    #[inline]
    fn window_index(&self, center: Cell, cell: Cell) -> Option<usize> {
        let w = self.grid.width() as i64;
        let r = LOCAL_RADIUS as i64;
        // Most cells are far away: a cell inside the window is at most R rows and R columns
        // away, so within R * (w + 1) of the centre in row-major order.
        if (cell as i64 - center as i64).abs() > r * (w + 1) {
            return None;
        }
        let (cr, cc) = (center as i64 / w, center as i64 % w);
        let (row, col) = (cell as i64 / w, cell as i64 % w);
        let (dr, dc) = (row - cr + r, col - cc + r);
        let side = LOCAL_SIDE as i64;
        (dr >= 0 && dc >= 0 && dr < side && dc < side).then(|| (dr * side + dc) as usize)
    }

    /// Writes the observation of local agent `who` into `out` (`LOCAL_LEN` values, overwritten).
    /// `agents` are the global ids of the configuration's members and `cells` their cells.
    pub fn fill(&self, agents: &[u32], cells: &[Cell], who: usize, out: &mut [f32]) {
        self.fill_static(agents[who], cells[who], out);
        self.others(agents, cells, who, |i, v| {
            if i / LOCAL_PLANE == 4 {
                out[i] += v;
            } else {
                out[i] = v;
            }
        });
    }

    /// The part of the observation that depends only on the agent (global id `agent`) and its
    /// cell `center`: channels 0-2 written, every other value zeroed (`out.len() == LOCAL_LEN`).
    pub fn fill_static(&self, agent: u32, center: Cell, out: &mut [f32]) {
        debug_assert_eq!(out.len(), LOCAL_LEN);
        out.fill(0.0);
        let grid = self.grid;
        let (h, w) = (grid.height() as i64, grid.width() as i64);
        let own = &self.tables[agent as usize];
        let here = own.dist(center);
        let (cr, cc) = (center as i64 / w, center as i64 % w);
        let r = LOCAL_RADIUS as i64;
        let plane = |ch: usize| ch * LOCAL_PLANE;
        for dr in -r..=r {
            for dc in -r..=r {
                let idx = ((dr + r) * LOCAL_SIDE as i64 + dc + r) as usize;
                let (rr, cc2) = (cr + dr, cc + dc);
                if rr < 0 || cc2 < 0 || rr >= h || cc2 >= w {
                    out[plane(0) + idx] = 1.0;
                    continue;
                }
                let q = (rr * w + cc2) as Cell;
                if !grid.is_free(q) {
                    out[plane(0) + idx] = 1.0;
                    continue;
                }
                let d = own.dist(q);
                if d != UNREACHABLE && here != UNREACHABLE {
                    let delta = (here as i64 - d as i64).clamp(-r, r);
                    out[plane(1) + idx] = delta as f32 / r as f32;
                }
            }
        }
        if let Some(i) = self.window_index(center, own.goal()) {
            out[plane(2) + i] = 1.0;
        }
    }

    /// The other members' part of the observation of local agent `who` (channels 3-7), as
    /// `emit(index, value)` calls with `index` into the `LOCAL_LEN` values: channel 4 (counts)
    /// adds one call per agent, the other channels set their value (at most one agent per cell
    /// and per goal in a configuration). Nothing is emitted for agents whose cell, `phi`-next
    /// cell and goal all lie outside the window.
    #[inline]
    pub fn others(&self, agents: &[u32], cells: &[Cell], who: usize, mut emit: impl FnMut(usize, f32)) {
        let center = cells[who];
        let plane = |ch: usize| ch * LOCAL_PLANE;
        for (j, (&a, &c)) in agents.iter().zip(cells).enumerate() {
            if j == who {
                continue;
            }
            let table = &self.tables[a as usize];
            if let Some(i) = self.window_index(center, c) {
                emit(plane(3) + i, 1.0);
                if table.dist(c) == 0 {
                    emit(plane(5) + i, 1.0);
                }
                let n = shortest_move_count(self.grid, table, c);
                if n > 0 {
                    emit(plane(7) + i, n as f32 / 4.0);
                }
            }
            if let Some(i) = self.window_index(center, table.phi(c)) {
                emit(plane(4) + i, 1.0);
            }
            if let Some(i) = self.window_index(center, table.goal()) {
                emit(plane(6) + i, 1.0);
            }
        }
    }

    /// Whether local agent `who` has another member within `radius` steps (Manhattan distance):
    /// the "interacting" test of the gate and of the training samples.
    pub fn interacting(&self, cells: &[Cell], who: usize, radius: u32) -> bool {
        let w = self.grid.width() as i64;
        let (r, c) = (cells[who] as i64 / w, cells[who] as i64 % w);
        cells
            .iter()
            .enumerate()
            .any(|(j, &x)| j != who && ((x as i64 / w - r).abs() + (x as i64 % w - c).abs()) <= radius as i64)
    }
}

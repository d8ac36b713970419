//! The per-agent observation of the learned policy: 10 x 32 x 32 `f32` (spec section 4).
//!
//! | channel | content |
//! |---|---|
//! | 0 | blocked cells (1 = blocked; the padding of maps smaller than 32 x 32 too) |
//! | 1 | agent i's current cell (one-hot) |
//! | 2 | agent i's goal (one-hot) |
//! | 3 | agent i's normalised cost-to-go `dist_i / (D_i + 1)`, 1 on blocked / unreachable cells |
//! | 4 | the other agents' current cells |
//! | 5 | the other agents' goals |
//! | 6 | the mean over the other agents of their channel-3 fields (0 when there are none) |
//! | 7, 8, 9 | the other agents' cells 1, 2, 3 steps ahead along their `phi_j` |
//!
//! `D_i` is the largest finite `dist_i`. Channels 4, 5 and 7-9 are 0/1 occupancy planes (two
//! agents projected onto one cell still give 1). An agent on its goal stays there in the
//! projections. "The other agents" are the other members of the configuration the observation
//! is built from: all agents at the top level, a sub-planner's agents in recursive variants.
//!
//! Maps up to 32 x 32 are padded with blocked cells at the bottom and the right; larger maps
//! are an error. [`ObsTables`] holds what depends only on the instance (the distance fields in
//! the padded frame and their normalisation) and is computed once per instance; filling an
//! observation is then copies and a few hundred writes.

use crate::dist::{DistTable, UNREACHABLE};
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid};

/// Channels of an observation.
pub const OBS_CHANNELS: usize = 10;
/// Height and width of an observation.
pub const OBS_SIDE: usize = 32;
/// Cells of one channel.
pub const OBS_PLANE: usize = OBS_SIDE * OBS_SIDE;
/// `f32` values of one observation.
pub const OBS_LEN: usize = OBS_CHANNELS * OBS_PLANE;

const FAR: u16 = u16::MAX;

/// The instance tables of the observation builder, in the padded 32 x 32 frame.
#[derive(Clone, Debug)]
pub struct ObsTables {
    width: usize,
    /// Padded index of every agent's goal.
    goals: Vec<u16>,
    /// `n * OBS_PLANE` distances ([`u16::MAX`] on blocked, unreachable and padding cells).
    dist: Vec<u16>,
    /// `1 / (D_i + 1)` per agent.
    scale: Vec<f32>,
    /// Channel 0.
    blocked: Vec<f32>,
    /// Sum over all agents of their channel-3 fields (channel 6 of a full configuration).
    full_sum: Vec<f32>,
}

/// Padded index of a dense cell of a grid of width `width`.
#[inline]
fn padded(cell: Cell, width: usize) -> usize {
    let c = cell as usize;
    (c / width) * OBS_SIDE + c % width
}

impl ObsTables {
    /// Tables for `goals` (dense cells of `grid`): BFS distance fields of every agent.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if the map is larger than 32 x 32 or a goal is not a
    /// free cell of it.
    pub fn new(grid: &Grid, goals: &[Cell]) -> Result<ObsTables> {
        let tables = check_and_tables(grid, goals)?;
        Ok(Self::from_dist_tables(grid, &tables))
    }

    /// Tables from already computed distance tables (one per agent, towards its goal).
    ///
    /// # Errors
    /// As [`ObsTables::new`].
    pub fn from_dist(grid: &Grid, tables: &[DistTable]) -> Result<ObsTables> {
        check_size(grid)?;
        Ok(Self::from_dist_tables(grid, tables))
    }

    fn from_dist_tables(grid: &Grid, tables: &[DistTable]) -> ObsTables {
        let (h, w) = (grid.height(), grid.width());
        let n = tables.len();
        let mut blocked = vec![1.0f32; OBS_PLANE];
        for r in 0..h {
            for c in 0..w {
                if grid.is_free((r * w + c) as Cell) {
                    blocked[r * OBS_SIDE + c] = 0.0;
                }
            }
        }
        let mut dist = vec![FAR; n * OBS_PLANE];
        let mut scale = Vec::with_capacity(n);
        for (i, t) in tables.iter().enumerate() {
            let field = &mut dist[i * OBS_PLANE..(i + 1) * OBS_PLANE];
            for (c, &d) in t.distances().iter().enumerate() {
                if d != UNREACHABLE {
                    field[padded(c as Cell, w)] = d.min(FAR as u32 - 1) as u16;
                }
            }
            scale.push(1.0 / (t.max_finite() as f32 + 1.0));
        }
        let goals = tables.iter().map(|t| padded(t.goal(), w) as u16).collect();
        let mut out = ObsTables { width: w, goals, dist, scale, blocked, full_sum: Vec::new() };
        let all: Vec<usize> = (0..n).collect();
        out.full_sum = out.field_sum(&all);
        out
    }

    /// Number of agents.
    pub fn num_agents(&self) -> usize {
        self.goals.len()
    }

    /// Agent `i`'s channel-3 field into `out` (`OBS_PLANE` values).
    #[inline]
    fn norm_field(&self, i: usize, out: &mut [f32]) {
        let s = self.scale[i];
        let field = &self.dist[i * OBS_PLANE..(i + 1) * OBS_PLANE];
        for (o, &d) in out.iter_mut().zip(field) {
            *o = if d == FAR { 1.0 } else { d as f32 * s };
        }
    }

    /// The sum of the channel-3 fields of `members`.
    fn field_sum(&self, members: &[usize]) -> Vec<f32> {
        let mut sum = vec![0.0f32; OBS_PLANE];
        let mut field = vec![0.0f32; OBS_PLANE];
        for &a in members {
            self.norm_field(a, &mut field);
            for (s, f) in sum.iter_mut().zip(&field) {
                *s += f;
            }
        }
        sum
    }

    /// Agent `i`'s individual optimal next cell from padded cell `c` (the same tie-break as
    /// [`DistTable::phi`]: the first of up, down, left, right whose distance is one less).
    #[inline]
    fn phi(&self, i: usize, c: usize) -> usize {
        let field = &self.dist[i * OBS_PLANE..(i + 1) * OBS_PLANE];
        let d = field[c];
        if d == 0 || d == FAR {
            return c;
        }
        let (r, col) = (c / OBS_SIDE, c % OBS_SIDE);
        let mut cand = [usize::MAX; 4];
        if r > 0 {
            cand[0] = c - OBS_SIDE;
        }
        if r + 1 < OBS_SIDE {
            cand[1] = c + OBS_SIDE;
        }
        if col > 0 {
            cand[2] = c - 1;
        }
        if col + 1 < OBS_SIDE {
            cand[3] = c + 1;
        }
        cand.into_iter().find(|&m| m != usize::MAX && field[m] == d - 1).unwrap_or(c)
    }

    /// The action (0 wait, 1 up, 2 down, 3 left, 4 right) of agent `i`'s individual optimal
    /// policy `phi_i` from dense cell `cell`.
    pub fn optimal_action(&self, i: usize, cell: Cell) -> u8 {
        let c = padded(cell, self.width);
        let next = self.phi(i, c);
        match next as isize - c as isize {
            d if d == -(OBS_SIDE as isize) => 1,
            d if d == OBS_SIDE as isize => 2,
            -1 => 3,
            1 => 4,
            _ => 0,
        }
    }

    /// Fills the observations of one joint configuration.
    ///
    /// `members` are the agents of the configuration (agent ids of these tables, distinct) and
    /// `cells[k]` the dense cell (of the tables' grid) of `members[k]`; `who` are indices into
    /// `members` of the agents to observe. `out` receives `who.len()` observations of
    /// [`OBS_LEN`] values each, in order. The cells are not checked here (callers validate).
    ///
    /// # Panics
    /// If `out` has the wrong length, or an index is out of range.
    pub fn fill(&self, members: &[usize], cells: &[Cell], who: &[usize], out: &mut [f32]) {
        out.fill(0.0);
        self.fill_zeroed(members, cells, who, out);
    }

    /// [`ObsTables::fill`] into an `out` that is already all zeros (a fresh `vec![0.0; ..]`,
    /// whose pages the allocator hands out zeroed): skips clearing it again.
    ///
    /// # Panics
    /// As [`ObsTables::fill`].
    pub fn fill_zeroed(&self, members: &[usize], cells: &[Cell], who: &[usize], out: &mut [f32]) {
        assert_eq!(members.len(), cells.len(), "one cell per member");
        assert_eq!(out.len(), who.len() * OBS_LEN, "output length");
        if who.is_empty() {
            return;
        }
        let m = members.len();
        let pos: Vec<usize> = cells.iter().map(|&c| padded(c, self.width)).collect();
        // Shared by every observation of this configuration: the sum of the members' channel-3
        // fields (precomputed when the members are all agents) and their projected futures.
        let local_sum;
        let sum: &[f32] = if m == self.num_agents() {
            &self.full_sum
        } else {
            local_sum = self.field_sum(members);
            &local_sum
        };
        let ahead: Vec<[usize; 3]> = members
            .iter()
            .zip(&pos)
            .map(|(&a, &p)| {
                let p1 = self.phi(a, p);
                let p2 = self.phi(a, p1);
                [p1, p2, self.phi(a, p2)]
            })
            .collect();
        for (slot, &k) in out.chunks_exact_mut(OBS_LEN).zip(who) {
            let me = members[k];
            let (planes, rest) = slot.split_at_mut(OBS_PLANE);
            planes.copy_from_slice(&self.blocked);
            let (ch1, rest) = rest.split_at_mut(OBS_PLANE);
            let (ch2, rest) = rest.split_at_mut(OBS_PLANE);
            let (ch3, rest) = rest.split_at_mut(OBS_PLANE);
            let (ch4, rest) = rest.split_at_mut(OBS_PLANE);
            let (ch5, rest) = rest.split_at_mut(OBS_PLANE);
            let (ch6, ahead_planes) = rest.split_at_mut(OBS_PLANE);
            ch1[pos[k]] = 1.0;
            ch2[self.goals[me] as usize] = 1.0;
            self.norm_field(me, ch3);
            if m > 1 {
                let inv = 1.0 / (m - 1) as f32;
                for ((o, s), own) in ch6.iter_mut().zip(sum).zip(ch3.iter()) {
                    *o = ((s - own) * inv).max(0.0);
                }
            }
            for j in (0..m).filter(|&j| j != k) {
                ch4[pos[j]] = 1.0;
                ch5[self.goals[members[j]] as usize] = 1.0;
                for (s, &c) in ahead[j].iter().enumerate() {
                    ahead_planes[s * OBS_PLANE + c] = 1.0;
                }
            }
        }
    }
}

fn check_size(grid: &Grid) -> Result<()> {
    if grid.height() > OBS_SIDE || grid.width() > OBS_SIDE {
        return Err(CoreError::InvalidArgument(format!(
            "the observation supports maps up to {OBS_SIDE} x {OBS_SIDE}; this map is {} x {} (rows x columns)",
            grid.height(),
            grid.width()
        )));
    }
    Ok(())
}

fn check_and_tables(grid: &Grid, goals: &[Cell]) -> Result<Vec<DistTable>> {
    check_size(grid)?;
    goals
        .iter()
        .enumerate()
        .map(|(i, &g)| {
            if (g as usize) >= grid.num_cells() || !grid.is_free(g) {
                let (r, c) = ((g as usize) / grid.width(), (g as usize) % grid.width());
                return Err(CoreError::InvalidArgument(format!(
                    "goal of agent {i} at (row {r}, col {c}) is not a free cell"
                )));
            }
            Ok(DistTable::new(grid, g))
        })
        .collect()
}

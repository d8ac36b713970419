//! The 4-connected grid.
//!
//! Cells are addressed by `(row, col)` in the API and by a dense index
//! `row * width + col` ([`Cell`]) inside the search. MovingAI files use
//! `x = col, y = row`; that conversion happens only in [`crate::io`].

use crate::error::{CoreError, Result};

/// A dense cell index, `row * width + col`.
pub type Cell = u32;

/// Marker for "no cell" (an illegal move).
pub const NO_CELL: Cell = u32::MAX;

/// Largest number of cells a grid may have (the search packs flags above bit 28).
pub const MAX_CELLS: usize = 1 << 28;

/// The five actions, in the fixed order used everywhere (labels, model outputs, files).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Action {
    /// Stay on the current cell.
    Wait = 0,
    /// Row - 1.
    Up = 1,
    /// Row + 1.
    Down = 2,
    /// Col - 1.
    Left = 3,
    /// Col + 1.
    Right = 4,
}

impl Action {
    /// All actions in their fixed order.
    pub const ALL: [Action; 5] = [Action::Wait, Action::Up, Action::Down, Action::Left, Action::Right];

    /// The action with index `i` (0..5).
    pub fn from_index(i: u8) -> Option<Action> {
        Action::ALL.get(i as usize).copied()
    }

    /// The action that undoes this one (`Wait` for `Wait`).
    #[inline]
    pub fn opposite(self) -> Action {
        match self {
            Action::Wait => Action::Wait,
            Action::Up => Action::Down,
            Action::Down => Action::Up,
            Action::Left => Action::Right,
            Action::Right => Action::Left,
        }
    }

    /// `(d_row, d_col)` of the action.
    pub fn delta(self) -> (i64, i64) {
        match self {
            Action::Wait => (0, 0),
            Action::Up => (-1, 0),
            Action::Down => (1, 0),
            Action::Left => (0, -1),
            Action::Right => (0, 1),
        }
    }
}

/// A rectangular 4-connected grid of free and blocked cells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grid {
    height: usize,
    width: usize,
    free: Vec<bool>,
    /// `moves[c][a]`: the cell reached from `c` by action `a`, or [`NO_CELL`].
    moves: Vec<[Cell; 5]>,
}

impl Grid {
    /// Builds a grid from a row-major `free` mask (`free[row * width + col]`, `true` = free).
    pub fn new(height: usize, width: usize, free: Vec<bool>) -> Result<Grid> {
        if height == 0 || width == 0 {
            return Err(CoreError::InvalidArgument(format!(
                "grid must have at least one row and one column, got {height}x{width}"
            )));
        }
        let cells = height.checked_mul(width).filter(|&c| c < MAX_CELLS).ok_or_else(|| {
            CoreError::InvalidArgument(format!("grid {height}x{width} is too large (at most {MAX_CELLS} cells)"))
        })?;
        if free.len() != cells {
            return Err(CoreError::InvalidArgument(format!(
                "grid mask has {} cells, expected {height}x{width} = {cells}",
                free.len()
            )));
        }
        let mut moves = vec![[NO_CELL; 5]; cells];
        for r in 0..height {
            for c in 0..width {
                let i = r * width + c;
                if !free[i] {
                    continue;
                }
                for a in Action::ALL {
                    let (dr, dc) = a.delta();
                    let (nr, nc) = (r as i64 + dr, c as i64 + dc);
                    if nr < 0 || nc < 0 || nr >= height as i64 || nc >= width as i64 {
                        continue;
                    }
                    let j = nr as usize * width + nc as usize;
                    if free[j] {
                        moves[i][a as usize] = j as Cell;
                    }
                }
            }
        }
        Ok(Grid { height, width, free, moves })
    }

    /// Builds a grid from text rows: `.` free, `@` blocked (a convenience for tests and examples).
    pub fn from_ascii(rows: &[&str]) -> Result<Grid> {
        let height = rows.len();
        let width = rows.first().map_or(0, |r| r.chars().count());
        let mut free = Vec::with_capacity(height * width);
        for (i, row) in rows.iter().enumerate() {
            if row.chars().count() != width {
                return Err(CoreError::InvalidArgument(format!("row {i} has a different width")));
            }
            for ch in row.chars() {
                free.push(ch == '.');
            }
        }
        Grid::new(height, width, free)
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Number of cells (`height * width`).
    pub fn num_cells(&self) -> usize {
        self.free.len()
    }
    /// The row-major free mask.
    pub fn free_mask(&self) -> &[bool] {
        &self.free
    }
    /// Number of free cells.
    pub fn num_free(&self) -> usize {
        self.free.iter().filter(|&&f| f).count()
    }
    /// Whether `(row, col)` is inside the grid.
    pub fn in_bounds(&self, row: i64, col: i64) -> bool {
        row >= 0 && col >= 0 && (row as usize) < self.height && (col as usize) < self.width
    }
    /// The cell index of `(row, col)`; `None` if out of bounds.
    pub fn cell(&self, row: i64, col: i64) -> Option<Cell> {
        self.in_bounds(row, col).then(|| (row as usize * self.width + col as usize) as Cell)
    }
    /// `(row, col)` of a cell index.
    pub fn row_col(&self, cell: Cell) -> (usize, usize) {
        (cell as usize / self.width, cell as usize % self.width)
    }
    /// Whether the cell is free.
    #[inline]
    pub fn is_free(&self, cell: Cell) -> bool {
        self.free[cell as usize]
    }
    /// The cell reached from `cell` by action index `a`, or [`NO_CELL`] (blocked or off the map).
    #[inline]
    pub fn step(&self, cell: Cell, a: usize) -> Cell {
        self.moves[cell as usize][a]
    }
    /// The five successors of `cell` in action order ([`NO_CELL`] where illegal).
    #[inline]
    pub fn moves(&self, cell: Cell) -> &[Cell; 5] {
        &self.moves[cell as usize]
    }
    /// The action that moves `from` to `to`, if both are free and equal or 4-adjacent.
    #[inline]
    pub fn action_between(&self, from: Cell, to: Cell) -> Option<Action> {
        self.moves(from).iter().position(|&c| c == to).and_then(|a| Action::from_index(a as u8))
    }
    /// The cell an agent came from, given the free cell `now` it is on and the action it took
    /// to get there ([`NO_CELL`] if no free cell leads to `now` by that action).
    #[inline]
    pub fn origin(&self, now: Cell, action: Action) -> Cell {
        self.step(now, action.opposite() as usize)
    }
}

//! The seeded random map and instance generator (sections 5 and 9 of the spec).
//!
//! Every function draws from [`crate::rng::Rng`], so the output depends only on the seed and is
//! the same on every platform. The data-set helpers ([`training_map`], [`training_instance`],
//! [`seen_instance`], [`unseen_map`], [`unseen_instance`]) give every map and every
//! `(map, N)` instance its own seed derived with [`crate::rng::derive()`] from the data-set seed, so
//! any of them can be regenerated alone, in any order, on any worker.
//!
//! Cells are `(row, col)` (dense index `row * width + col`) as everywhere inside the crate.

use std::sync::Arc;

use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid};
use crate::instance::{components, Instance};
use crate::rng::{derive, Rng};

/// The obstacle probabilities of the training maps; each map draws one uniformly.
pub const TRAINING_P: [f64; 6] = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5];

/// Height and width of the training, seen and unseen maps.
pub const MAP_SIZE: usize = 32;

/// Blocked fraction of the "unseen, same type" test maps.
pub const UNSEEN_BLOCKED: f64 = 0.2;

// Stream tags: each purpose derives its seeds from a different sub-stream of the data-set seed.
const STREAM_TRAINING_MAP: u64 = 0x6d61_7073; // "maps"
const STREAM_TRAINING_INSTANCE: u64 = 0x696e_7374; // "inst"
const STREAM_SEEN_INSTANCE: u64 = 0x7365_656e; // "seen"
const STREAM_UNSEEN_MAP: u64 = 0x756e_6d70; // "unmp"
const STREAM_UNSEEN_INSTANCE: u64 = 0x756e_696e; // "unin"

/// Builds a grid, panicking with a clear message on impossible sizes (documented by callers).
fn build(height: usize, width: usize, free: Vec<bool>) -> Grid {
    match Grid::new(height, width, free) {
        Ok(g) => g,
        Err(e) => panic!("{e}"),
    }
}

/// A `height x width` map where every cell is blocked independently with probability `p`
/// (one draw per cell, in row-major order).
///
/// # Panics
/// If `p` is not in `[0, 1]`, or the size is not a valid grid (zero or too many cells).
pub fn random_map(height: usize, width: usize, p: f64, rng: &mut Rng) -> Grid {
    assert!((0.0..=1.0).contains(&p), "random_map: obstacle probability must be in [0, 1], got {p}");
    let cells = height.saturating_mul(width);
    let free = (0..cells).map(|_| !rng.bernoulli(p)).collect();
    build(height, width, free)
}

/// A `height x width` map with exactly `round(blocked_fraction * height * width)` blocked cells,
/// chosen uniformly among all such sets (the "unseen" test-map protocol).
///
/// # Panics
/// If `blocked_fraction` is not in `[0, 1]`, or the size is not a valid grid.
pub fn random_map_exact(height: usize, width: usize, blocked_fraction: f64, rng: &mut Rng) -> Grid {
    assert!(
        (0.0..=1.0).contains(&blocked_fraction),
        "random_map_exact: blocked fraction must be in [0, 1], got {blocked_fraction}"
    );
    let cells = height.saturating_mul(width);
    let blocked = ((blocked_fraction * cells as f64).round() as usize).min(cells);
    let mut order: Vec<usize> = (0..cells).collect();
    let mut free = vec![true; cells];
    for &c in rng.choose_prefix(&mut order, blocked).iter() {
        free[c] = false;
    }
    build(height, width, free)
}

/// The lattice both [`room_map`] and [`maze_map`] are built on: square blocks of `block` x
/// `block` free cells (clipped at the map's bottom and right edges), one blocked cell of wall
/// between neighbouring blocks. Each block is joined to its neighbours along a uniformly random
/// spanning tree of the blocks (so every free cell is reachable from every other), and each
/// remaining neighbour pair with probability `extra` (loops). A join opens the whole shared side
/// when `door` is false (a maze corridor), or one cell of it, uniformly placed, when `door` is
/// true (a room's door).
fn lattice_map(height: usize, width: usize, block: usize, extra: f64, door: bool, rng: &mut Rng) -> Grid {
    assert!(block >= 1, "lattice_map: block size must be >= 1");
    let period = block + 1;
    let (rows, cols) = (height.div_ceil(period), width.div_ceil(period));
    let cells = height.saturating_mul(width);
    let mut free = vec![false; cells];
    let span = |b: usize, limit: usize| (b * period, (b * period + block).min(limit));
    for br in 0..rows {
        let (r0, r1) = span(br, height);
        for bc in 0..cols {
            let (c0, c1) = span(bc, width);
            for r in r0..r1 {
                free[r * width + c0..r * width + c1].fill(true);
            }
        }
    }
    // Edges between neighbouring blocks: (block, neighbour, is_horizontal); a neighbour exists
    // only when its block starts inside the map, so the wall between them is inside too.
    let mut edges: Vec<(usize, usize, bool)> = Vec::new();
    for br in 0..rows {
        for bc in 0..cols {
            let b = br * cols + bc;
            if bc + 1 < cols {
                edges.push((b, b + 1, true));
            }
            if br + 1 < rows {
                edges.push((b, b + cols, false));
            }
        }
    }
    rng.shuffle(&mut edges);
    let mut parent: Vec<usize> = (0..rows * cols).collect();
    fn root(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for &(a, b, horizontal) in &edges {
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        let join = if ra != rb {
            parent[ra] = rb;
            true
        } else {
            rng.bernoulli(extra)
        };
        if !join {
            continue;
        }
        let (br, bc) = (a / cols, a % cols);
        // The wall cells between blocks a and b: a column segment (horizontal neighbours) or a
        // row segment (vertical ones).
        let wall: Vec<usize> = if horizontal {
            let c = bc * period + block;
            let (r0, r1) = span(br, height);
            (r0..r1).map(|r| r * width + c).collect()
        } else {
            let r = br * period + block;
            let (c0, c1) = span(bc, width);
            (c0..c1).map(|c| r * width + c).collect()
        };
        if door {
            free[wall[rng.below_usize(wall.len())]] = true;
        } else {
            for &w in &wall {
                free[w] = true;
            }
        }
    }
    build(height, width, free)
}

/// A rooms map (like MovingAI's `room-*` maps): square rooms of `room` x `room` free cells, walls
/// one cell thick, neighbouring rooms joined by a one-cell door along a random spanning tree and,
/// with probability 1/2, across every other shared wall. Every free cell is reachable.
///
/// # Panics
/// If `room == 0`, or the size is not a valid grid.
pub fn room_map(height: usize, width: usize, room: usize, rng: &mut Rng) -> Grid {
    lattice_map(height, width, room, 0.5, true, rng)
}

/// A maze (like MovingAI's `maze-*` maps): corridors `corridor` cells wide between walls one
/// cell thick, laid out as a random spanning tree of the corridor lattice (a perfect maze) with
/// each other wall between two lattice blocks opened with probability `loops`. Every free cell
/// is reachable.
///
/// # Panics
/// If `corridor == 0`, `loops` is not in `[0, 1]`, or the size is not a valid grid.
pub fn maze_map(height: usize, width: usize, corridor: usize, loops: f64, rng: &mut Rng) -> Grid {
    assert!((0.0..=1.0).contains(&loops), "maze_map: loop probability must be in [0, 1], got {loops}");
    lattice_map(height, width, corridor, loops, false, rng)
}

/// A random instance of `n` agents on `grid`: starts pairwise distinct, goals pairwise distinct,
/// no goal equal to its own start, every goal in the connected component of its start.
/// Cells are `(row, col)` in the returned [`Instance`].
///
/// Starts are drawn uniformly (without replacement) among the free cells whose component has at
/// least two cells; then, agent by agent, a goal is drawn uniformly among the cells of its
/// component that are neither taken as a goal nor its own start. The only dead end (the last
/// free goal cell of a component is the agent's own start) is resolved by exchanging goals with
/// an earlier agent of that component, so the function never retries and always terminates.
///
/// # Errors
/// [`CoreError::InvalidArgument`] if `n == 0` or if `n` agents cannot be placed: an instance
/// exists exactly when `n` is at most the number of free cells in components of two or more cells.
pub fn random_instance(grid: Arc<Grid>, n: usize, rng: &mut Rng) -> Result<Instance> {
    if n == 0 {
        return Err(CoreError::InvalidArgument("a random instance needs at least one agent".into()));
    }
    let comp = components(&grid);
    let num_comps = comp.iter().filter(|&&c| c != u32::MAX).map(|&c| c as usize + 1).max().unwrap_or(0);
    // Cells of every component, in ascending cell order (deterministic).
    let mut members: Vec<Vec<Cell>> = vec![Vec::new(); num_comps];
    for (cell, &c) in comp.iter().enumerate() {
        if c != u32::MAX {
            members[c as usize].push(cell as Cell);
        }
    }
    let mut eligible: Vec<Cell> = members.iter().filter(|m| m.len() >= 2).flatten().copied().collect();
    eligible.sort_unstable();
    if n > eligible.len() {
        let free = grid.num_free();
        return Err(CoreError::InvalidArgument(format!(
            "cannot place {n} agents with distinct starts and goals on this {}x{} map: it has {free} free cells, \
             {} of them in connected regions of at least two cells",
            grid.height(),
            grid.width(),
            eligible.len()
        )));
    }
    let starts: Vec<Cell> = rng.choose_prefix(&mut eligible, n).to_vec();

    // Goal pools: the still-unused goal cells of every component, with each cell's position.
    let mut pools = members;
    let mut pos = vec![u32::MAX; grid.num_cells()];
    for pool in &pools {
        for (k, &c) in pool.iter().enumerate() {
            pos[c as usize] = k as u32;
        }
    }
    let mut agents_in: Vec<Vec<usize>> = vec![Vec::new(); num_comps];
    let mut goals: Vec<Cell> = Vec::with_capacity(n);
    for (i, &s) in starts.iter().enumerate() {
        let c = comp[s as usize] as usize;
        let pool = &mut pools[c];
        let own = pos[s as usize];
        let m = pool.len();
        let k = if own != u32::MAX {
            // Uniform among the pool without the agent's own start.
            if m == 1 {
                // Dead end: only the own start is left. Exchange with an earlier agent j of this
                // component (there is one: the component has >= 2 cells and all but one are taken).
                // j gets s (s != start_j, starts are distinct); i gets j's goal (!= s, since s
                // was still unused).
                let earlier = &agents_in[c];
                let j = earlier[rng.below_usize(earlier.len())];
                goals.push(goals[j]);
                goals[j] = s;
                pool.clear();
                pos[s as usize] = u32::MAX;
                agents_in[c].push(i);
                continue;
            }
            let k = rng.below_usize(m - 1);
            if k >= own as usize {
                k + 1
            } else {
                k
            }
        } else {
            rng.below_usize(m)
        };
        let g = pool.swap_remove(k);
        pos[g as usize] = u32::MAX;
        if k < pool.len() {
            pos[pool[k] as usize] = k as u32;
        }
        goals.push(g);
        agents_in[c].push(i);
    }
    Instance::from_cells(grid, starts, goals)
}

/// Training map `map_index` of the data set with seed `seed`: 32 x 32, obstacle probability `p`
/// drawn uniformly from [`TRAINING_P`], every cell blocked independently with probability `p`.
/// Returns `(p, grid)`. Depends only on `(seed, map_index)`.
pub fn training_map(seed: u64, map_index: u64) -> (f64, Grid) {
    match training_map_of(MapKind::Random, MAP_SIZE, MAP_SIZE, seed, map_index) {
        Ok(map) => map,
        Err(e) => unreachable!("{e}"),
    }
}

/// The kinds of generated training maps (`lmstar data generate --map-kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapKind {
    /// Every cell blocked with probability `p`, `p` drawn from [`TRAINING_P`] (the paper's maps).
    Random,
    /// [`room_map`] with rooms of [`ROOM_SIZES`] cells a side (one drawn per map).
    Room,
    /// [`maze_map`] with corridors [`MAZE_CORRIDORS`] cells wide (one drawn per map), loops
    /// with probability [`MAZE_LOOPS`].
    Maze,
}

/// Room sizes of [`MapKind::Room`] maps (MovingAI's `room-32-32-4` has 3, `room-64-64-8` 7).
pub const ROOM_SIZES: [usize; 5] = [3, 4, 5, 6, 7];
/// Corridor widths of [`MapKind::Maze`] maps (MovingAI's `maze-32-32-2` has 2, `maze-32-32-4` 4).
pub const MAZE_CORRIDORS: [usize; 4] = [1, 2, 3, 4];
/// Probability that a [`MapKind::Maze`] map opens a wall beyond its spanning tree.
pub const MAZE_LOOPS: f64 = 0.1;

const STREAM_ROOM_MAP: u64 = 0x726f_6f6d; // "room"
const STREAM_MAZE_MAP: u64 = 0x6d61_7a65; // "maze"

impl MapKind {
    /// The kind named `name` (`"random"`, `"room"` or `"maze"`).
    pub fn from_name(name: &str) -> Option<MapKind> {
        match name {
            "random" => Some(MapKind::Random),
            "room" => Some(MapKind::Room),
            "maze" => Some(MapKind::Maze),
            _ => None,
        }
    }
}

/// Training map `map_index` of kind `kind` and size `height x width` of the data set with seed
/// `seed`. Returns `(p, grid)`, where `p` is the obstacle probability of a random map and the
/// blocked fraction (rounded to 0.01) of a room or maze map. Depends only on the arguments;
/// `(Random, 32, 32)` is [`training_map`].
///
/// # Errors
/// [`CoreError::InvalidArgument`] if `height x width` is not a valid grid size.
pub fn training_map_of(kind: MapKind, height: usize, width: usize, seed: u64, map_index: u64) -> Result<(f64, Grid)> {
    if height == 0 || width == 0 || height.checked_mul(width).is_none_or(|c| c >= crate::grid::MAX_CELLS) {
        return Err(CoreError::InvalidArgument(format!(
            "map size must be at least 1 x 1 and under {} cells, got {height} x {width}",
            crate::grid::MAX_CELLS
        )));
    }
    let blocked = |g: &Grid| ((1.0 - g.num_free() as f64 / g.num_cells() as f64) * 100.0).round() / 100.0;
    match kind {
        MapKind::Random => {
            let mut rng = Rng::new(derive(derive(seed, STREAM_TRAINING_MAP), map_index));
            let p = TRAINING_P[rng.below_usize(TRAINING_P.len())];
            Ok((p, random_map(height, width, p, &mut rng)))
        }
        MapKind::Room => {
            let mut rng = Rng::new(derive(derive(seed, STREAM_ROOM_MAP), map_index));
            let room = ROOM_SIZES[rng.below_usize(ROOM_SIZES.len())];
            let g = room_map(height, width, room, &mut rng);
            Ok((blocked(&g), g))
        }
        MapKind::Maze => {
            let mut rng = Rng::new(derive(derive(seed, STREAM_MAZE_MAP), map_index));
            let corridor = MAZE_CORRIDORS[rng.below_usize(MAZE_CORRIDORS.len())];
            let g = maze_map(height, width, corridor, MAZE_LOOPS, &mut rng);
            Ok((blocked(&g), g))
        }
    }
}

/// The training instance with `n` agents on training map `map_index` (pass the grid from
/// [`training_map`]). Depends only on `(seed, map_index, n)`, so any `(map, N)` can be
/// regenerated alone.
///
/// # Errors
/// As [`random_instance`].
pub fn training_instance(seed: u64, map_index: u64, grid: Arc<Grid>, n: usize) -> Result<Instance> {
    let mut rng = Rng::new(derive(derive(derive(seed, STREAM_TRAINING_INSTANCE), map_index), n as u64));
    random_instance(grid, n, &mut rng)
}

/// A "seen" test instance: new starts and goals with `n` agents on training map `map_index`
/// (section 9), from a stream independent of [`training_instance`]'s.
///
/// # Errors
/// As [`random_instance`].
pub fn seen_instance(seed: u64, map_index: u64, grid: Arc<Grid>, n: usize) -> Result<Instance> {
    let mut rng = Rng::new(derive(derive(derive(seed, STREAM_SEEN_INSTANCE), map_index), n as u64));
    random_instance(grid, n, &mut rng)
}

/// "Unseen, same type" test map `index`: 32 x 32 with exactly 20 % (205 of 1024) blocked cells.
/// Depends only on `(seed, index)`.
pub fn unseen_map(seed: u64, index: u64) -> Grid {
    let mut rng = Rng::new(derive(derive(seed, STREAM_UNSEEN_MAP), index));
    random_map_exact(MAP_SIZE, MAP_SIZE, UNSEEN_BLOCKED, &mut rng)
}

/// The unseen test instance with `n` agents on unseen map `index` (pass the grid from
/// [`unseen_map`]). Depends only on `(seed, index, n)`.
///
/// # Errors
/// As [`random_instance`].
pub fn unseen_instance(seed: u64, index: u64, grid: Arc<Grid>, n: usize) -> Result<Instance> {
    let mut rng = Rng::new(derive(derive(derive(seed, STREAM_UNSEEN_INSTANCE), index), n as u64));
    random_instance(grid, n, &mut rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blocked(g: &Grid) -> usize {
        g.num_cells() - g.num_free()
    }

    #[test]
    fn random_map_is_deterministic_and_seed_dependent() {
        let a = random_map(20, 30, 0.3, &mut Rng::new(1));
        let b = random_map(20, 30, 0.3, &mut Rng::new(1));
        let c = random_map(20, 30, 0.3, &mut Rng::new(2));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!((a.height(), a.width()), (20, 30));
        // About 30 % blocked.
        let frac = blocked(&a) as f64 / 600.0;
        assert!((0.2..0.4).contains(&frac), "{frac}");
    }

    #[test]
    fn random_map_extremes() {
        assert_eq!(random_map(8, 8, 0.0, &mut Rng::new(3)).num_free(), 64);
        assert_eq!(random_map(8, 8, 1.0, &mut Rng::new(3)).num_free(), 0);
    }

    #[test]
    #[should_panic(expected = "obstacle probability")]
    fn random_map_rejects_bad_p() {
        random_map(8, 8, 1.5, &mut Rng::new(3));
    }

    #[test]
    fn random_map_exact_count() {
        for seed in 0..20 {
            let g = random_map_exact(32, 32, 0.2, &mut Rng::new(seed));
            assert_eq!(blocked(&g), 205); // round(204.8)
        }
        assert_eq!(blocked(&random_map_exact(3, 5, 0.5, &mut Rng::new(0))), 8); // round(7.5) = 8
        assert_eq!(blocked(&random_map_exact(4, 4, 0.0, &mut Rng::new(0))), 0);
        assert_eq!(blocked(&random_map_exact(4, 4, 1.0, &mut Rng::new(0))), 16);
        assert_ne!(random_map_exact(32, 32, 0.2, &mut Rng::new(1)), random_map_exact(32, 32, 0.2, &mut Rng::new(2)));
    }

    #[test]
    fn unseen_maps_have_exactly_20_percent() {
        for i in 0..10 {
            let g = unseen_map(99, i);
            assert_eq!((g.height(), g.width()), (32, 32));
            assert_eq!(blocked(&g), 205);
            assert_eq!(g, unseen_map(99, i));
        }
        assert_ne!(unseen_map(99, 0), unseen_map(99, 1));
        assert_ne!(unseen_map(99, 0), unseen_map(98, 0));
    }

    /// True when every free cell of `g` is in one connected component.
    fn connected(g: &Grid) -> bool {
        let comp = components(g);
        let mut ids = (0..g.num_cells() as Cell).filter(|&c| g.is_free(c)).map(|c| comp[c as usize]);
        match ids.next() {
            Some(first) => ids.all(|id| id == first),
            None => false,
        }
    }

    #[test]
    fn room_and_maze_maps_are_connected_and_deterministic() {
        for seed in 0..40u64 {
            for &(h, w) in &[(32, 32), (64, 64), (20, 45), (7, 3)] {
                for kind in [MapKind::Room, MapKind::Maze] {
                    let (p, g) = training_map_of(kind, h, w, seed, 3).unwrap();
                    assert_eq!((g.height(), g.width()), (h, w));
                    assert!(connected(&g), "{kind:?} {h}x{w} seed {seed} is not connected");
                    assert!((0.0..1.0).contains(&p), "{p}");
                    assert_eq!(training_map_of(kind, h, w, seed, 3).unwrap(), (p, g));
                }
            }
        }
        let (_, a) = training_map_of(MapKind::Room, 32, 32, 0, 0).unwrap();
        let (_, b) = training_map_of(MapKind::Room, 32, 32, 0, 1).unwrap();
        let (_, c) = training_map_of(MapKind::Maze, 32, 32, 0, 0).unwrap();
        assert!(training_map_of(MapKind::Maze, 0, 32, 0, 0).is_err());
        assert!(a != b && a != c);
    }

    #[test]
    fn room_map_layout() {
        // Rooms of 2 x 2 in a 5 x 5 map: blocks at rows/cols 0-1 and 3-4, walls on row/col 2
        // except for one door per joined pair; the wall crossing (2, 2) stays blocked.
        let g = room_map(5, 5, 2, &mut Rng::new(4));
        let doors = (0..5).filter(|&i| g.is_free(2 * 5 + i)).count() + (0..5).filter(|&i| g.is_free(i * 5 + 2)).count();
        assert!((3..=4).contains(&doors), "{doors} doors");
        assert!(!g.is_free(2 * 5 + 2));
        for &c in &[0, 1, 5, 6, 3, 4, 8, 9, 15, 16, 20, 21, 18, 19, 23, 24] {
            assert!(g.is_free(c), "cell {c} of a room is blocked");
        }
        assert!(connected(&g));
        // A perfect maze with corridors of width 1 and no loops: free cells = blocks + tree edges.
        let m = maze_map(9, 9, 1, 0.0, &mut Rng::new(1));
        assert_eq!(m.num_free(), 25 + 24);
        assert!(connected(&m));
        // Random kind at 32 x 32 is the paper's training map.
        assert_eq!(training_map_of(MapKind::Random, 32, 32, 5, 9).unwrap(), training_map(5, 9));
        assert_eq!(MapKind::from_name("maze"), Some(MapKind::Maze));
        assert_eq!(MapKind::from_name("rooms"), None);
    }

    fn check_instance(inst: &Instance, n: usize) {
        assert_eq!(inst.num_agents(), n);
        let comp = components(inst.grid());
        let mut s = inst.starts().to_vec();
        let mut g = inst.goals().to_vec();
        for (&a, &b) in s.iter().zip(&g) {
            assert_ne!(a, b, "goal equals start");
            assert_eq!(comp[a as usize], comp[b as usize]);
            assert!(inst.grid().is_free(a) && inst.grid().is_free(b));
        }
        s.sort_unstable();
        s.dedup();
        g.sort_unstable();
        g.dedup();
        assert_eq!(s.len(), n);
        assert_eq!(g.len(), n);
    }

    #[test]
    fn random_instances_are_valid_over_many_seeds() {
        for seed in 0..200u64 {
            let (_, grid) = training_map(seed, 0);
            let grid = Arc::new(grid);
            let n = 2 + (seed as usize % 49);
            match training_instance(seed, 0, grid.clone(), n) {
                Ok(inst) => check_instance(&inst, n),
                Err(e) => panic!("seed {seed}: {e}"),
            }
        }
    }

    #[test]
    fn tight_instances_fill_every_cell() {
        // Components: a 2-cell and a 3-cell region, and an isolated cell that can hold no agent.
        let grid = Arc::new(Grid::from_ascii(&["..@...", "@@@@@@", "..@@@."]).unwrap());
        // Eligible cells: (0,0),(0,1) | (0,3),(0,4),(0,5) | (2,0),(2,1); (2,5) is isolated.
        for seed in 0..300 {
            let inst = random_instance(grid.clone(), 7, &mut Rng::new(seed)).unwrap();
            check_instance(&inst, 7);
            assert!(!inst.starts().contains(&17) && !inst.goals().contains(&17));
        }
        let err = random_instance(grid.clone(), 8, &mut Rng::new(0)).unwrap_err().to_string();
        assert!(err.contains("cannot place 8 agents"), "{err}");
        assert!(err.contains("8 free cells, 7 of them"), "{err}");
    }

    #[test]
    fn impossible_requests_are_errors() {
        let grid = Arc::new(Grid::from_ascii(&[".@.", "@@@", ".@."]).unwrap());
        let err = random_instance(grid.clone(), 1, &mut Rng::new(0)).unwrap_err();
        assert!(matches!(err, CoreError::InvalidArgument(_)), "{err}");
        let err = random_instance(grid, 0, &mut Rng::new(0)).unwrap_err().to_string();
        assert!(err.contains("at least one agent"), "{err}");
        let full = Arc::new(Grid::from_ascii(&["...."]).unwrap());
        assert!(random_instance(full.clone(), 4, &mut Rng::new(0)).is_ok());
        assert!(random_instance(full, 5, &mut Rng::new(0)).is_err());
    }

    #[test]
    fn datasets_are_reproducible_per_map_and_n() {
        let (p1, g1) = training_map(7, 12);
        let (p2, g2) = training_map(7, 12);
        assert_eq!(p1, p2);
        assert_eq!(g1, g2);
        assert!(TRAINING_P.contains(&p1));
        let g = Arc::new(g1);
        let a = training_instance(7, 12, g.clone(), 20).unwrap();
        let b = training_instance(7, 12, g.clone(), 20).unwrap();
        assert_eq!((a.starts(), a.goals()), (b.starts(), b.goals()));
        let c = training_instance(7, 12, g.clone(), 21).unwrap();
        assert_ne!(a.starts(), &c.starts()[..20]);
        let s = seen_instance(7, 12, g.clone(), 20).unwrap();
        assert_ne!(a.starts(), s.starts());
        let u = unseen_instance(7, 0, Arc::new(unseen_map(7, 0)), 30).unwrap();
        check_instance(&u, 30);
        // Different maps and seeds differ.
        assert_ne!(training_map(7, 12).1, training_map(7, 13).1);
        assert_ne!(training_map(7, 12).1, training_map(8, 12).1);
    }

    #[test]
    fn training_p_is_roughly_uniform() {
        let mut counts = [0u32; 6];
        for m in 0..1200 {
            let (p, _) = training_map(5, m);
            counts[TRAINING_P.iter().position(|&q| q == p).unwrap()] += 1;
        }
        for &c in &counts {
            assert!((140..260).contains(&c), "{counts:?}");
        }
    }

    #[test]
    fn pinned_generator_output() {
        // Pins the generator: if this fails, every data set generated so far has changed.
        let (p, g) = training_map(0, 0);
        let first_row: String = (0..32).map(|c| if g.is_free(c) { '.' } else { '@' }).collect();
        let inst = training_instance(0, 0, Arc::new(g.clone()), 3).unwrap();
        assert_eq!((p, first_row.as_str()), PINNED_MAP_0_0);
        assert_eq!((inst.starts(), inst.goals()), (&PINNED_INST_STARTS[..], &PINNED_INST_GOALS[..]));
    }

    const PINNED_MAP_0_0: (f64, &str) = (0.3, "@.@..@.@.@.@.....@.@.........@..");
    const PINNED_INST_STARTS: [Cell; 3] = [980, 763, 804];
    const PINNED_INST_GOALS: [Cell; 3] = [907, 674, 924];
}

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
    let mut rng = Rng::new(derive(derive(seed, STREAM_TRAINING_MAP), map_index));
    let p = TRAINING_P[rng.below_usize(TRAINING_P.len())];
    (p, random_map(MAP_SIZE, MAP_SIZE, p, &mut rng))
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

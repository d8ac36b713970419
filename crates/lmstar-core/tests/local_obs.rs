//! The agent-centred observation, checked cell by cell on hand-made instances.

use std::sync::Arc;

use lmstar_core::dist::DistTable;
use lmstar_core::obs::local::{LocalObs, LOCAL_LEN, LOCAL_PLANE, LOCAL_RADIUS, LOCAL_SIDE};
use lmstar_core::Grid;

/// Value of channel `ch` at window offset `(dr, dc)` from the centre.
fn at(obs: &[f32], ch: usize, dr: i64, dc: i64) -> f32 {
    let r = (dr + LOCAL_RADIUS as i64) as usize;
    let c = (dc + LOCAL_RADIUS as i64) as usize;
    obs[ch * LOCAL_PLANE + r * LOCAL_SIDE + c]
}

fn setup(rows: &[&str], goals: &[(i64, i64)]) -> (Arc<Grid>, Vec<DistTable>) {
    let grid = Arc::new(Grid::from_ascii(rows).unwrap());
    let tables = goals.iter().map(|&(r, c)| DistTable::new(&grid, grid.cell(r, c).unwrap())).collect();
    (grid, tables)
}

#[test]
fn channels_by_hand() {
    // Agent 0 at (1, 1) heading for (1, 5); agent 1 at (1, 3) heading for (3, 3), which it
    // reaches by moving down; agent 2 sits on its goal (3, 1).
    let rows = ["......", "......", "..@...", "......"];
    let (grid, tables) = setup(&rows, &[(1, 5), (3, 3), (3, 1)]);
    let cells: Vec<u32> = [(1, 1), (1, 3), (3, 1)].iter().map(|&(r, c)| grid.cell(r, c).unwrap()).collect();
    let ids = [0u32, 1, 2];
    let obs_builder = LocalObs::new(&grid, &tables);
    let mut obs = vec![9.0f32; LOCAL_LEN];
    obs_builder.fill(&ids, &cells, 0, &mut obs);
    let r = LOCAL_RADIUS as f32;
    // Channel 0: off the map above row 0 and left of column 0; the wall at (2, 2).
    assert_eq!(at(&obs, 0, -2, 0), 1.0);
    assert_eq!(at(&obs, 0, 0, -2), 1.0);
    assert_eq!(at(&obs, 0, 1, 1), 1.0);
    assert_eq!(at(&obs, 0, 0, 1), 0.0);
    // Channel 1: 0 here, +1/R one step closer (right), -1/R one step away (left), clamped at +1.
    assert_eq!(at(&obs, 1, 0, 0), 0.0);
    assert_eq!(at(&obs, 1, 0, 1), 1.0 / r);
    assert_eq!(at(&obs, 1, 0, -1), -1.0 / r);
    assert_eq!(at(&obs, 1, 0, 4), 4.0 / r);
    assert_eq!(at(&obs, 1, 1, 1), 0.0); // the wall
                                        // Channel 2: the own goal four columns to the right.
    assert_eq!(at(&obs, 2, 0, 4), 1.0);
    assert_eq!(obs[2 * LOCAL_PLANE..3 * LOCAL_PLANE].iter().sum::<f32>(), 1.0);
    // Channel 3: the other two agents.
    assert_eq!((at(&obs, 3, 0, 2), at(&obs, 3, 2, 0)), (1.0, 1.0));
    assert_eq!(obs[3 * LOCAL_PLANE..4 * LOCAL_PLANE].iter().sum::<f32>(), 2.0);
    // Channel 4: agent 1 moves down to (2, 3), agent 2 stays on its goal.
    assert_eq!((at(&obs, 4, 1, 2), at(&obs, 4, 2, 0)), (1.0, 1.0));
    // Channel 5: only agent 2 stands on its goal. Channel 6: the others' goals.
    assert_eq!((at(&obs, 5, 2, 0), at(&obs, 5, 0, 2)), (1.0, 0.0));
    assert_eq!((at(&obs, 6, 2, 2), at(&obs, 6, 2, 0)), (1.0, 1.0));
    // Channel 7: agent 1 has two shortest moves at (1, 3)? Down to (2, 3) only; agent 2 none.
    assert_eq!((at(&obs, 7, 0, 2), at(&obs, 7, 2, 0)), (0.25, 0.0));
    // Nothing else anywhere: every value is one of those above or 0.
    assert!(obs.iter().all(|&x| x.is_finite() && (-1.0..=1.0).contains(&x)));
}

#[test]
fn the_observation_depends_only_on_the_window() {
    // The same local situation at two places of a long corridor-free map gives the same
    // observation (what makes it a cache key); a far-away agent changes nothing.
    let rows = vec![".".repeat(40); 15];
    let rows: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
    let (grid, tables) = setup(&rows, &[(7, 12), (7, 10), (0, 39), (7, 32), (7, 30)]);
    let c = |r, col| grid.cell(r, col).unwrap();
    let ids = [0u32, 1, 2, 3, 4];
    let builder = LocalObs::new(&grid, &tables);
    let (mut a, mut b) = (vec![0.0; LOCAL_LEN], vec![0.0; LOCAL_LEN]);
    // Agent 0 at (7, 9) with agent 1 on its right, and agent 3 at (7, 29) with agent 4 on its right.
    let cells = [c(7, 9), c(7, 10), c(0, 39), c(7, 29), c(7, 30)];
    builder.fill(&ids, &cells, 0, &mut a);
    builder.fill(&ids, &cells, 3, &mut b);
    assert_eq!(a, b);
    assert!(builder.interacting(&cells, 0, 1) && !builder.interacting(&cells, 2, 2));
}

#[test]
fn lookahead_targets_by_hand() {
    use lmstar_core::samples::{ObsKind, SampleBuilder};
    // 3 x 3 open grid. Agent 0 goes (0,0) -> (2,2) but waits first; agent 1 steps up from (2,0)
    // to its goal (1,0). At t = 0 agent 0's phi move (down, to (1,0)) runs into agent 1, so its
    // look-ahead target is the other shortest move, right; agent 1's own move is already clear.
    let grid = Arc::new(Grid::from_ascii(&["...", "...", "..."]).unwrap());
    let c = |r: u32, col: u32| r * 3 + col;
    let a0 = [c(0, 0), c(0, 0), c(0, 1), c(1, 1), c(2, 1), c(2, 2)];
    let a1 = [c(2, 0), c(1, 0), c(1, 0), c(1, 0), c(1, 0), c(1, 0)];
    let cells: Vec<u32> = a0.iter().zip(&a1).flat_map(|(&x, &y)| [x, y]).collect();
    let mut b = SampleBuilder::with_kind(4, ObsKind::Local);
    b.add(grid, vec![c(2, 2), c(1, 0)], cells, 6).unwrap();
    let mut out = [9u8; 3];
    b.lookahead_targets(&[0, 0, 0], &[0, 0, 2], &[0, 1, 0], 3, &mut out).unwrap();
    // Sample 3: agent 0 at (0,1) at t = 2 moved down (its expert move, shortest and clear).
    assert_eq!(out, [4, 1, 2]);
    let mut paper = SampleBuilder::new(4);
    assert!(paper.lookahead_targets(&[], &[], &[], 3, &mut []).is_err());
}

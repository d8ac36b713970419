//! The observation, channel by channel, against values computed by hand.

use std::sync::Arc;

use lmstar_core::grid::{Cell, Grid};
use lmstar_core::obs::{ObsTables, OBS_LEN, OBS_PLANE, OBS_SIDE};
use lmstar_core::samples::SampleBuilder;

fn grid(rows: &[&str]) -> Grid {
    Grid::from_ascii(rows).unwrap()
}

/// Value of channel `ch` at `(row, col)` of observation `k` in `out`.
fn at(out: &[f32], k: usize, ch: usize, r: usize, c: usize) -> f32 {
    out[k * OBS_LEN + ch * OBS_PLANE + r * OBS_SIDE + c]
}

/// The cells where channel `ch` of observation `k` is non-zero.
fn ones(out: &[f32], k: usize, ch: usize) -> Vec<(usize, usize)> {
    (0..OBS_PLANE)
        .filter(|&i| out[k * OBS_LEN + ch * OBS_PLANE + i] != 0.0)
        .map(|i| (i / OBS_SIDE, i % OBS_SIDE))
        .collect()
}

// The map (3 rows x 4 columns), '@' blocked:
//   . . . .
//   . @ @ .
//   . . . @
const MAP: [&str; 3] = ["....", ".@@.", "...@"];

fn cell(r: u32, c: u32) -> Cell {
    r * 4 + c
}

#[test]
fn two_agents_every_channel_by_hand() {
    let g = grid(&MAP);
    // Agent 0: at (0,0), goal (2,2). Agent 1: at (1,3), goal (0,0).
    let goals = [cell(2, 2), cell(0, 0)];
    let t = ObsTables::new(&g, &goals).unwrap();
    let mut out = vec![7.0f32; 2 * OBS_LEN];
    t.fill(&[0, 1], &[cell(0, 0), cell(1, 3)], &[0, 1], &mut out);

    // Channel 0: blocked cells, and everything outside 3 x 4 (padding).
    let blocked: Vec<(usize, usize)> = ones(&out, 0, 0);
    assert_eq!(blocked.len(), OBS_PLANE - 9);
    for (r, c) in [(1, 1), (1, 2), (2, 3), (0, 4), (3, 0), (31, 31)] {
        assert_eq!(at(&out, 0, 0, r, c), 1.0, "blocked ({r},{c})");
    }
    for (r, c) in [(0, 0), (0, 3), (1, 0), (1, 3), (2, 0), (2, 1), (2, 2)] {
        assert_eq!(at(&out, 0, 0, r, c), 0.0, "free ({r},{c})");
    }
    // Channels 1, 2, 4, 5 of agent 0 and of agent 1.
    assert_eq!(ones(&out, 0, 1), vec![(0, 0)]);
    assert_eq!(ones(&out, 0, 2), vec![(2, 2)]);
    assert_eq!(ones(&out, 0, 4), vec![(1, 3)]);
    assert_eq!(ones(&out, 0, 5), vec![(0, 0)]);
    assert_eq!(ones(&out, 1, 1), vec![(1, 3)]);
    assert_eq!(ones(&out, 1, 2), vec![(0, 0)]);
    assert_eq!(ones(&out, 1, 4), vec![(0, 0)]);
    assert_eq!(ones(&out, 1, 5), vec![(2, 2)]);

    // Distances to (2,2): (2,2)=0 (2,1)=1 (2,0)=2 (1,0)=3 (0,0)=4 (0,1)=5 (0,2)=6 (0,3)=7 (1,3)=8.
    // D = 8, so channel 3 = d / 9; 1 on blocked and padding cells.
    let d0 = [
        ((2, 2), 0.0),
        ((2, 1), 1.0),
        ((2, 0), 2.0),
        ((1, 0), 3.0),
        ((0, 0), 4.0),
        ((0, 1), 5.0),
        ((0, 2), 6.0),
        ((0, 3), 7.0),
        ((1, 3), 8.0),
    ];
    for ((r, c), d) in d0 {
        assert!((at(&out, 0, 3, r, c) - d / 9.0).abs() < 1e-6, "ch3 agent 0 ({r},{c})");
    }
    for (r, c) in [(1, 1), (2, 3), (5, 5)] {
        assert_eq!(at(&out, 0, 3, r, c), 1.0);
    }
    // Distances to (0,0): (0,0)=0 (0,1)=1 (1,0)=1 (0,2)=2 (2,0)=2 (0,3)=3 (2,1)=3 (1,3)=4 (2,2)=4. D = 4.
    let d1 = [
        ((0, 0), 0.0),
        ((0, 1), 1.0),
        ((1, 0), 1.0),
        ((0, 2), 2.0),
        ((2, 0), 2.0),
        ((0, 3), 3.0),
        ((2, 1), 3.0),
        ((1, 3), 4.0),
        ((2, 2), 4.0),
    ];
    for ((r, c), d) in d1 {
        assert!((at(&out, 1, 3, r, c) - d / 5.0).abs() < 1e-6, "ch3 agent 1 ({r},{c})");
        // Channel 6 of agent 0 is the mean over the others: agent 1's field.
        assert!((at(&out, 0, 6, r, c) - d / 5.0).abs() < 1e-6, "ch6 agent 0 ({r},{c})");
    }
    for ((r, c), d) in d0 {
        assert!((at(&out, 1, 6, r, c) - d / 9.0).abs() < 1e-6, "ch6 agent 1 ({r},{c})");
    }
    assert_eq!(at(&out, 0, 6, 1, 1), 1.0);

    // Projections of agent 1 from (1,3) towards (0,0): (0,3), (0,2), (0,1).
    assert_eq!(ones(&out, 0, 7), vec![(0, 3)]);
    assert_eq!(ones(&out, 0, 8), vec![(0, 2)]);
    assert_eq!(ones(&out, 0, 9), vec![(0, 1)]);
    // Agent 0 from (0,0) towards (2,2): down (1,0), down (2,0), right (2,1).
    assert_eq!(ones(&out, 1, 7), vec![(1, 0)]);
    assert_eq!(ones(&out, 1, 8), vec![(2, 0)]);
    assert_eq!(ones(&out, 1, 9), vec![(2, 1)]);
    assert_eq!(t.optimal_action(0, cell(0, 0)), 2);
    assert_eq!(t.optimal_action(1, cell(1, 3)), 1);
}

#[test]
fn agent_on_its_goal_stays_in_the_projections() {
    let g = grid(&MAP);
    let goals = [cell(2, 2), cell(0, 0)];
    let t = ObsTables::new(&g, &goals).unwrap();
    let mut out = vec![0.0f32; OBS_LEN];
    // Agent 1 already on its goal (0,0); observe agent 0 at (2,1).
    t.fill(&[0, 1], &[cell(2, 1), cell(0, 0)], &[0], &mut out);
    for ch in 7..10 {
        assert_eq!(ones(&out, 0, ch), vec![(0, 0)], "channel {ch}");
    }
    assert_eq!(t.optimal_action(1, cell(0, 0)), 0);
}

#[test]
fn single_agent_has_empty_other_channels() {
    let g = grid(&MAP);
    let t = ObsTables::new(&g, &[cell(2, 2)]).unwrap();
    let mut out = vec![5.0f32; OBS_LEN];
    t.fill(&[0], &[cell(0, 3)], &[0], &mut out);
    for ch in [4, 5, 6, 7, 8, 9] {
        assert!(ones(&out, 0, ch).is_empty(), "channel {ch}");
    }
    assert_eq!(ones(&out, 0, 1), vec![(0, 3)]);
    assert!((at(&out, 0, 3, 0, 3) - 7.0 / 9.0).abs() < 1e-6);
}

#[test]
fn members_subset_sees_only_its_members() {
    // Three agents; a sub-planner of agents {0, 2} ignores agent 1.
    let g = grid(&MAP);
    let goals = [cell(2, 2), cell(0, 0), cell(0, 3)];
    let t = ObsTables::new(&g, &goals).unwrap();
    let mut out = vec![0.0f32; OBS_LEN];
    t.fill(&[0, 2], &[cell(0, 0), cell(2, 0)], &[0], &mut out);
    assert_eq!(ones(&out, 0, 4), vec![(2, 0)]);
    assert_eq!(ones(&out, 0, 5), vec![(0, 3)]);
    // Channel 6 is agent 2's field alone: distance from (0,0) to (0,3) is 3; D_2 = 7 at (2,2)?
    // Distances to (0,3): (0,3)=0 (1,3)=1 (0,2)=1 (0,1)=2 (0,0)=3 (1,0)=4 (2,0)=5 (2,1)=6 (2,2)=7.
    assert!((at(&out, 0, 6, 0, 0) - 3.0 / 8.0).abs() < 1e-6);
    assert!((at(&out, 0, 6, 2, 2) - 7.0 / 8.0).abs() < 1e-6);
}

#[test]
fn larger_map_is_an_error() {
    let rows: Vec<String> = (0..33).map(|_| ".".repeat(32)).collect();
    let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
    let err = ObsTables::new(&grid(&refs), &[0]).unwrap_err().to_string();
    assert!(err.contains("32 x 32") && err.contains("33 x 32"), "{err}");
}

#[test]
fn sample_builder_labels_are_the_expert_moves() {
    let g = Arc::new(grid(&MAP));
    // Agent 0: (0,0) -> (1,0) -> (2,0) -> (2,1) -> (2,2); agent 1: (0,3) waits, then (0,2) ... (0,0)? no:
    // agent 1 goes (1,3) -> (0,3) -> (0,2) -> (0,1) -> (0,0).
    let p0 = [cell(0, 0), cell(1, 0), cell(2, 0), cell(2, 1), cell(2, 2)];
    let p1 = [cell(1, 3), cell(0, 3), cell(0, 2), cell(0, 1), cell(0, 0)];
    let cells: Vec<Cell> = (0..5).flat_map(|t| [p0[t], p1[t]]).collect();
    let mut b = SampleBuilder::new(4);
    b.add(g.clone(), vec![cell(2, 2), cell(0, 0)], cells.clone(), 5).unwrap();
    let (inst, t, agent) = ([0u32, 0, 0, 0], [0u32, 2, 0, 3], [0u32, 0, 1, 1]);
    let mut obs = vec![0.0; 4 * OBS_LEN];
    let (mut expert, mut optimal) = ([9u8; 4], [9u8; 4]);
    b.fill(&inst, &t, &agent, &mut obs, &mut expert, &mut optimal).unwrap();
    assert_eq!(expert, [2, 4, 1, 3]);
    assert_eq!(optimal, [2, 4, 1, 3]);
    // The observation equals the one built directly from the configuration at t.
    let tables = ObsTables::new(&g, &[cell(2, 2), cell(0, 0)]).unwrap();
    let mut direct = vec![0.0; OBS_LEN];
    tables.fill(&[0, 1], &[p0[2], p1[2]], &[0], &mut direct);
    assert_eq!(&obs[OBS_LEN..2 * OBS_LEN], &direct[..]);
    // The last time step has no label; bad paths are refused.
    assert!(b.fill(&[0], &[4], &[0], &mut vec![0.0; OBS_LEN], &mut [0], &mut [0]).is_err());
    let mut jump = cells.clone();
    jump[2] = cell(2, 0);
    assert!(b.add(g.clone(), vec![cell(2, 2), cell(0, 0)], jump, 5).unwrap_err().to_string().contains("legal move"));
    let mut blocked = cells;
    blocked[4] = cell(1, 1);
    assert!(b.add(g, vec![cell(2, 2), cell(0, 0)], blocked, 5).unwrap_err().to_string().contains("free cell"));
}

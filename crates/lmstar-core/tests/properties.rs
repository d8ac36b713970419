//! Property tests of the M* family on random small instances: 4x4 to 6x6 grids with random
//! obstacles, 2 to 4 agents with pairwise distinct starts and pairwise distinct goals in the
//! largest connected component.
//!
//! For every variant: a solution passes the independent validator, its sum of loss is within
//! `eps` of the joint-space A* optimum (tests/common; equal to it at eps = 1) and equals the
//! search's own cost at eps = 1; a jointly infeasible instance is reported infeasible; solving
//! twice gives the identical result.

use std::sync::Arc;
use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, SolveOutput, Status};
use lmstar_core::solution::validate;
use lmstar_core::{Grid, Instance};
use proptest::prelude::*;
use proptest::sample::Index;

mod common;
use common::reference_optimum;

/// A random small instance, as the reference takes it.
#[derive(Debug, Clone)]
struct Small {
    h: usize,
    w: usize,
    free: Vec<bool>,
    starts: Vec<usize>,
    goals: Vec<usize>,
}

impl Small {
    fn instance(&self) -> Instance {
        let grid = Arc::new(Grid::new(self.h, self.w, self.free.clone()).unwrap());
        let cells = |v: &[usize]| v.iter().map(|&c| c as u32).collect();
        Instance::from_cells(grid, cells(&self.starts), cells(&self.goals)).unwrap()
    }
}

/// The cells of the largest 4-connected component of free cells (the first one on ties), ascending.
fn largest_component(h: usize, w: usize, free: &[bool]) -> Vec<usize> {
    let mut seen = vec![false; h * w];
    let mut best = Vec::new();
    for s in 0..h * w {
        if !free[s] || seen[s] {
            continue;
        }
        seen[s] = true;
        let mut comp = vec![s];
        let mut k = 0;
        while k < comp.len() {
            for m in common::neighbours(h, w, free, comp[k]) {
                if !seen[m] {
                    seen[m] = true;
                    comp.push(m);
                }
            }
            k += 1;
        }
        if comp.len() > best.len() {
            best = comp;
        }
    }
    best.sort_unstable();
    best
}

/// `k` distinct cells of `pool`, chosen by `picks`.
fn pick(pool: &[usize], picks: &[Index]) -> Vec<usize> {
    let mut pool = pool.to_vec();
    picks.iter().map(|i| pool.swap_remove(i.index(pool.len()))).collect()
}

fn small_instance() -> impl Strategy<Value = Small> {
    (4..=6usize, 4..=6usize, 0..4u8, prop::collection::vec(0..10u8, 36), 2..=4usize)
        .prop_flat_map(|(h, w, density, draws, n)| {
            let free: Vec<bool> = draws[..h * w].iter().map(|&d| d >= density).collect();
            let picks = prop::collection::vec(any::<Index>(), n);
            (Just((h, w, free)), picks.clone(), picks)
        })
        .prop_filter_map("the largest component is too small", |((h, w, free), s, g)| {
            let comp = largest_component(h, w, &free);
            // At least one free cell beyond the agents' own, so that someone can move.
            (comp.len() > s.len()).then(|| Small { h, w, starts: pick(&comp, &s), goals: pick(&comp, &g), free })
        })
}

fn opts(planner: PlannerKind, inflation: f64) -> SolveOptions {
    SolveOptions { planner, inflation, time_limit: Some(Duration::from_secs(60)), ..SolveOptions::default() }
}

/// Everything a search reports except its running times.
fn observable(out: &SolveOutput) -> impl PartialEq + std::fmt::Debug {
    let s = &out.stats;
    (
        out.status,
        out.paths.clone(),
        out.costs,
        out.search_cost,
        (s.expanded, s.generated, s.conflicts, s.max_collision_set, s.subplanners, s.memory_bytes),
        s.conflict_cells.clone(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn every_variant_is_valid_bounded_and_deterministic(
        case in small_instance(),
        eps in prop_oneof![Just(1.0), 1.0f64..3.0],
    ) {
        let inst = case.instance();
        let optimum = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        for planner in PlannerKind::ALL {
            let out = solve(&inst, &opts(planner, eps), None).unwrap();
            match optimum {
                None => prop_assert_eq!(out.status, Status::Infeasible, "{:?}", planner),
                Some(opt) => {
                    prop_assert_eq!(out.status, Status::Solved, "{:?}", planner);
                    let report = validate(&inst, &out.paths);
                    prop_assert!(report.is_valid(), "{:?}: {:?}", planner, report.violations);
                    let cost = report.costs.unwrap().sum_of_loss;
                    prop_assert_eq!(out.costs.unwrap().sum_of_loss, cost);
                    prop_assert!(opt <= cost && cost as f64 <= eps * opt as f64 + 1e-9,
                        "{:?} eps {}: cost {} vs optimum {}", planner, eps, cost, opt);
                    if eps == 1.0 {
                        prop_assert_eq!(out.search_cost, Some(cost), "{:?}", planner);
                    }
                }
            }
            let again = solve(&inst, &opts(planner, eps), None).unwrap();
            prop_assert_eq!(observable(&out), observable(&again), "{:?} is not deterministic", planner);
        }
    }
}

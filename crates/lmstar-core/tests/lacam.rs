//! LaCAM against the independent joint-space A* on random tiny instances, and on the shipped
//! maps at hundreds of agents; every solution goes through the independent validator.

use std::sync::Arc;
use std::time::Duration;

use lmstar_core::gen::{random_instance, random_map};
use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, SolveOutput, Status};
use lmstar_core::policy::{BasePolicy, PolicyOptions};
use lmstar_core::rng::Rng;
use lmstar_core::solution::validate;
use lmstar_core::{Grid, Instance};

mod common;
use common::{benchmark_instance, random_cases, reference_optimum};

fn opts(anytime: bool, seed: u64) -> SolveOptions {
    SolveOptions {
        planner: PlannerKind::LaCAM,
        time_limit: Some(Duration::from_secs(30)),
        anytime,
        seed,
        ..SolveOptions::default()
    }
}

fn valid(inst: &Instance, out: &SolveOutput) {
    assert_eq!(out.status, Status::Solved);
    let report = validate(inst, &out.paths);
    assert!(report.is_valid(), "{:?}", report.violations);
    assert_eq!(out.search_cost, Some(report.costs.unwrap().sum_of_loss), "the search's own cost accounting");
}

#[test]
fn anytime_lacam_reaches_the_optimum_and_says_so_on_random_tiny_instances() {
    let cases = random_cases(300, 5);
    let mut infeasible = 0;
    let mut improved = 0;
    for (k, case) in cases.iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for base in [BasePolicy::Optimal, BasePolicy::Paths, BasePolicy::Avoid] {
            let o = SolveOptions { policy: PolicyOptions { base, ..PolicyOptions::default() }, ..opts(true, k as u64) };
            let out = solve(&inst, &o, None).unwrap();
            match want {
                Some(opt) => {
                    valid(&inst, &out);
                    assert!(out.proven_optimal, "case {k} {base:?}: exhausted without proving optimality");
                    assert_eq!(out.costs.as_ref().unwrap().sum_of_loss, opt, "case {k} {base:?}");
                    let first = out.improvements.first().unwrap().1;
                    assert!(first >= opt);
                    assert_eq!(out.improvements.last().unwrap().1, opt);
                    assert!(out.improvements.windows(2).all(|w| w[1].1 < w[0].1 && w[1].0 >= w[0].0));
                    improved += usize::from(first > opt);
                }
                None => {
                    assert_eq!(out.status, Status::Infeasible, "case {k} {base:?}");
                    assert!(out.paths.is_empty() && !out.proven_optimal);
                }
            }
            // The first solution alone: valid where one exists, and never a false "infeasible".
            let first = solve(&inst, &SolveOptions { anytime: false, ..o }, None).unwrap();
            match want {
                Some(_) => valid(&inst, &first),
                None => assert_eq!(first.status, Status::Infeasible),
            }
        }
        infeasible += usize::from(want.is_none());
    }
    eprintln!("{infeasible} infeasible; {improved} runs whose first solution was refined");
    assert!(infeasible > 0 && infeasible < cases.len() / 2);
    assert!(improved > 10, "the refinement must do some work: {improved}");
}

#[test]
fn a_corridor_swap_is_solved_and_a_true_dead_lock_proven_infeasible() {
    // Two agents swap ends of a corridor with one side pocket: feasible.
    let grid = Arc::new(Grid::from_ascii(&["......", "@@.@@@"]).unwrap());
    let inst = Instance::from_cells(grid.clone(), vec![0, 5], vec![5, 0]).unwrap();
    let out = solve(&inst, &opts(true, 0), None).unwrap();
    valid(&inst, &out);
    assert!(out.proven_optimal);
    // A corridor without a pocket: no way to pass.
    let grid = Arc::new(Grid::from_ascii(&["....."]).unwrap());
    let inst = Instance::from_cells(grid, vec![0, 4], vec![4, 0]).unwrap();
    let out = solve(&inst, &opts(false, 0), None).unwrap();
    assert_eq!(out.status, Status::Infeasible);
}

#[test]
fn pushed_agents_keep_out_of_corridor_traps_so_a_crowded_warehouse_needs_no_backtracking() {
    // warehouse-10-20-10-2-1's aisles are one cell wide. Without the trap rule PIBT pushed an
    // agent ahead of one that had to pass it, round and round at a junction, and 500 agents
    // ran out of 20,000 configurations; with it the first solution is a near straight descent.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/movingai");
    let grid = Arc::new(lmstar_core::io::read_map(format!("{dir}/warehouse-10-20-10-2-1.map")).unwrap());
    for seed in 1..=2 {
        let inst = random_instance(grid.clone(), 500, &mut Rng::new(seed)).unwrap();
        let o = SolveOptions { time_limit: None, expansion_limit: Some(20_000), ..opts(false, 0) };
        let out = solve(&inst, &o, None).unwrap();
        valid(&inst, &out);
        assert!(out.stats.expanded < 2_000, "{} configurations to the first solution", out.stats.expanded);
    }
}

#[test]
fn hundreds_of_agents_on_a_shipped_map_are_solved_validly_and_deterministically() {
    let inst = benchmark_instance(300);
    let a = solve(&inst, &opts(false, 3), None).unwrap();
    valid(&inst, &a);
    let b = solve(&inst, &opts(false, 3), None).unwrap();
    assert_eq!(a.paths, b.paths, "same seed, same solution");
    assert_eq!((a.stats.expanded, a.stats.generated), (b.stats.expanded, b.stats.generated));
    let paths = SolveOptions {
        policy: PolicyOptions { base: BasePolicy::Paths, ..PolicyOptions::default() },
        ..opts(false, 3)
    };
    valid(&inst, &solve(&inst, &paths, None).unwrap());
}

#[test]
fn anytime_refinement_never_worsens_and_limits_end_it_with_the_incumbent() {
    let inst = benchmark_instance(100);
    let o = SolveOptions { time_limit: Some(Duration::from_millis(300)), ..opts(true, 1) };
    let out = solve(&inst, &o, None).unwrap();
    valid(&inst, &out);
    assert!(out.improvements.windows(2).all(|w| w[1].1 < w[0].1));
    assert_eq!(out.improvements.last().unwrap().1, out.costs.unwrap().sum_of_loss);
    let limited = solve(&inst, &SolveOptions { expansion_limit: Some(3), ..opts(false, 1) }, None).unwrap();
    assert_eq!(limited.status, Status::ExpansionLimit);
    assert!(limited.stats.expanded <= 3);
}

#[test]
fn the_refiner_lowers_the_first_solution_repeatably_under_an_expansion_limit() {
    // The refiner shares the effort with LaCAM* by counted work, so a run that an expansion limit
    // ends (not the clock) repeats exactly; every state it keeps is a valid solution.
    let inst = benchmark_instance(100);
    let first = solve(&inst, &opts(false, 2), None).unwrap();
    valid(&inst, &first);
    let o = SolveOptions { time_limit: None, expansion_limit: Some(first.stats.expanded + 400), ..opts(true, 2) };
    let a = solve(&inst, &o, None).unwrap();
    valid(&inst, &a);
    // (Anytime LaCAM* starts from the spread pre-pass, so its first solution is its own.)
    let (c0, c1) = (a.improvements.first().unwrap().1, a.costs.unwrap().sum_of_loss);
    assert!(c1 < c0, "400 expansions of refinement left the first solution's {c0} at {c1}");
    assert!(a.improvements.windows(2).all(|w| w[1].1 < w[0].1));
    assert_eq!(a.improvements.last().unwrap().1, c1);
    let b = solve(&inst, &o, None).unwrap();
    assert_eq!(a.paths, b.paths, "same seed and limits, same refined solution");
    assert_eq!(
        a.improvements.iter().map(|x| x.1).collect::<Vec<_>>(),
        b.improvements.iter().map(|x| x.1).collect::<Vec<_>>()
    );
}

#[test]
fn random_dense_maps_are_solved_validly() {
    let mut rng = Rng::new(9);
    for k in 0..20 {
        let grid = Arc::new(random_map(20, 20, 0.15, &mut rng));
        let n = 40 + 5 * k;
        let Ok(inst) = random_instance(grid, n, &mut rng) else { continue };
        let out = solve(&inst, &opts(false, k as u64), None).unwrap();
        valid(&inst, &out);
    }
}

#[test]
fn lacam_rejects_an_inflation_and_takes_avoid_as_its_order() {
    let inst = benchmark_instance(5);
    assert!(solve(&inst, &SolveOptions { inflation: 1.5, ..opts(false, 0) }, None).is_err());
    let avoid = SolveOptions {
        policy: PolicyOptions { base: BasePolicy::Avoid, ..PolicyOptions::default() },
        ..opts(false, 0)
    };
    valid(&inst, &solve(&inst, &avoid, None).unwrap());
    let hundreds = benchmark_instance(200);
    valid(&hundreds, &solve(&hundreds, &avoid, None).unwrap());
}

#[test]
fn anytime_lacam_on_a_maze_where_the_spread_without_waits_stalls_still_solves_early() {
    // maze-32-32-4 scenario 1 at 300 agents: PIBT led by preferred paths that never wait finds
    // no solution in 250,000 generator calls; the search stops at the spread's patience (904
    // calls here) and starts again with paths that may wait, which solve it within the limit.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/movingai");
    let grid = Arc::new(lmstar_core::io::read_map(format!("{dir}/maze-32-32-4.map")).unwrap());
    let scen = format!("{dir}/maze-32-32-4-random-1.scen");
    let entries = lmstar_core::io::read_scen(&scen).unwrap();
    let inst = lmstar_core::io::scen_instance(grid, &entries, 300, scen.as_ref()).unwrap();
    let out = solve(&inst, &SolveOptions { expansion_limit: Some(4_000), ..opts(true, 0) }, None).unwrap();
    valid(&inst, &out);
    assert!(out.stats.expanded <= 4_000);
}

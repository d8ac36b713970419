//! The M* family against an independent joint-space A* on random tiny instances.
//!
//! The reference (tests/common) shares no code with the planners: it enumerates every combination of
//! the five actions of every agent, rejects vertex and swap conflicts, and runs A* with the
//! sum of BFS distances as heuristic, under the sum-of-loss objective (staying on one's own goal
//! is free). Every returned solution also goes through the independent validator.

use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::solution::validate;

mod common;
use common::{random_cases, reference_optimum};

fn opts(planner: PlannerKind, inflation: f64) -> SolveOptions {
    SolveOptions { planner, inflation, time_limit: Some(Duration::from_secs(30)), ..SolveOptions::default() }
}

#[test]
fn every_variant_is_optimal_at_eps_one_on_random_tiny_instances() {
    let cases = random_cases(320, 7);
    let mut infeasible = 0;
    let (mut coupled, mut big_sets) = (0, 0);
    for (k, case) in cases.iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            let out = solve(&inst, &opts(planner, 1.0), None).unwrap();
            coupled += usize::from(out.stats.conflicts > 0);
            big_sets += usize::from(out.stats.max_collision_set >= 3);
            match want {
                Some(opt) => {
                    assert_eq!(out.status, Status::Solved, "case {k} {planner:?}");
                    let report = validate(&inst, &out.paths);
                    assert!(report.is_valid(), "case {k} {planner:?}: {:?}", report.violations);
                    assert_eq!(out.costs.unwrap().sum_of_loss, opt, "case {k} {planner:?}");
                    assert_eq!(report.costs.unwrap().sum_of_loss, opt);
                }
                None => assert_eq!(out.status, Status::Infeasible, "case {k} {planner:?}"),
            }
        }
        infeasible += usize::from(want.is_none());
    }
    // The stream must exercise both outcomes.
    assert!(infeasible > 0 && infeasible < cases.len() / 2, "{infeasible} infeasible of {}", cases.len());
    // ... and real coupling, not only instances the individual policies solve alone.
    eprintln!("{infeasible} infeasible, {coupled} runs with conflicts, {big_sets} with a collision set of 3+");
    assert!(coupled > cases.len(), "{coupled} runs with conflicts");
    assert!(big_sets > 50, "{big_sets} runs with a collision set of 3 or more");
}

#[test]
fn inflated_costs_are_within_the_bound() {
    let cases = random_cases(200, 11);
    for (k, case) in cases.iter().enumerate() {
        let Some(opt) = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals) else { continue };
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            for eps in [1.1, 1.5, 10.0] {
                let out = solve(&inst, &opts(planner, eps), None).unwrap();
                assert_eq!(out.status, Status::Solved, "case {k} {planner:?} eps {eps}");
                let report = validate(&inst, &out.paths);
                assert!(report.is_valid(), "case {k} {planner:?} eps {eps}: {:?}", report.violations);
                let cost = out.costs.unwrap().sum_of_loss as f64;
                assert!(cost <= eps * opt as f64 + 1e-9, "case {k} {planner:?} eps {eps}: {cost} > {eps} * {opt}");
            }
        }
    }
}

#[test]
fn same_input_gives_same_paths_and_counts() {
    for case in random_cases(40, 3) {
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            let a = solve(&inst, &opts(planner, 1.1), None).unwrap();
            let b = solve(&inst, &opts(planner, 1.1), None).unwrap();
            assert_eq!(a.status, b.status);
            assert_eq!(a.paths, b.paths);
            assert_eq!(
                (a.stats.expanded, a.stats.generated, a.stats.conflicts),
                (b.stats.expanded, b.stats.generated, b.stats.conflicts)
            );
            assert_eq!(a.stats.max_collision_set, b.stats.max_collision_set);
            assert_eq!(a.stats.conflict_cells, b.stats.conflict_cells);
        }
    }
}

#[test]
fn a_cost_bound_at_the_optimum_proves_it_and_one_above_finds_it() {
    // Pruned at the optimum (nodes with g + h >= it dropped), an eps = 1 search has nothing left:
    // the proof that no cheaper solution exists. One above, it finds the optimum itself. At
    // eps 10 a solution found under a bound is valid and below it; but an inflated search may
    // end with none where one exists (its sub-plans are not optimal, so the recursive variants
    // need not pass the cheaper joint plans): there exhaustion proves nothing.
    let cases = random_cases(200, 13);
    let (mut proved, mut loose_solved, mut loose_none) = (0, 0, 0);
    for (k, case) in cases.iter().enumerate() {
        let Some(opt) = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals) else { continue };
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            let at = SolveOptions { cost_bound: Some(opt), ..opts(planner, 1.0) };
            assert_eq!(solve(&inst, &at, None).unwrap().status, Status::Infeasible, "case {k} {planner:?}");
            let above = SolveOptions { cost_bound: Some(opt + 1), ..opts(planner, 1.0) };
            let out = solve(&inst, &above, None).unwrap();
            assert_eq!(out.status, Status::Solved, "case {k} {planner:?}");
            assert_eq!(out.costs.unwrap().sum_of_loss, opt, "case {k} {planner:?}");
            let loose = SolveOptions { cost_bound: Some(opt + 3), ..opts(planner, 10.0) };
            let out = solve(&inst, &loose, None).unwrap();
            match out.status {
                Status::Solved => {
                    assert!(validate(&inst, &out.paths).is_valid());
                    assert!(out.costs.unwrap().sum_of_loss < opt + 3, "case {k} {planner:?}");
                    loose_solved += 1;
                }
                status => {
                    assert_eq!(status, Status::Infeasible, "case {k} {planner:?}");
                    loose_none += 1;
                }
            }
            proved += 1;
        }
    }
    eprintln!("{proved} proofs; at eps 10: {loose_solved} solved under the bound, {loose_none} none");
    assert!(proved > 400, "{proved} runs");
    assert!(loose_solved > proved / 2, "{loose_solved} of {proved}");
}

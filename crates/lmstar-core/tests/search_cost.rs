//! The sum of loss the search accumulates (`SolveOutput::search_cost`, the top-level goal node's
//! `g`) against the sum of loss recomputed from the returned paths (`solution::costs`) and the
//! independent joint-space A* optimum (tests/common).
//!
//! At eps = 1 the two must be equal for every variant. Above 1 the goal's `g` may exceed the
//! cost of the path read back through the parent pointers: inflated A* can pop the goal while a
//! cheaper route to one of its ancestors is already known but not yet propagated to the goal
//! (the ancestor, or an OD intermediate node below it, is re-opened but not re-expanded). The
//! returned path then follows the improved parents and is cheaper than the goal's `g`; both stay
//! within the bound.

use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::policy::{BasePolicy, PolicyOptions};
use lmstar_core::solution::validate;

mod common;
use common::{random_cases, reference_optimum};

fn opts(planner: PlannerKind, inflation: f64, base: BasePolicy) -> SolveOptions {
    SolveOptions {
        planner,
        inflation,
        time_limit: Some(Duration::from_secs(30)),
        policy: PolicyOptions { base, ..PolicyOptions::default() },
        ..SolveOptions::default()
    }
}

#[test]
fn search_cost_is_the_paths_sum_of_loss_at_eps_one() {
    let cases = random_cases(300, 21);
    let mut solved = 0;
    for (k, case) in cases.iter().enumerate() {
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            for base in [BasePolicy::Optimal, BasePolicy::Avoid] {
                for learn_heuristic in [true, false] {
                    let o = SolveOptions { learn_heuristic, ..opts(planner, 1.0, base) };
                    let out = solve(&inst, &o, None).unwrap();
                    let what = format!("case {k} {planner:?} {base:?} learn_heuristic={learn_heuristic}");
                    if out.status != Status::Solved {
                        assert_eq!(out.search_cost, None, "{what}");
                        continue;
                    }
                    solved += 1;
                    let report = validate(&inst, &out.paths);
                    assert!(report.is_valid(), "{what}: {:?}", report.violations);
                    let from_paths = report.costs.unwrap().sum_of_loss;
                    assert_eq!(out.costs.unwrap().sum_of_loss, from_paths, "{what}");
                    assert_eq!(out.search_cost, Some(from_paths), "{what}");
                }
            }
        }
    }
    assert!(solved > cases.len() * 8, "{solved} solved runs");
}

#[test]
fn inflated_search_cost_bounds_the_paths_sum_of_loss() {
    let cases = random_cases(200, 23);
    let mut above = 0;
    for (k, case) in cases.iter().enumerate() {
        let Some(opt) = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals) else { continue };
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            for eps in [1.1, 1.5, 10.0] {
                let out = solve(&inst, &opts(planner, eps, BasePolicy::Optimal), None).unwrap();
                assert_eq!(out.status, Status::Solved, "case {k} {planner:?} eps {eps}");
                let cost = out.costs.unwrap().sum_of_loss;
                let search = out.search_cost.unwrap();
                assert!(
                    opt <= cost && cost <= search && search as f64 <= eps * opt as f64 + 1e-9,
                    "case {k} {planner:?} eps {eps}: optimum {opt}, paths {cost}, search {search}"
                );
                above += usize::from(search > cost);
            }
        }
    }
    eprintln!("{above} inflated runs where the goal's g exceeds the returned paths' sum of loss");
}

/// A case of the difference described above (found by a random sweep): ODM* at eps = 10 pops
/// the goal with `g = 46` while the path through the improved parents costs 45 (the optimum is
/// 18; both are within 10 x 18). If the search starts propagating such improvements before popping the goal, this
/// test fails and the module documentation should say so.
#[test]
fn inflated_od_search_can_pop_the_goal_with_a_stale_g() {
    let grid = std::sync::Arc::new(lmstar_core::Grid::from_ascii(&["....", "@@..", "...."]).unwrap());
    let starts = [(1, 2), (2, 2), (0, 3), (1, 3), (0, 2)];
    let goals = [(2, 2), (0, 2), (2, 0), (2, 3), (2, 1)];
    let inst = lmstar_core::Instance::new(grid, &starts, &goals).unwrap();
    let out = solve(&inst, &opts(PlannerKind::ODMStar, 10.0, BasePolicy::Optimal), None).unwrap();
    let report = validate(&inst, &out.paths);
    assert!(report.is_valid(), "{:?}", report.violations);
    assert_eq!((out.search_cost, out.costs.map(|c| c.sum_of_loss)), (Some(46), Some(45)));
    let at_one = solve(&inst, &opts(PlannerKind::ODMStar, 1.0, BasePolicy::Optimal), None).unwrap();
    assert_eq!((at_one.search_cost, at_one.costs.map(|c| c.sum_of_loss)), (Some(18), Some(18)));
}

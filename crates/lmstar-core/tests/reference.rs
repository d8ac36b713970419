//! The M* family against an independent joint-space A* on random tiny instances.
//!
//! The reference (tests/common) shares no code with the planners: it enumerates every combination of
//! the five actions of every agent, rejects vertex and swap conflicts, and runs A* with the
//! sum of BFS distances as heuristic, under the sum-of-loss objective (staying on one's own goal
//! is free). Every returned solution also goes through the independent validator.

use std::sync::Arc;
use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::solution::validate;
use lmstar_core::{Grid, Instance};

mod common;
use common::{bfs, reference_optimum};

/// A tiny self-contained LCG so the instance stream does not depend on the crate's generator.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

struct Case {
    h: usize,
    w: usize,
    free: Vec<bool>,
    starts: Vec<usize>,
    goals: Vec<usize>,
}

impl Case {
    fn instance(&self) -> Instance {
        let grid = Arc::new(Grid::new(self.h, self.w, self.free.clone()).unwrap());
        Instance::from_cells(grid, self.starts.iter().map(|&c| c as u32).collect(), self.goals.iter().map(|&c| c as u32).collect())
            .unwrap()
    }
}

/// Random tiny instances: up to 6x6, up to 4 agents, obstacle density 0..40 %, individually
/// solvable (some are jointly infeasible).
fn random_cases(count: usize, seed: u64) -> Vec<Case> {
    let mut rng = Lcg(seed);
    let mut cases = Vec::new();
    while cases.len() < count {
        let h = 2 + rng.below(5) as usize;
        let w = 2 + rng.below(5) as usize;
        let p = rng.below(5); // 0..40 %
        let free: Vec<bool> = (0..h * w).map(|_| rng.below(10) >= p).collect();
        let cells: Vec<usize> = (0..h * w).filter(|&c| free[c]).collect();
        let n = 1 + rng.below(4) as usize;
        if cells.len() < n + 1 {
            continue;
        }
        let mut pick = |k: usize| -> Vec<usize> {
            let mut pool = cells.clone();
            (0..k).map(|_| pool.swap_remove(rng.below(pool.len() as u64) as usize)).collect()
        };
        let starts = pick(n);
        let goals = pick(n);
        let reachable = (0..n).all(|i| bfs(h, w, &free, goals[i])[starts[i]] != u32::MAX);
        if reachable {
            cases.push(Case { h, w, free, starts, goals });
        }
    }
    cases
}

fn opts(planner: PlannerKind, inflation: f64) -> SolveOptions {
    SolveOptions { planner, inflation, time_limit: Some(Duration::from_secs(30)), node_limit: None, cancel: None }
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
            assert_eq!((a.stats.expanded, a.stats.generated, a.stats.conflicts), (b.stats.expanded, b.stats.generated, b.stats.conflicts));
            assert_eq!(a.stats.max_collision_set, b.stats.max_collision_set);
            assert_eq!(a.stats.conflict_cells, b.stats.conflict_cells);
        }
    }
}

/// Always waits.
struct Wait;
impl lmstar_core::policy::IndividualPolicy for Wait {
    fn next_cells(&mut self, _: &[u32], config: &[lmstar_core::Cell], need: &[u32], out: &mut [lmstar_core::Cell]) -> lmstar_core::Result<()> {
        for (o, &j) in out.iter_mut().zip(need) {
            *o = config[j as usize];
        }
        Ok(())
    }
}

/// Always waits, with a finite fallback slack (phi_i expansions interleaved with the policy's).
struct WaitWithSlack(f64);
impl lmstar_core::policy::IndividualPolicy for WaitWithSlack {
    fn next_cells(&mut self, a: &[u32], config: &[lmstar_core::Cell], need: &[u32], out: &mut [lmstar_core::Cell]) -> lmstar_core::Result<()> {
        Wait.next_cells(a, config, need, out)
    }
    fn fallback_slack(&self) -> f64 {
        self.0
    }
}

/// A legal random move (deterministic stream).
struct RandomMoves(Lcg, Arc<Grid>);
impl lmstar_core::policy::IndividualPolicy for RandomMoves {
    fn next_cells(&mut self, _: &[u32], config: &[lmstar_core::Cell], need: &[u32], out: &mut [lmstar_core::Cell]) -> lmstar_core::Result<()> {
        for (o, &j) in out.iter_mut().zip(need) {
            let legal: Vec<u32> = self.1.moves(config[j as usize]).iter().copied().filter(|&c| c != lmstar_core::grid::NO_CELL).collect();
            *o = legal[self.0.below(legal.len() as u64) as usize];
        }
        Ok(())
    }
}

#[test]
fn poor_policies_still_solve_what_mstar_solves() {
    for (k, case) in random_cases(150, 5).iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            let grid = Arc::new(inst.grid().clone());
            let mut policies: Vec<Box<dyn lmstar_core::policy::IndividualPolicy>> =
                vec![Box::new(Wait), Box::new(WaitWithSlack(0.0)), Box::new(WaitWithSlack(1.5)),
                     Box::new(RandomMoves(Lcg(k as u64), grid))];
            for policy in policies.iter_mut() {
                let out = solve(&inst, &opts(planner, 1.0), Some(policy.as_mut())).unwrap();
                match want {
                    Some(_) => {
                        assert_eq!(out.status, Status::Solved, "case {k} {planner:?}");
                        assert!(validate(&inst, &out.paths).is_valid(), "case {k} {planner:?}");
                    }
                    None => assert_eq!(out.status, Status::Infeasible, "case {k} {planner:?}"),
                }
            }
        }
    }
}

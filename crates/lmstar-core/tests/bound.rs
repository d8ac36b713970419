//! The pairwise lower bound: never above the brute-force optimum, never below the sum of the
//! distances, exact for two agents, and above the sum of the distances where agents must meet.

use std::time::{Duration, Instant};

use lmstar_core::bound::pairwise_lower_bound;
use lmstar_core::{Grid, Instance};

mod common;
use common::{benchmark_instance, random_cases, reference_optimum};

#[test]
fn the_pairwise_bound_lies_between_the_distances_and_the_optimum_on_random_tiny_instances() {
    let mut above = 0;
    let mut exact_pairs = 0;
    for (k, case) in random_cases(400, 23).iter().enumerate() {
        let inst = case.instance();
        let lb = pairwise_lower_bound(&inst, &inst.dist_tables(), None, None).unwrap();
        assert!(lb.complete && lb.solved == lb.candidates, "case {k}");
        assert!(lb.value >= lb.soc_lb, "case {k}");
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        assert!(!lb.infeasible || want.is_none(), "case {k}: a pair proved a feasible instance infeasible");
        // (An infeasible instance: any bound holds; a pair may prove it, `infeasible`.)
        if let Some(opt) = want {
            assert!(lb.value <= opt, "case {k}: bound {} above the optimum {opt}", lb.value);
            if case.starts.len() == 2 {
                // Two agents: their optimum where their paths meet, soc_lb (the optimum) where not.
                assert_eq!(lb.value, opt, "case {k}: two agents: the bound is their optimum");
                exact_pairs += usize::from(lb.candidates == 1);
            }
        }
        above += usize::from(lb.value > lb.soc_lb);
    }
    assert!(above > 20, "agents that must give way raise the bound: {above}");
    assert!(exact_pairs > 10, "{exact_pairs}");
}

#[test]
fn the_bound_rises_on_a_shipped_map_and_a_deadline_keeps_it_valid() {
    let inst = benchmark_instance(60);
    let tables = inst.dist_tables();
    let full = pairwise_lower_bound(&inst, &tables, None, None).unwrap();
    assert!(full.complete && full.value > full.soc_lb && full.matched > 0, "{full:?}");
    let cut = pairwise_lower_bound(&inst, &tables, Some(Instant::now() - Duration::from_secs(1)), None).unwrap();
    assert!(!cut.complete && cut.value == cut.soc_lb && cut.solved == 0, "{cut:?}");
}

#[test]
fn a_corridor_where_one_agent_must_wait_raises_the_bound_by_the_wait() {
    // Two agents head into the same corridor cell from either side of a T: one waits one step.
    //   . . .
    //   # . #
    let grid = std::sync::Arc::new(Grid::new(2, 3, vec![true, true, true, false, true, false]).unwrap());
    let inst = Instance::from_cells(grid, vec![0, 2], vec![4, 1]).unwrap();
    let lb = pairwise_lower_bound(&inst, &inst.dist_tables(), None, None).unwrap();
    assert_eq!(lb.soc_lb, 3);
    assert_eq!(lb.candidates, 1);
    assert!(lb.value > lb.soc_lb, "{lb:?}");
}

#[test]
fn pairs_grow_into_groups_that_raise_the_bound_on_a_shipped_map() {
    // Sixty agents on a 32 x 32 map: some pairs' agents meet a third agent, and the groups
    // solved together gain more than their pairs; the tiny-instance test above checks the
    // grown bound against the brute-force optimum.
    let inst = benchmark_instance(60);
    let lb = pairwise_lower_bound(&inst, &inst.dist_tables(), None, None).unwrap();
    assert!(lb.groups > 0 && lb.value > lb.pairs_value && lb.pairs_value > lb.soc_lb, "{lb:?}");
}

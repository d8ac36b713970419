//! Hand-made instances, limits and determinism on a real benchmark (policies: tests/policies.rs).

use std::sync::Arc;
use std::time::{Duration, Instant};

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::solution::validate;
use lmstar_core::{CoreError, Grid, Instance};

mod common;
use common::{benchmark_instance, reference_optimum};

fn instance(rows: &[&str], starts: &[(i64, i64)], goals: &[(i64, i64)]) -> Instance {
    Instance::new(Arc::new(Grid::from_ascii(rows).unwrap()), starts, goals).unwrap()
}

fn opts(planner: PlannerKind, inflation: f64) -> SolveOptions {
    SolveOptions { planner, inflation, time_limit: Some(Duration::from_secs(20)), ..SolveOptions::default() }
}

fn optimum(inst: &Instance) -> Option<u64> {
    let g = inst.grid();
    let s: Vec<usize> = inst.starts().iter().map(|&c| c as usize).collect();
    let t: Vec<usize> = inst.goals().iter().map(|&c| c as usize).collect();
    reference_optimum(g.height(), g.width(), g.free_mask(), &s, &t)
}

/// Solves with every variant at eps = 1 and checks status, validity and optimality.
fn check_all(inst: &Instance, want: Option<u64>) {
    assert_eq!(optimum(inst), want, "the reference disagrees with the hand computation");
    for planner in PlannerKind::ALL {
        let out = solve(inst, &opts(planner, 1.0), None).unwrap();
        match want {
            Some(cost) => {
                assert_eq!(out.status, Status::Solved, "{planner:?}");
                let report = validate(inst, &out.paths);
                assert!(report.is_valid(), "{planner:?}: {report}");
                assert_eq!(out.costs.unwrap().sum_of_loss, cost, "{planner:?}");
            }
            None => {
                assert_eq!(out.status, Status::Infeasible, "{planner:?}");
                assert!(out.paths.is_empty());
            }
        }
    }
}

#[test]
fn corridor_swap_through_a_side_pocket() {
    // Two agents swap ends of a corridor; one must step into the pocket below the middle.
    // Agent 1 reaches the pocket at t = 3 ((0,3), (0,2), (1,2)) and is home at t = 6; agent 0
    // waits one step at (0,1) and is home at t = 5: 6 + 5 = 11 is the optimum.
    let inst = instance(&[".....", "@@.@@"], &[(0, 0), (0, 4)], &[(0, 4), (0, 0)]);
    check_all(&inst, Some(11));
}

#[test]
fn two_cells_swap_is_infeasible() {
    let inst = instance(&[".."], &[(0, 0), (0, 1)], &[(0, 1), (0, 0)]);
    check_all(&inst, None);
    // Also as a 2x1 column.
    let inst = instance(&[".", "."], &[(0, 0), (1, 0)], &[(1, 0), (0, 0)]);
    check_all(&inst, None);
}

#[test]
fn corner_exchanges_on_an_open_3x3() {
    let rows = ["...", "...", "..."];
    // Diagonal corners swap pairwise: each agent needs 4 steps; they can rotate around the centre.
    let inst = instance(&rows, &[(0, 0), (2, 2), (0, 2), (2, 0)], &[(2, 2), (0, 0), (2, 0), (0, 2)]);
    let opt = optimum(&inst).unwrap();
    assert!(opt >= 16, "soc_lb is 16");
    check_all(&inst, Some(opt));
    // Adjacent corners exchange along the top and bottom rows.
    let inst = instance(&rows, &[(0, 0), (0, 2), (2, 0), (2, 2)], &[(0, 2), (0, 0), (2, 2), (2, 0)]);
    let opt = optimum(&inst).unwrap();
    check_all(&inst, Some(opt));
}

#[test]
fn agents_already_on_their_goals_cost_nothing() {
    let inst = instance(&["...", "..."], &[(0, 0), (1, 2)], &[(0, 0), (1, 2)]);
    for planner in PlannerKind::ALL {
        let out = solve(&inst, &opts(planner, 1.0), None).unwrap();
        assert_eq!(out.status, Status::Solved);
        assert_eq!(out.paths, vec![vec![inst.starts()[0]], vec![inst.starts()[1]]]);
        let c = out.costs.unwrap();
        assert_eq!((c.sum_of_loss, c.soc, c.makespan, c.soc_lb), (0, 0, 0, 0));
    }
}

#[test]
fn benchmark_runs_are_deterministic() {
    let inst = benchmark_instance(20);
    for planner in [PlannerKind::ODRMStar, PlannerKind::RMStar, PlannerKind::ODMStar] {
        let a = solve(&inst, &opts(planner, 1.1), None).unwrap();
        let b = solve(&inst, &opts(planner, 1.1), None).unwrap();
        assert_eq!(a.status, Status::Solved, "{planner:?}");
        assert!(validate(&inst, &a.paths).is_valid());
        assert_eq!(a.paths, b.paths);
        assert_eq!((a.stats.expanded, a.stats.generated), (b.stats.expanded, b.stats.generated));
        assert_eq!(a.stats.conflict_cells, b.stats.conflict_cells);
        assert!(a.stats.expanded > 0 && a.stats.conflicts > 0);
    }
}

#[test]
fn time_limit_is_honoured() {
    // 40 agents at eps = 1 is far beyond what ODrM* solves in a second.
    let inst = benchmark_instance(40);
    for limit in [0.2, 1.0] {
        let o = SolveOptions { time_limit: Some(Duration::from_secs_f64(limit)), ..opts(PlannerKind::ODRMStar, 1.0) };
        let t0 = Instant::now();
        let out = solve(&inst, &o, None).unwrap();
        let wall = t0.elapsed().as_secs_f64();
        assert_eq!(out.status, Status::Timeout);
        let slack = (0.05f64).max(0.05 * limit);
        assert!(wall >= limit && wall <= limit + slack, "limit {limit}s, returned after {wall:.3}s");
        assert!(out.paths.is_empty() && out.costs.is_none());
    }
    // Plain M* spends long stretches inside one full joint expansion (mostly pruning conflicting
    // combinations) and in back-propagation: the limit must hold there too. The search's own
    // clock (`runtime_s`, read as it stops) must stop within the usual slack; the caller's wall
    // time also includes freeing what the search built (about 100 MB after 0.3 s and 600 MB
    // after 3 s here: 10 to 100 ms measured, more on a loaded machine), so it gets twice that.
    let grid = Arc::new(lmstar_core::gen::unseen_map(1, 0));
    let seeded = lmstar_core::gen::unseen_instance(1, 0, grid, 40).unwrap();
    for (inst, limit) in [(&inst, 0.3), (&seeded, 3.0)] {
        let o = SolveOptions { time_limit: Some(Duration::from_secs_f64(limit)), ..opts(PlannerKind::MStar, 1.0) };
        let t0 = Instant::now();
        let out = solve(inst, &o, None).unwrap();
        let wall = t0.elapsed().as_secs_f64();
        assert_eq!(out.status, Status::Timeout);
        let slack = (0.05f64).max(0.05 * limit);
        let run = out.stats.runtime_s;
        assert!(run >= limit && run <= limit + slack, "M* stopped after {run:.3}s, limit {limit}s");
        assert!(wall <= limit + 2.0 * slack, "M* returned after {wall:.3}s, limit {limit}s");
    }
}

#[test]
fn node_limit_gives_node_limit() {
    let inst = benchmark_instance(40);
    let o = SolveOptions { node_limit: Some(5_000), ..opts(PlannerKind::ODRMStar, 1.0) };
    let out = solve(&inst, &o, None).unwrap();
    assert_eq!(out.status, Status::NodeLimit);
    assert_eq!(out.stats.generated, 5_000);
}

#[test]
fn expansion_limit_counts_every_expansion() {
    // ODrM* expands nodes again (back-propagation, later sub-planner queries): the expansion
    // limit bounds that work, where the node limit bounds only distinct nodes.
    let inst = benchmark_instance(40);
    // (Not M*: one full joint expansion of a large collision set can take longer than any limit.)
    for planner in [PlannerKind::ODRMStar, PlannerKind::ODMStar] {
        let o = SolveOptions { expansion_limit: Some(20_000), ..opts(planner, 1.0) };
        let out = solve(&inst, &o, None).unwrap();
        assert_eq!(out.status, Status::ExpansionLimit, "{planner:?}");
        assert_eq!(out.stats.expanded, 20_000, "{planner:?}");
        assert_eq!(out.status.as_str(), "expansion_limit");
    }
    // A limit the search does not reach changes nothing.
    let small = benchmark_instance(8);
    let free = solve(&small, &opts(PlannerKind::ODRMStar, 1.0), None).unwrap();
    let o = SolveOptions { expansion_limit: Some(free.stats.expanded), ..opts(PlannerKind::ODRMStar, 1.0) };
    let limited = solve(&small, &o, None).unwrap();
    assert_eq!(
        (limited.status, limited.paths, limited.stats.expanded),
        (Status::Solved, free.paths, free.stats.expanded)
    );
}

#[test]
fn memory_limit_gives_memory_limit() {
    let inst = benchmark_instance(40);
    for (planner, limit) in
        [(PlannerKind::MStar, 24u64 << 20), (PlannerKind::ODRMStar, 8 << 20), (PlannerKind::ODMStar, 3 << 20)]
    {
        let o = SolveOptions { memory_limit: Some(limit), ..opts(planner, 1.0) };
        let out = solve(&inst, &o, None).unwrap();
        assert_eq!(out.status, Status::MemoryLimit, "{planner:?}");
        assert_eq!(out.status.as_str(), "memory_limit");
        let used = out.stats.memory_bytes as f64;
        // Checked before every growth: at most a little above the limit (collision sets grow
        // between checks), at most one growth step (a chunk, a doubled index) below it.
        assert!(used <= limit as f64 * 1.02, "{planner:?}: {used} bytes for a limit of {limit}");
        assert!(used >= limit as f64 * 0.5, "{planner:?}: stopped at {used} bytes for a limit of {limit}");
    }
    // A limit the search does not reach changes nothing.
    let small = benchmark_instance(8);
    let free = solve(&small, &opts(PlannerKind::ODRMStar, 1.0), None).unwrap();
    let o = SolveOptions { memory_limit: Some(free.stats.memory_bytes), ..opts(PlannerKind::ODRMStar, 1.0) };
    let limited = solve(&small, &o, None).unwrap();
    assert_eq!((limited.status, &limited.paths), (Status::Solved, &free.paths));
    assert_eq!(limited.stats.memory_bytes, free.stats.memory_bytes);
    // Zero is not a limit.
    for o in [
        SolveOptions { memory_limit: Some(0), ..opts(PlannerKind::MStar, 1.0) },
        SolveOptions { expansion_limit: Some(0), ..opts(PlannerKind::MStar, 1.0) },
    ] {
        assert!(matches!(solve(&small, &o, None), Err(CoreError::InvalidArgument(_))));
    }
}

#[test]
fn bad_options_are_errors() {
    let inst = benchmark_instance(5);
    for eps in [0.5, f64::NAN, f64::INFINITY] {
        let err = solve(&inst, &opts(PlannerKind::MStar, eps), None).unwrap_err();
        assert!(matches!(err, CoreError::InvalidArgument(_)), "{err}");
    }
    assert!(PlannerKind::from_name("astar").is_err());
}

#[test]
fn cancel_flag_stops_the_search() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let inst = benchmark_instance(40);
    let flag = Arc::new(AtomicBool::new(false));
    let o = SolveOptions {
        time_limit: Some(Duration::from_secs(60)),
        cancel: Some(flag.clone()),
        ..opts(PlannerKind::ODRMStar, 1.0)
    };
    let setter = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(200));
        flag.store(true, Ordering::Relaxed);
    });
    let t0 = Instant::now();
    let err = solve(&inst, &o, None).unwrap_err();
    setter.join().unwrap();
    assert!(matches!(err, CoreError::Cancelled), "{err}");
    assert!(t0.elapsed() < Duration::from_millis(400), "took {:?}", t0.elapsed());
}

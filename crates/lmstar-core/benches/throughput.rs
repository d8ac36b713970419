//! Throughput and memory of the search, against plain M* run in the same process.
//!
//! `cargo bench -p lmstar-core --bench throughput [-- --quick] [--memory-only]` prints Markdown
//! tables:
//! 1. ODrM* at eps = 1.1 and 1.0 on `random-32-32-20` random-1 (first N = 10..40) and on seeded
//!    random 32x32 20 % instances: status, time to solve, expansions/s, generated/s, bytes per
//!    node, and the same for plain M* as the in-process baseline (ratio of times when both
//!    solve). Every solution is validated and checked against the inflation bound.
//! 2. Memory: a 40-agent search driven to 10 M generated nodes (M*, whose nodes all hold 40
//!    agents, and ODrM*), with the search's own accounting and the process's peak RSS.

use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, SolveOutput, Status};
use lmstar_core::solution::validate;
use lmstar_core::Instance;

mod common;

fn run(inst: &Instance, planner: PlannerKind, eps: f64, secs: f64, nodes: Option<u64>) -> SolveOutput {
    let o = SolveOptions {
        planner,
        inflation: eps,
        time_limit: Some(Duration::from_secs_f64(secs)),
        node_limit: nodes,
        ..SolveOptions::default()
    };
    let out = solve(inst, &o, None).unwrap();
    if out.status == Status::Solved {
        let report = validate(inst, &out.paths);
        assert!(report.is_valid(), "{report}");
    }
    out
}

fn rate(x: u64, s: f64) -> String {
    format!("{:.0} k", x as f64 / s.max(1e-9) / 1e3)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    if !std::env::args().any(|a| a == "--memory-only") {
        throughput(if quick { 2.0 } else { 10.0 });
    }
    memory(if quick { 1_000_000 } else { 10_000_000 });
}

fn throughput(limit: f64) {
    println!("## Throughput (time limit {limit} s)\n");
    println!("| instance | eps | ODrM* status | time (s) | expanded | exp/s | gen/s | bytes/node | sum of loss | M* status | M* time (s) | M* exp/s | M* time / ODrM* time |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut total_exp = 0u64;
    let mut total_time = 0f64;
    for (label, make) in [("random-32-32-20 random-1", 0), ("seeded random 20 % (seed 1)", 1)] {
        for n in [10, 20, 30, 40] {
            let inst = if make == 0 { common::movingai("random-32-32-20", 1, n) } else { common::seeded_random(1, n) };
            let mut exact = None;
            for eps in [1.0, 1.1] {
                let a = run(&inst, PlannerKind::ODRMStar, eps, limit, None);
                let b = run(&inst, PlannerKind::MStar, eps, limit, None);
                let cost = a.costs.map(|c| c.sum_of_loss);
                if eps == 1.0 {
                    exact = cost;
                    if let (Some(x), Some(y)) = (cost, b.costs.map(|c| c.sum_of_loss)) {
                        assert_eq!(x, y, "M* and ODrM* disagree on the optimum");
                    }
                } else if let (Some(c), Some(e)) = (cost, exact) {
                    assert!(c >= e && c as f64 <= eps * e as f64, "bound violated: {c} vs optimal {e}");
                }
                let (sa, sb) = (&a.stats, &b.stats);
                total_exp += sa.expanded;
                total_time += sa.runtime_s;
                let ratio = if a.status == Status::Solved && b.status == Status::Solved {
                    format!("{:.2}", sb.runtime_s / sa.runtime_s.max(1e-9))
                } else {
                    "-".into()
                };
                println!(
                    "| {label} N={n} | {eps} | {} | {:.3} | {} | {} | {} | {:.0} | {} | {} | {:.3} | {} | {ratio} |",
                    a.status.as_str(),
                    sa.runtime_s,
                    sa.expanded,
                    rate(sa.expanded, sa.runtime_s),
                    rate(sa.generated, sa.runtime_s),
                    sa.memory_bytes as f64 / sa.generated.max(1) as f64,
                    cost.map_or("-".into(), |c| c.to_string()),
                    b.status.as_str(),
                    sb.runtime_s,
                    rate(sb.expanded, sb.runtime_s),
                );
            }
        }
    }
    let overall = total_exp as f64 / total_time;
    println!(
        "\nODrM* overall: {total_exp} expansions in {total_time:.1} s = {:.0} k expansions/s (target >= 250 k)",
        overall / 1e3
    );
    assert!(overall >= 250e3, "below the 250 k expansions/s target");
}

fn memory(nodes: u64) {
    println!("\n## Memory: 40 agents of random-32-32-20 random-1, eps = 1.0, driven to {nodes} generated nodes\n");
    println!("| planner | status | generated | time (s) | search bytes | bytes/node | peak RSS of the process |");
    println!("|---|---|---|---|---|---|---|");
    let inst = common::movingai("random-32-32-20", 1, 40);
    for planner in [PlannerKind::MStar, PlannerKind::ODRMStar] {
        let out = run(&inst, planner, 1.0, 600.0, Some(nodes));
        let s = &out.stats;
        let rss = common::peak_rss().unwrap_or(0);
        println!(
            "| {} | {} | {} | {:.1} | {:.2} GB | {:.0} | {:.2} GB |",
            planner.name(),
            out.status.as_str(),
            s.generated,
            s.runtime_s,
            s.memory_bytes as f64 / 1e9,
            s.memory_bytes as f64 / s.generated.max(1) as f64,
            rss as f64 / 1e9
        );
        if out.status == Status::NodeLimit {
            assert!(s.memory_bytes < 4_000_000_000, "the search holds more than 4 GB");
        }
    }
}

//! Solve rates of ODrM* (eps = 1.1) on the four shipped MovingAI maps, N = 5..60.
//!
//! `cargo bench -p lmstar-core --bench solve_rates [-- --limit SECONDS]` (default 10 s). For
//! each scenario the agents are added five at a time; once a scenario fails at N, larger N on
//! it are counted as failures without running them (the usual "chain" protocol), which the
//! table marks. Every solution is validated.

use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::solution::validate;

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let limit: f64 =
        args.iter().position(|a| a == "--limit").and_then(|i| args.get(i + 1)).map_or(10.0, |s| s.parse().unwrap());
    let maps: [(&str, usize); 4] =
        [("random-32-32-20", 1), ("room-32-32-4", 5), ("maze-32-32-2", 5), ("maze-32-32-4", 5)];
    let ns: Vec<usize> = (5..=60).step_by(5).collect();
    println!("ODrM*, eps = 1.1, time limit {limit} s: solved / scenarios (mean time of solved runs, s)\n");
    print!("| map |");
    for n in &ns {
        print!(" N={n} |");
    }
    println!();
    println!("|---|{}", "---|".repeat(ns.len()));
    for (map, scens) in maps {
        let mut solved = vec![0usize; ns.len()];
        let mut times = vec![0f64; ns.len()];
        for scen in 1..=scens {
            for (k, &n) in ns.iter().enumerate() {
                let inst = common::movingai(map, scen, n);
                let o = SolveOptions {
                    planner: PlannerKind::ODRMStar,
                    inflation: 1.1,
                    time_limit: Some(Duration::from_secs_f64(limit)),
                    ..SolveOptions::default()
                };
                let out = solve(&inst, &o, None).unwrap();
                if out.status != Status::Solved {
                    eprintln!("{map} random-{scen}: stops at N={n} ({})", out.status.as_str());
                    break;
                }
                assert!(validate(&inst, &out.paths).is_valid());
                solved[k] += 1;
                times[k] += out.stats.runtime_s;
            }
        }
        print!("| {map} |");
        for k in 0..ns.len() {
            let pct = 100.0 * solved[k] as f64 / scens as f64;
            if solved[k] > 0 {
                print!(" {pct:.0} % ({:.2}) |", times[k] / solved[k] as f64);
            } else {
                print!(" {pct:.0} % |");
            }
        }
        println!();
    }
}

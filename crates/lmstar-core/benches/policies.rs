//! The native base policies against `phi_i` (the optimal policy): the same planner, eps and
//! instances, side by side, on the shipped 32 x 32 MovingAI maps (every scenario, N = 5..60 in
//! steps of 5).
//!
//! `cargo bench -p lmstar-core --bench policies [-- --limit SECONDS] [--planners odrmstar,mstar]
//! [--eps 1.1,10] [--policies avoid,paths]` (defaults: 10 s, ODrM* and M*, eps 1.1 and 10,
//! `avoid` and `paths`). Each scenario follows the chain protocol per policy (after its first
//! failure at N, larger N count as failures). Every solution is validated. Reports, per planner
//! and eps: instances solved per N and in total, and for each policy, over the instances it and
//! `optimal` both solved, the ratios policy / optimal of nodes generated, nodes expanded, runtime,
//! the mean max collision set and the cost.

use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::policy::{BasePolicy, PolicyOptions};
use lmstar_core::solution::validate;

mod common;

const MAPS: [(&str, usize); 4] =
    [("random-32-32-20", 1), ("room-32-32-4", 5), ("maze-32-32-2", 5), ("maze-32-32-4", 5)];

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).map(|s| s.as_str())
}

/// One run's measures: (generated, expanded, runtime, max collision set, sum of loss).
type Run = (u64, u64, f64, u32, u64);

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let limit: f64 = arg(&args, "--limit").map_or(10.0, |s| s.parse().expect("--limit SECONDS"));
    let planners: Vec<PlannerKind> = arg(&args, "--planners")
        .unwrap_or("odrmstar,mstar")
        .split(',')
        .map(|p| PlannerKind::from_name(p).expect("--planners"))
        .collect();
    let epss: Vec<f64> =
        arg(&args, "--eps").unwrap_or("1.1,10").split(',').map(|e| e.parse().expect("--eps")).collect();
    let ns: Vec<usize> = (5..=60).step_by(5).collect();
    let policies: Vec<BasePolicy> = std::iter::once(Ok(BasePolicy::Optimal))
        .chain(arg(&args, "--policies").unwrap_or("avoid,paths").split(',').map(BasePolicy::from_name))
        .collect::<Result<_, _>>()
        .expect("--policies");
    let names: Vec<&str> = policies.iter().map(|p| p.name()).collect();
    println!(
        "{} against optimal, time limit {limit} s, maps: {}\n",
        names[1..].join(", "),
        MAPS.map(|m| m.0).join(", ")
    );
    for &planner in &planners {
        for &eps in &epss {
            // runs[policy][instance]: None if not solved.
            let mut runs: Vec<Vec<Option<Run>>> = vec![Vec::new(); policies.len()];
            let mut per_n = vec![vec![0usize; ns.len()]; policies.len()];
            let mut total = 0usize;
            for (map, scens) in MAPS {
                for scen in 1..=scens {
                    for (pi, &policy) in policies.iter().enumerate() {
                        let mut failed = false;
                        for (k, &n) in ns.iter().enumerate() {
                            if failed {
                                runs[pi].push(None);
                                continue;
                            }
                            let inst = common::movingai(map, scen, n);
                            let o = SolveOptions {
                                planner,
                                inflation: eps,
                                time_limit: Some(Duration::from_secs_f64(limit)),
                                policy: PolicyOptions { base: policy, ..PolicyOptions::default() },
                                ..SolveOptions::default()
                            };
                            let out = solve(&inst, &o, None).unwrap();
                            if out.status != Status::Solved {
                                failed = true;
                                runs[pi].push(None);
                                continue;
                            }
                            assert!(validate(&inst, &out.paths).is_valid(), "{map} {scen} N={n} {policy:?}");
                            per_n[pi][k] += 1;
                            let s = &out.stats;
                            runs[pi].push(Some((
                                s.generated,
                                s.expanded,
                                s.runtime_s,
                                s.max_collision_set,
                                out.costs.unwrap().sum_of_loss,
                            )));
                        }
                    }
                    total += ns.len();
                }
            }
            println!("### {} eps = {eps}\n", planner.name());
            print!("| policy |");
            for n in &ns {
                print!(" N={n} |");
            }
            println!(" solved of {total} |");
            println!("|---|{}---|", "---|".repeat(ns.len()));
            for (pi, policy) in policies.iter().enumerate() {
                print!("| {} |", policy.name());
                for c in &per_n[pi] {
                    print!(" {c} |");
                }
                println!(" {} |", per_n[pi].iter().sum::<usize>());
            }
            println!();
            for (pi, name) in names.iter().enumerate().skip(1) {
                let both: Vec<(Run, Run)> =
                    runs[0].iter().zip(&runs[pi]).filter_map(|(a, b)| Some(((*a)?, (*b)?))).collect();
                let ratio = |f: &dyn Fn(&Run) -> f64| median(both.iter().map(|(a, b)| f(b) / f(a).max(1e-9)).collect());
                let mean = |f: &dyn Fn(&(Run, Run)) -> f64| both.iter().map(f).sum::<f64>() / both.len().max(1) as f64;
                println!(
                    "{name}: both solved: {}; median {name}/optimal: generated {:.3}, expanded {:.3}, runtime {:.3}; mean max collision set {:.2} -> {:.2} ({:+.1} %); mean sum of loss ratio {:.4}\n",
                    both.len(),
                    ratio(&|r| r.0 as f64),
                    ratio(&|r| r.1 as f64),
                    ratio(&|r| r.2),
                    mean(&|(a, _)| a.3 as f64),
                    mean(&|(_, b)| b.3 as f64),
                    100.0 * (mean(&|(_, b)| b.3 as f64) / mean(&|(a, _)| a.3 as f64).max(1e-9) - 1.0),
                    mean(&|(a, b)| b.4 as f64 / a.4 as f64),
                );
            }
        }
    }
}

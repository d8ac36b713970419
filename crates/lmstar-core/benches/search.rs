//! Criterion benchmarks of the search, asserting the cost of every timed run.
//!
//! `cargo bench -p lmstar-core --bench search`. Each instance is solved once before timing to
//! get its cost (checked with the validator and, across inflations, against the bound); every
//! timed run must return the same status and cost.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::solution::validate;
use lmstar_core::Instance;

mod common;

fn opts(planner: PlannerKind, inflation: f64) -> SolveOptions {
    SolveOptions { planner, inflation, time_limit: Some(Duration::from_secs(60)), ..SolveOptions::default() }
}

/// Solves once, validates, and returns the sum of loss.
fn reference_cost(inst: &Instance, o: &SolveOptions) -> u64 {
    let out = solve(inst, o, None).unwrap();
    assert_eq!(out.status, Status::Solved);
    let report = validate(inst, &out.paths);
    assert!(report.is_valid(), "{report}");
    out.costs.unwrap().sum_of_loss
}

fn bench_instances(c: &mut Criterion) {
    // (name, instance, inflations). At N = 10 the eps = 1.0 optimum is known and bounds the
    // eps = 1.1 cost; at N = 20 and 40 the optimum is out of reach, so only eps = 1.1 runs.
    let cases: Vec<(String, Instance, Vec<f64>)> = vec![
        ("random-32-32-20/N=10".into(), common::movingai("random-32-32-20", 1, 10), vec![1.0, 1.1]),
        ("seeded-random-20%/N=10".into(), common::seeded_random(1, 10), vec![1.0, 1.1]),
        ("random-32-32-20/N=20".into(), common::movingai("random-32-32-20", 1, 20), vec![1.1]),
        ("seeded-random-20%/N=20".into(), common::seeded_random(1, 20), vec![1.1]),
        ("seeded-random-20%/N=40".into(), common::seeded_random(1, 40), vec![1.1]),
    ];
    let mut group = c.benchmark_group("odrmstar");
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    for (name, inst, inflations) in &cases {
        let optimal = inflations.contains(&1.0).then(|| reference_cost(inst, &opts(PlannerKind::ODRMStar, 1.0)));
        for &eps in inflations {
            let o = opts(PlannerKind::ODRMStar, eps);
            let cost = reference_cost(inst, &o);
            if let Some(optimal) = optimal {
                assert!(cost >= optimal && cost as f64 <= eps * optimal as f64, "{name}: {cost} vs optimal {optimal}");
            }
            group.bench_with_input(BenchmarkId::new(format!("eps={eps}"), name), inst, |b, inst| {
                b.iter(|| {
                    let out = solve(inst, &o, None).unwrap();
                    assert_eq!(out.costs.map(|c| c.sum_of_loss), Some(cost));
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_instances);
criterion_main!(benches);

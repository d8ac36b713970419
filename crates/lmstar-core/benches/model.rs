//! The learned policy's inference: the native MLP evaluator against tract on the same model and
//! observations, then LM*(ODrM*) with each, in the same process.
//!
//! `cargo bench -p lmstar-core --bench model [-- --model M.onnx]` (default: the shipped
//! `lmstar-local.onnx`). Part 1 times `PolicyModel::run` at batch 1, 2, 4, 8 and 16 on the
//! observations of the 35 agents of maze-32-32-2 random-4 at their starts, asserting that both
//! engines agree within 1e-4. Part 2 solves three instances with LM*(ODrM*) (tie-break, gate 2,
//! eps 1.1, 10 s) once per engine, validates every solution and reports expansions, the time in
//! the model and per expansion.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, Status};
use lmstar_core::obs::local::{LocalObs, LOCAL_LEN};
use lmstar_core::policy::learned::{LearnedPolicy, PolicyModel};
use lmstar_core::policy::{BasePolicy, PolicyMode, PolicyOptions};
use lmstar_core::solution::validate;

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.iter().position(|a| a == "--model").and_then(|i| args.get(i + 1)).map_or_else(
        || PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/lmstar/models/lmstar-local.onnx")),
        PathBuf::from,
    );
    let native = PolicyModel::load(&path).expect("model");
    assert!(native.native(), "{} is not a plain MLP: nothing to compare", path.display());
    let tract = PolicyModel::load(&path).expect("model").tract_only();

    let inst = common::movingai("maze-32-32-2", 4, 35);
    let tables = inst.dist_tables();
    let agents: Vec<u32> = (0..35).collect();
    let mut obs = vec![0f32; 35 * LOCAL_LEN];
    for j in 0..35 {
        LocalObs::new(inst.grid(), &tables).fill(
            &agents,
            inst.starts(),
            j,
            &mut obs[j * LOCAL_LEN..(j + 1) * LOCAL_LEN],
        );
    }
    println!("model {}\n\nbatch  native us/obs  tract us/obs  tract/native", path.display());
    for b in [1usize, 2, 4, 8, 16] {
        let x = &obs[..b * LOCAL_LEN];
        let (a, r) = (native.run(x, b).unwrap(), tract.run(x, b).unwrap());
        assert!(a.iter().zip(&r).all(|(a, r)| (a - r).abs() <= 1e-4 * (1.0 + r.abs())), "engines disagree");
        let reps = 20_000 / b;
        let time = |m: &PolicyModel| {
            let t0 = Instant::now();
            for _ in 0..reps {
                std::hint::black_box(m.run(std::hint::black_box(x), b).unwrap());
            }
            t0.elapsed().as_secs_f64() * 1e6 / (reps * b) as f64
        };
        let (tn, tt) = (time(&native), time(&tract));
        println!("{b:5}  {tn:13.2}  {tt:12.2}  {:12.2}", tt / tn);
    }

    println!("\nLM*(ODrM*), tie-break, gate 2, eps 1.1, 10 s");
    println!("instance                 engine  status    expanded  model s  policy s  us/expansion");
    for (map, scen, n) in [("random-32-32-20", 1, 30), ("room-32-32-4", 1, 30), ("maze-32-32-2", 1, 30)] {
        let inst = common::movingai(map, scen, n);
        for (name, model) in [("native", &native), ("tract", &tract)] {
            let opts = SolveOptions {
                planner: PlannerKind::ODRMStar,
                inflation: 1.1,
                time_limit: Some(Duration::from_secs(10)),
                policy: PolicyOptions {
                    base: BasePolicy::Avoid,
                    mode: PolicyMode::TieBreak,
                    gate_radius: Some(2),
                    ..PolicyOptions::default()
                },
                ..SolveOptions::default()
            };
            let mut policy = LearnedPolicy::new(model, inst.grid_arc().clone(), inst.goals(), 0.0);
            let out = solve(&inst, &opts, Some(&mut policy)).unwrap();
            if out.status == Status::Solved {
                assert!(validate(&inst, &out.paths).is_valid(), "{map} {name}: invalid solution");
            }
            let s = &out.stats;
            println!(
                "{:24} {name:6}  {:8}  {:8}  {:7.3}  {:8.3}  {:12.2}",
                format!("{map}-{scen} N={n}"),
                out.status.as_str(),
                s.expanded,
                policy.stats.model_s,
                s.policy_time_s,
                s.runtime_s * 1e6 / s.expanded.max(1) as f64
            );
        }
    }
}

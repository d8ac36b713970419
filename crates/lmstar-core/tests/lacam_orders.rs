//! LaCAM with an external policy as PIBT's order: complete and optimal in the end whatever the
//! policy answers, deterministic, gated, and strict about answers no search can take.

use std::time::Duration;

use lmstar_core::dist::DistTable;
use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, SolveOutput, Status};
use lmstar_core::policy::{Answer, IndividualPolicy, PolicyMode, PolicyOptions};
use lmstar_core::solution::validate;
use lmstar_core::{Cell, CoreError, Grid, Instance};

mod common;
use common::{benchmark_instance, random_cases, reference_optimum, Lcg};

fn opts(anytime: bool, seed: u64, mode: PolicyMode, gate_radius: Option<u32>) -> SolveOptions {
    SolveOptions {
        planner: PlannerKind::LaCAM,
        time_limit: Some(Duration::from_secs(30)),
        anytime,
        seed,
        policy: PolicyOptions { mode, gate_radius, ..PolicyOptions::default() },
        ..SolveOptions::default()
    }
}

fn valid(inst: &Instance, out: &SolveOutput) {
    assert_eq!(out.status, Status::Solved);
    let report = validate(inst, &out.paths);
    assert!(report.is_valid(), "{:?}", report.violations);
    assert_eq!(out.search_cost, Some(report.costs.unwrap().sum_of_loss));
}

/// The policies under test: scores from the distance (a good order), a wait above all (a bad
/// one: every agent stays unless the fallback moves it), seeded random scores, and one move.
enum Kind {
    Greedy,
    Wait,
    Random(Lcg),
    Action,
}

struct Scripted {
    kind: Kind,
    grid: Grid,
    tables: Vec<DistTable>,
    asked: u64,
}

impl Scripted {
    fn new(inst: &Instance, kind: Kind) -> Scripted {
        Scripted { kind, grid: inst.grid().clone(), tables: inst.dist_tables(), asked: 0 }
    }
}

impl IndividualPolicy for Scripted {
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        for (&k, o) in ask.iter().zip(out.iter_mut()) {
            self.asked += 1;
            let (i, c) = (agents[k as usize] as usize, config[k as usize]);
            *o = match &mut self.kind {
                Kind::Greedy => {
                    let mut s = [f32::MIN; 5];
                    for (a, &u) in self.grid.moves(c).iter().enumerate() {
                        if u != lmstar_core::grid::NO_CELL {
                            s[a] = -(self.tables[i].dist(u) as f32);
                        }
                    }
                    Answer::Scores(s)
                }
                Kind::Wait => Answer::Scores([0.0, -4.0, -4.0, -4.0, -4.0]),
                Kind::Random(rng) => Answer::Scores(std::array::from_fn(|_| rng.below(1000) as f32)),
                Kind::Action => Answer::Action((i % 5) as u8),
            };
        }
        Ok(())
    }
}

#[test]
fn any_policy_order_keeps_lacam_complete_and_optimal_in_the_end_on_random_tiny_instances() {
    let cases = random_cases(120, 11);
    let mut infeasible = 0;
    for (k, case) in cases.iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for mode in [PolicyMode::Free, PolicyMode::TieBreak] {
            for kind in [Kind::Greedy, Kind::Wait, Kind::Random(Lcg(k as u64)), Kind::Action] {
                let mut p = Scripted::new(&inst, kind);
                let out = solve(&inst, &opts(true, k as u64, mode, None), Some(&mut p)).unwrap();
                match want {
                    Some(opt) => {
                        valid(&inst, &out);
                        assert!(out.proven_optimal, "case {k} {mode:?}");
                        assert_eq!(out.costs.as_ref().unwrap().sum_of_loss, opt, "case {k} {mode:?}");
                    }
                    None => assert_eq!(out.status, Status::Infeasible, "case {k} {mode:?}"),
                }
                assert!(p.asked > 0 || inst.starts() == inst.goals());
                assert_eq!(out.stats.policy_asked, p.asked, "every answer asked is counted");
            }
        }
        infeasible += usize::from(want.is_none());
    }
    assert!(infeasible > 0 && infeasible < cases.len() / 2);
}

#[test]
fn a_policy_order_is_deterministic_gated_and_solves_hundreds_of_agents() {
    let inst = benchmark_instance(200);
    let run = |kind: Kind, gate: Option<u32>, mode: PolicyMode| {
        let mut p = Scripted::new(&inst, kind);
        let out = solve(&inst, &opts(false, 5, mode, gate), Some(&mut p)).unwrap();
        valid(&inst, &out);
        out
    };
    let a = run(Kind::Greedy, None, PolicyMode::Free);
    let b = run(Kind::Greedy, None, PolicyMode::Free);
    assert_eq!(a.paths, b.paths, "same seed, same solution");
    // Scores from the distance share their ranks where the distance ties: plain LaCAM's order,
    // seeded tie-break included, so the same search.
    let plain = solve(
        &inst,
        &SolveOptions { policy: PolicyOptions::default(), ..opts(false, 5, PolicyMode::Free, None) },
        None,
    )
    .unwrap();
    assert_eq!((a.paths.clone(), a.stats.expanded), (plain.paths, plain.stats.expanded));
    assert_eq!((a.stats.expanded, a.stats.generated), (b.stats.expanded, b.stats.generated));
    // Without a gate every agent of every prepared configuration is asked, but stuck ones.
    assert!(a.stats.policy_asked > 0 && a.stats.policy_asked <= a.stats.policy_queries);
    let gated = run(Kind::Greedy, Some(1), PolicyMode::Free);
    assert!(gated.stats.policy_asked < gated.stats.policy_queries, "the gate lets only crowded agents through");
    // A policy that keeps every agent waiting: the stuck-agent fallback (distance order) moves them.
    let waits = run(Kind::Wait, None, PolicyMode::Free);
    assert!(waits.stats.policy_asked < waits.stats.policy_queries, "stuck agents are not asked");
    run(Kind::Wait, Some(2), PolicyMode::TieBreak);
}

#[test]
fn answers_no_search_can_take_are_errors_and_bounded_mode_is_refused() {
    struct Bad(Answer);
    impl IndividualPolicy for Bad {
        fn answer(&mut self, _: &[u32], _: &[Cell], _: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
            out.fill(self.0);
            Ok(())
        }
    }
    let inst = benchmark_instance(10);
    for bad in [Answer::Action(7), Answer::Scores([0.0, f32::NAN, 0.0, 0.0, 0.0]), Answer::Cell(u32::MAX - 1)] {
        let err = solve(&inst, &opts(false, 0, PolicyMode::Free, None), Some(&mut Bad(bad))).unwrap_err();
        assert!(matches!(err, CoreError::Policy(_)), "{bad:?}: {err}");
    }
    let err = solve(&inst, &opts(false, 0, PolicyMode::Bounded, None), Some(&mut Bad(Answer::Action(0)))).unwrap_err();
    assert!(matches!(&err, CoreError::InvalidArgument(m) if m.contains("bounded")), "{err}");
}

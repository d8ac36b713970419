//! The race (`SolveOptions::race`): a policy search against the plain planner, interleaved by
//! expansion counts. The raced result must be exactly one of the two searches' own results (the
//! one that finishes first in the interleaved order), within the work bounds the option states,
//! and deterministic; limits are split, errors and cancels pass through, and the bound stays.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, RaceWinner, SolveOptions, SolveOutput, Status};
use lmstar_core::policy::{Answer, BasePolicy, IndividualPolicy, PolicyMode, PolicyOptions};
use lmstar_core::solution::validate;
use lmstar_core::{Cell, CoreError};

mod common;
use common::{benchmark_instance, random_cases, reference_optimum};

fn opts(planner: PlannerKind, inflation: f64, policy: PolicyOptions, race: Option<u32>) -> SolveOptions {
    SolveOptions {
        planner,
        inflation,
        time_limit: Some(Duration::from_secs(5)),
        policy,
        race,
        race_slice: SLICE,
        ..SolveOptions::default()
    }
}

/// Short turns, so that small instances see many of them.
const SLICE: u64 = 256;

fn avoid() -> PolicyOptions {
    PolicyOptions { base: BasePolicy::Avoid, ..PolicyOptions::default() }
}

/// Scores that prefer waiting: a poor policy in free mode, slow to reach any goal.
struct PreferWait;
impl IndividualPolicy for PreferWait {
    fn answer(&mut self, _: &[u32], _: &[Cell], _: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        out.fill(Answer::Scores([10.0, 1.0, 2.0, 3.0, 4.0]));
        Ok(())
    }
}

/// Fails on its `fail_after`-th call.
struct FailsLater(usize);
impl IndividualPolicy for FailsLater {
    fn answer(&mut self, _: &[u32], c: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        if self.0 == 0 {
            return Err(CoreError::Policy("model crashed".into()));
        }
        self.0 -= 1;
        for (o, &j) in out.iter_mut().zip(ask) {
            *o = Answer::Cell(c[j as usize]);
        }
        Ok(())
    }
}

/// Answers like [`FailsLater`], but panics instead of failing.
struct PanicsLater(usize);
impl IndividualPolicy for PanicsLater {
    fn answer(&mut self, p: &[u32], c: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        assert!(self.0 > 0, "the policy panics");
        FailsLater(self.0).answer(p, c, ask, out)?;
        self.0 -= 1;
        Ok(())
    }
}

/// Checks that `raced` is the result of the search that won, within the stated work bounds.
fn check_race(raced: &SolveOutput, alone: &SolveOutput, plain: &SolveOutput, k: u32, what: &str) {
    let s = SLICE;
    let k = u64::from(k);
    let winner = raced.race_winner.unwrap_or_else(|| panic!("{what}: no winner reported"));
    let (won, p, b) = match winner {
        RaceWinner::Policy => {
            (alone, alone.stats.expanded, plain.stats.expanded.min(s * (alone.stats.expanded / (k * s))))
        }
        RaceWinner::Base => {
            (plain, alone.stats.expanded.min(k * s * (1 + plain.stats.expanded / s)), plain.stats.expanded)
        }
    };
    assert_eq!(raced.status, won.status, "{what}");
    assert_eq!(raced.paths, won.paths, "{what}: the raced paths are not the winner's own");
    assert_eq!(raced.stats.max_collision_set, won.stats.max_collision_set, "{what}");
    // The loser ran at most its turns' worth (less if it ended on its own first).
    assert!(raced.stats.expanded <= p + b, "{what}: {} expansions > {p} + {b}", raced.stats.expanded);
    assert!(raced.stats.expanded >= won.stats.expanded, "{what}");
    // The winner is the search that ends first in the interleaved order: the policy search ends
    // in its turn floor(P / (k S)) + 1, the plain one in its turn floor(B / S) + 1, and the
    // policy search's turn comes first.
    let turn_of = |o: &SolveOutput, slice: u64| match o.status {
        Status::Solved | Status::Infeasible => o.stats.expanded / slice + 1,
        _ => u64::MAX,
    };
    let expected = if turn_of(alone, k * s) <= turn_of(plain, s) { RaceWinner::Policy } else { RaceWinner::Base };
    assert_eq!(winner, expected, "{what}: P = {}, B = {}", alone.stats.expanded, plain.stats.expanded);
}

#[test]
fn the_raced_result_is_the_winners_own_within_the_work_bound() {
    let mut winners = [0usize; 2];
    for (n, eps) in [(10, 1.0), (10, 1.1), (20, 1.1), (30, 1.1)] {
        let inst = benchmark_instance(n);
        for planner in PlannerKind::ALL {
            {
                if !planner.recursive() && n > 20 {
                    continue; // M* and ODM* are slow here, and the cases add nothing
                }
                let plain = solve(&inst, &opts(planner, eps, PolicyOptions::default(), None), None).unwrap();
                for k in [1, 4] {
                    let what = format!("n {n} {planner:?} eps {eps} k {k}");
                    let alone = solve(&inst, &opts(planner, eps, avoid(), None), None).unwrap();
                    let raced = solve(&inst, &opts(planner, eps, avoid(), Some(k)), None).unwrap();
                    if [&plain, &alone, &raced].iter().any(|o| o.status != Status::Solved) {
                        continue; // a timeout: nothing to compare, and not deterministic
                    }
                    check_race(&raced, &alone, &plain, k, &format!("{what} avoid"));
                    assert!(validate(&inst, &raced.paths).is_valid(), "{what}");
                    let again = solve(&inst, &opts(planner, eps, avoid(), Some(k)), None).unwrap();
                    assert_eq!((&raced.paths, raced.stats.expanded), (&again.paths, again.stats.expanded), "{what}");
                    winners[usize::from(raced.race_winner == Some(RaceWinner::Base))] += 1;
                }
            }
        }
    }
    // A waiting policy in free mode, expanded with the base policy only once the open list runs
    // dry (so each node is expanded twice), loses to the plain planner at even turns.
    for planner in PlannerKind::ALL {
        let inst = benchmark_instance(16);
        let free = PolicyOptions { mode: PolicyMode::Free, fallback_slack: f64::INFINITY, ..PolicyOptions::default() };
        let plain = solve(&inst, &opts(planner, 1.1, PolicyOptions::default(), None), None).unwrap();
        let alone = solve(&inst, &opts(planner, 1.1, free.clone(), None), Some(&mut PreferWait)).unwrap();
        let raced = solve(&inst, &opts(planner, 1.1, free, Some(1)), Some(&mut PreferWait)).unwrap();
        check_race(&raced, &alone, &plain, 1, &format!("{planner:?} waiting policy"));
        winners[usize::from(raced.race_winner == Some(RaceWinner::Base))] += 1;
        assert!(raced.stats.policy_queries > 0, "{planner:?}: the losing policy's queries are counted");
    }
    assert!(winners[0] > 0 && winners[1] > 0, "both sides must win somewhere: {winners:?}");
}

/// The fields of a result that a race must give the same in both of its modes.
fn race_output(o: &SolveOutput) -> impl PartialEq + std::fmt::Debug + '_ {
    let s = &o.stats;
    let work = (s.expanded, s.generated, s.memory_bytes, s.max_collision_set, s.policy_queries, s.policy_asked);
    (o.status, &o.paths, o.race_winner, work, s.policy_overrides, s.subplanners)
}

/// Runs the race in both modes (with [`PreferWait`] as the policy if `prefer_wait`) and checks
/// that they agree; the winner (None on a timeout).
fn both_modes(
    inst: &lmstar_core::Instance,
    planner: PlannerKind,
    eps: f64,
    policy: &PolicyOptions,
    k: u32,
    prefer_wait: bool,
) -> Option<RaceWinner> {
    let what = format!("{planner:?} eps {eps} k {k} {:?}", policy.mode);
    let serial = opts(planner, eps, policy.clone(), Some(k));
    let parallel = SolveOptions { race_parallel: true, ..serial.clone() };
    let run = |o: &SolveOptions| match prefer_wait {
        true => solve(inst, o, Some(&mut PreferWait)).unwrap(),
        false => solve(inst, o, None).unwrap(),
    };
    let (a, b) = (run(&serial), run(&parallel));
    if a.status == Status::Timeout || b.status == Status::Timeout {
        return None; // not deterministic
    }
    assert_eq!(race_output(&a), race_output(&b), "{what}");
    a.race_winner
}

#[test]
fn a_parallel_race_gives_the_serial_races_result() {
    let mut winners = Vec::new();
    for (n, eps) in [(10, 1.0), (10, 1.1), (20, 1.1), (30, 1.1)] {
        let inst = benchmark_instance(n);
        for planner in PlannerKind::ALL {
            if !planner.recursive() && n > 20 {
                continue;
            }
            for k in [1, 4] {
                winners.push(both_modes(&inst, planner, eps, &avoid(), k, false));
            }
        }
    }
    let free = PolicyOptions { mode: PolicyMode::Free, fallback_slack: f64::INFINITY, ..PolicyOptions::default() };
    let inst = benchmark_instance(16);
    for planner in PlannerKind::ALL {
        winners.push(both_modes(&inst, planner, 1.1, &free, 1, true));
    }
    for side in [RaceWinner::Policy, RaceWinner::Base] {
        assert!(winners.contains(&Some(side)), "{side:?} must win somewhere: {winners:?}");
    }
}

#[test]
fn a_race_keeps_the_bound_and_optimality() {
    for (c, case) in random_cases(120, 5).iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            for eps in [1.0, 1.5] {
                let out = solve(&inst, &opts(planner, eps, avoid(), Some(1)), None).unwrap();
                match want {
                    None => assert_eq!(out.status, Status::Infeasible, "case {c}"),
                    Some(opt) => {
                        assert_eq!(out.status, Status::Solved, "case {c}");
                        assert!(validate(&inst, &out.paths).is_valid(), "case {c}");
                        let cost = out.costs.unwrap().sum_of_loss as f64;
                        assert!(cost <= eps * opt as f64 + 1e-9, "case {c} {planner:?} eps {eps}: {cost} vs {opt}");
                    }
                }
            }
        }
    }
}

#[test]
fn a_plain_policy_runs_no_race_and_bad_shares_are_errors() {
    let inst = benchmark_instance(10);
    let plain = solve(&inst, &opts(PlannerKind::ODRMStar, 1.0, PolicyOptions::default(), None), None).unwrap();
    let raced = solve(&inst, &opts(PlannerKind::ODRMStar, 1.0, PolicyOptions::default(), Some(3)), None).unwrap();
    assert_eq!(raced.race_winner, None);
    assert_eq!((&raced.paths, raced.stats.expanded), (&plain.paths, plain.stats.expanded));
    let err = solve(&inst, &opts(PlannerKind::ODRMStar, 1.0, avoid(), Some(0)), None).unwrap_err();
    assert!(matches!(&err, CoreError::InvalidArgument(m) if m.contains("race")), "{err}");
}

#[test]
fn limits_are_split_and_errors_and_timeouts_pass_through() {
    limits_errors_and_timeouts(false);
}

#[test]
fn a_parallel_race_splits_limits_and_passes_errors_and_timeouts() {
    limits_errors_and_timeouts(true);
}

fn limits_errors_and_timeouts(parallel: bool) {
    let opts =
        |planner, eps, policy, race| SolveOptions { race_parallel: parallel, ..opts(planner, eps, policy, race) };
    let inst = benchmark_instance(12);
    let free = PolicyOptions { base: BasePolicy::Avoid, mode: PolicyMode::Free, ..PolicyOptions::default() };
    // Both searches stop on their share of the expansion limit: the total stays within it.
    let limited = SolveOptions { expansion_limit: Some(700), ..opts(PlannerKind::MStar, 1.0, free.clone(), Some(3)) };
    let out = solve(&inst, &limited, Some(&mut PreferWait)).unwrap();
    if out.status != Status::Solved {
        assert_eq!(out.status, Status::ExpansionLimit);
        assert!(out.stats.expanded <= 700, "{}", out.stats.expanded);
    }
    // A policy that fails ends the race with its error, unless the plain search won first.
    let err = solve(&inst, &opts(PlannerKind::ODRMStar, 1.0, free.clone(), Some(1)), Some(&mut FailsLater(3)));
    assert!(matches!(&err, Err(CoreError::Policy(m)) if m == "model crashed"), "{:?}", err.map(|o| o.status));
    // Both time out: the race reports the timeout.
    let big = benchmark_instance(60);
    let short = SolveOptions {
        time_limit: Some(Duration::from_millis(200)),
        ..opts(PlannerKind::MStar, 1.0, free.clone(), Some(2))
    };
    let out = solve(&big, &short, Some(&mut PreferWait)).unwrap();
    assert_eq!((out.status, out.race_winner), (Status::Timeout, None));
    assert!(out.stats.runtime_s < 5.0, "{}", out.stats.runtime_s);
    // A policy that panics after the plain search has started (past the first turn): the
    // plain search stops, and the panic reaches the caller instead of a hang.
    let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        solve(&big, &opts(PlannerKind::ODRMStar, 1.1, free, Some(1)), Some(&mut PanicsLater(2 * SLICE as usize)))
    }));
    assert!(panicked.is_err());
    // A cancel reaches both searches: the race reports it, as a single search does.
    let cancel = Some(Arc::new(AtomicBool::new(true)));
    let cancelled = SolveOptions { cancel, ..opts(PlannerKind::ODRMStar, 1.1, avoid(), Some(1)) };
    let err = solve(&big, &cancelled, None);
    assert!(matches!(err, Err(CoreError::Cancelled)), "{:?}", err.map(|o| o.status));
}

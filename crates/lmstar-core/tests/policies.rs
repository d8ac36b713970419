//! Individual policies: `avoid`, external policies in tie-break and free mode, the gate, the
//! legality rules and the completeness fallback, checked against the independent joint-space
//! A* (tests/common) on random tiny instances and on a benchmark instance.

use std::sync::Arc;
use std::time::Duration;

use lmstar_core::mstar::{solve, PlannerKind, SolveOptions, SolveOutput, Status};
use lmstar_core::policy::{Answer, BasePolicy, IndividualPolicy, PolicyMode, PolicyOptions};
use lmstar_core::solution::validate;
use lmstar_core::{Cell, CoreError, Grid, Instance};

mod common;
use common::{benchmark_instance, random_cases, reference_optimum, Lcg};

fn opts(planner: PlannerKind, inflation: f64, policy: PolicyOptions) -> SolveOptions {
    SolveOptions { planner, inflation, time_limit: Some(Duration::from_secs(30)), policy, ..SolveOptions::default() }
}

fn base(base: BasePolicy) -> PolicyOptions {
    PolicyOptions { base, ..PolicyOptions::default() }
}

/// The native policies other than `phi_i`: `avoid` and `paths`.
fn natives() -> [(&'static str, PolicyOptions); 2] {
    [("avoid", base(BasePolicy::Avoid)), ("paths", base(BasePolicy::Paths))]
}

fn external(mode: PolicyMode, gate_radius: Option<u32>) -> PolicyOptions {
    PolicyOptions { base: BasePolicy::Avoid, mode, gate_radius, ..PolicyOptions::default() }
}

/// Always waits.
struct Wait;
impl IndividualPolicy for Wait {
    fn answer(&mut self, _: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        for (o, &j) in out.iter_mut().zip(ask) {
            *o = Answer::Cell(config[j as usize]);
        }
        Ok(())
    }
}

/// Always waits, with its own fallback slack.
struct WaitWithSlack(f64);
impl IndividualPolicy for WaitWithSlack {
    fn answer(&mut self, a: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        Wait.answer(a, config, ask, out)
    }
    fn fallback_slack(&self, _mode: PolicyMode) -> Option<f64> {
        Some(self.0)
    }
}

/// A legal random move (deterministic stream).
struct RandomMoves(Lcg, Arc<Grid>);
impl IndividualPolicy for RandomMoves {
    fn answer(&mut self, _: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        for (o, &j) in out.iter_mut().zip(ask) {
            let legal: Vec<u32> =
                self.1.moves(config[j as usize]).iter().copied().filter(|&c| c != lmstar_core::grid::NO_CELL).collect();
            *o = Answer::Cell(legal[self.0.below(legal.len() as u64) as usize]);
        }
        Ok(())
    }
}

/// Random scores for every action, very low now and then (deterministic stream).
struct RandomScores(Lcg);
impl IndividualPolicy for RandomScores {
    fn answer(&mut self, _: &[u32], _: &[Cell], _: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        for o in out.iter_mut() {
            let mut s = [0f32; 5];
            for x in s.iter_mut() {
                let r = self.0.below(1000);
                *x = if r < 20 { -1e30 } else { r as f32 };
            }
            *o = Answer::Scores(s);
        }
        Ok(())
    }
}

/// Scores that prefer waiting, then the last shortest-looking action: adversarial to `phi_i`.
struct PreferWait;
impl IndividualPolicy for PreferWait {
    fn answer(&mut self, _: &[u32], _: &[Cell], _: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        out.fill(Answer::Scores([10.0, 1.0, 2.0, 3.0, 4.0]));
        Ok(())
    }
}

fn check_optimal(inst: &Instance, want: Option<u64>, out: &SolveOutput, what: &str) {
    match want {
        Some(opt) => {
            assert_eq!(out.status, Status::Solved, "{what}");
            let report = validate(inst, &out.paths);
            assert!(report.is_valid(), "{what}: {:?}", report.violations);
            assert_eq!(out.costs.as_ref().unwrap().sum_of_loss, opt, "{what}");
        }
        None => assert_eq!(out.status, Status::Infeasible, "{what}"),
    }
}

#[test]
fn avoid_and_paths_are_optimal_at_eps_one_in_every_variant() {
    let cases = random_cases(320, 7);
    for (policy, rules) in natives() {
        let mut differs = 0;
        for (k, case) in cases.iter().enumerate() {
            let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
            let inst = case.instance();
            for planner in PlannerKind::ALL {
                let out = solve(&inst, &opts(planner, 1.0, rules.clone()), None).unwrap();
                check_optimal(&inst, want, &out, &format!("case {k} {planner:?} {policy}"));
                let phi = solve(&inst, &opts(planner, 1.0, base(BasePolicy::Optimal)), None).unwrap();
                differs += usize::from(phi.paths != out.paths || phi.stats.expanded != out.stats.expanded);
            }
        }
        // The stream must contain instances where the policy chooses differently from phi_i.
        assert!(differs > 50, "{policy} differed from phi_i in only {differs} runs");
    }
}

#[test]
fn avoid_and_paths_stay_within_the_inflation_bound() {
    for (k, case) in random_cases(200, 11).iter().enumerate() {
        let Some(opt) = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals) else { continue };
        let inst = case.instance();
        for (planner, (policy, rules)) in PlannerKind::ALL.into_iter().flat_map(|p| natives().map(|n| (p, n))) {
            for eps in [1.1, 1.5, 10.0] {
                let out = solve(&inst, &opts(planner, eps, rules.clone()), None).unwrap();
                let what = format!("case {k} {planner:?} {policy} eps {eps}");
                assert_eq!(out.status, Status::Solved, "{what}");
                assert!(validate(&inst, &out.paths).is_valid(), "{what}");
                let cost = out.costs.unwrap().sum_of_loss as f64;
                assert!(cost <= eps * opt as f64 + 1e-9, "{what}: {cost} > {eps} * {opt}");
            }
        }
    }
}

#[test]
fn tie_break_mode_keeps_the_guarantee_with_adversarial_policies() {
    for (k, case) in random_cases(160, 3).iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            for gate in [None, Some(2)] {
                let o = opts(planner, 1.0, external(PolicyMode::TieBreak, gate));
                let mut policies: Vec<Box<dyn IndividualPolicy>> = vec![
                    Box::new(Wait),
                    Box::new(PreferWait),
                    Box::new(RandomScores(Lcg(k as u64))),
                    Box::new(RandomMoves(Lcg(k as u64), Arc::new(inst.grid().clone()))),
                ];
                for (i, policy) in policies.iter_mut().enumerate() {
                    let out = solve(&inst, &o, Some(policy.as_mut())).unwrap();
                    check_optimal(&inst, want, &out, &format!("case {k} {planner:?} gate {gate:?} policy {i}"));
                    assert!(out.stats.policy_asked <= out.stats.policy_queries);
                }
            }
        }
    }
}

#[test]
fn bounded_mode_keeps_the_guarantee_with_adversarial_policies() {
    // Free moves (waits, detours, random moves), yet optimal at eps 1 and within eps above it,
    // in every variant: the deferred base-policy expansion is keyed min(f + slack, eps * (g + h)),
    // here with slack 0, 1, 3 and infinity (one per case; WaitWithSlack always brings its own
    // infinite one).
    let mut waited = 0;
    for (k, case) in random_cases(28, 13).iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        let slack = [0.0, 1.0, 3.0, f64::INFINITY][k % 4];
        for planner in PlannerKind::ALL {
            for eps in [1.0, 1.1, 1.5, 10.0] {
                let o =
                    opts(planner, eps, PolicyOptions { fallback_slack: slack, ..external(PolicyMode::Bounded, None) });
                let mut policies: Vec<Box<dyn IndividualPolicy>> = vec![
                    Box::new(Wait),
                    Box::new(WaitWithSlack(f64::INFINITY)),
                    Box::new(PreferWait),
                    Box::new(RandomScores(Lcg(k as u64))),
                    Box::new(RandomMoves(Lcg(k as u64), Arc::new(inst.grid().clone()))),
                ];
                for (i, policy) in policies.iter_mut().enumerate() {
                    let out = solve(&inst, &o, Some(policy.as_mut())).unwrap();
                    let what = format!("case {k} {planner:?} eps {eps} slack {slack} policy {i}");
                    if eps == 1.0 {
                        check_optimal(&inst, want, &out, &what);
                        continue;
                    }
                    let Some(opt) = want else {
                        assert_eq!(out.status, Status::Infeasible, "{what}");
                        continue;
                    };
                    assert_eq!(out.status, Status::Solved, "{what}");
                    assert!(validate(&inst, &out.paths).is_valid(), "{what}");
                    let cost = out.costs.as_ref().unwrap().sum_of_loss;
                    assert!(cost as f64 <= eps * opt as f64 + 1e-9, "{what}: {cost} > {eps} * {opt}");
                    waited += usize::from(cost > opt);
                }
            }
        }
    }
    // The stream must hold runs where the policy's moves cost something, within the bound.
    assert!(waited > 20, "only {waited} bounded runs returned a solution above the optimum");
}

#[test]
fn poor_policies_in_free_mode_still_solve_what_mstar_solves() {
    for (k, case) in random_cases(150, 5).iter().enumerate() {
        let want = reference_optimum(case.h, case.w, &case.free, &case.starts, &case.goals);
        let inst = case.instance();
        for planner in PlannerKind::ALL {
            for b in [BasePolicy::Optimal, BasePolicy::Avoid, BasePolicy::Paths] {
                let o = opts(planner, 1.0, PolicyOptions { base: b, ..PolicyOptions::default() });
                let grid = Arc::new(inst.grid().clone());
                let mut policies: Vec<Box<dyn IndividualPolicy>> = vec![
                    Box::new(Wait),
                    Box::new(WaitWithSlack(0.0)),
                    Box::new(WaitWithSlack(1.5)),
                    Box::new(WaitWithSlack(f64::INFINITY)),
                    Box::new(RandomMoves(Lcg(k as u64), grid)),
                    Box::new(RandomScores(Lcg(k as u64))),
                ];
                for (i, policy) in policies.iter_mut().enumerate() {
                    let out = solve(&inst, &o, Some(policy.as_mut())).unwrap();
                    let what = format!("case {k} {planner:?} {b:?} policy {i}");
                    match want {
                        Some(_) => {
                            assert_eq!(out.status, Status::Solved, "{what}");
                            assert!(validate(&inst, &out.paths).is_valid(), "{what}");
                        }
                        None => assert_eq!(out.status, Status::Infeasible, "{what}"),
                    }
                }
            }
        }
    }
}

/// The optimal policy given as an external policy.
struct Phi(Vec<lmstar_core::dist::DistTable>);
impl IndividualPolicy for Phi {
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        for (o, &j) in out.iter_mut().zip(ask) {
            *o = Answer::Cell(self.0[agents[j as usize] as usize].phi(config[j as usize]));
        }
        Ok(())
    }
}

#[test]
fn an_external_optimal_policy_reproduces_the_builtin_one() {
    let inst = benchmark_instance(20);
    for planner in PlannerKind::ALL {
        let builtin = solve(&inst, &opts(planner, 1.1, base(BasePolicy::Optimal)), None).unwrap();
        let mut phi = Phi(inst.dist_tables());
        let ext = solve(&inst, &opts(planner, 1.1, base(BasePolicy::Optimal)), Some(&mut phi)).unwrap();
        assert_eq!(builtin.status, ext.status, "{planner:?}");
        assert_eq!(builtin.paths, ext.paths);
        assert_eq!((builtin.stats.expanded, builtin.stats.generated), (ext.stats.expanded, ext.stats.generated));
        // Without a gate every query goes to the external policy.
        assert!(ext.stats.policy_queries > 0 && ext.stats.policy_asked == ext.stats.policy_queries);
        assert_eq!((builtin.stats.policy_queries, builtin.stats.policy_time_s), (0, 0.0));
    }
}

#[test]
fn the_gate_asks_only_about_agents_near_another() {
    let inst = benchmark_instance(20);
    let mut phi = Phi(inst.dist_tables());
    let o = opts(PlannerKind::ODRMStar, 1.1, PolicyOptions { gate_radius: Some(2), ..PolicyOptions::default() });
    let gated = solve(&inst, &o, Some(&mut phi)).unwrap();
    let builtin = solve(&inst, &opts(PlannerKind::ODRMStar, 1.1, PolicyOptions::default()), None).unwrap();
    // phi_i answering the gated queries is phi_i everywhere: the same search.
    assert_eq!((gated.paths.clone(), gated.stats.expanded), (builtin.paths, builtin.stats.expanded));
    assert!(
        gated.stats.policy_asked > 0 && gated.stats.policy_asked < gated.stats.policy_queries / 2,
        "{:?}",
        gated.stats
    );
    // A single agent is never near another: never asked.
    let one = inst.first_agents(1).unwrap();
    let mut phi = Phi(one.dist_tables());
    let alone = solve(&one, &o, Some(&mut phi)).unwrap();
    assert_eq!((alone.stats.policy_asked, alone.status), (0, Status::Solved));
}

#[test]
fn avoid_and_paths_are_phi_for_an_agent_alone_and_deterministic() {
    let inst = benchmark_instance(20);
    for (policy, rules) in natives() {
        for planner in PlannerKind::ALL {
            let o = opts(planner, 1.1, rules.clone());
            let a = solve(&inst, &o, None).unwrap();
            let b = solve(&inst, &o, None).unwrap();
            assert_eq!(a.status, Status::Solved, "{planner:?} {policy}");
            assert_eq!(a.paths, b.paths, "{planner:?} {policy}");
            assert_eq!(
                (a.stats.expanded, a.stats.generated, a.stats.conflicts),
                (b.stats.expanded, b.stats.generated, b.stats.conflicts)
            );
            assert!(validate(&inst, &a.paths).is_valid());
        }
        let one = inst.first_agents(1).unwrap();
        let a = solve(&one, &opts(PlannerKind::MStar, 1.0, rules), None).unwrap();
        let b = solve(&one, &opts(PlannerKind::MStar, 1.0, base(BasePolicy::Optimal)), None).unwrap();
        assert_eq!(a.paths, b.paths, "{policy}");
    }
}

/// Fails after a number of calls, or answers with an illegal move.
struct Faulty {
    calls: usize,
    fail_after: usize,
    illegal: bool,
}
impl IndividualPolicy for Faulty {
    fn answer(&mut self, _: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        self.calls += 1;
        if self.calls > self.fail_after {
            return Err(CoreError::Policy("model crashed".into()));
        }
        for (o, &j) in out.iter_mut().zip(ask) {
            *o = Answer::Cell(if self.illegal { config[j as usize] + 2 } else { config[j as usize] });
        }
        Ok(())
    }
}

#[test]
fn policy_errors_and_illegal_moves_stop_the_search() {
    let inst = benchmark_instance(10);
    let mut p = Faulty { calls: 0, fail_after: 0, illegal: false };
    let err = solve(&inst, &opts(PlannerKind::ODRMStar, 1.0, PolicyOptions::default()), Some(&mut p)).unwrap_err();
    assert!(matches!(&err, CoreError::Policy(m) if m == "model crashed"), "{err}");
    for mode in [PolicyMode::Free, PolicyMode::TieBreak] {
        let mut p = Faulty { calls: 0, fail_after: usize::MAX, illegal: true };
        let o = opts(PlannerKind::MStar, 1.0, PolicyOptions { mode, ..PolicyOptions::default() });
        let err = solve(&inst, &o, Some(&mut p)).unwrap_err();
        assert!(matches!(&err, CoreError::Policy(m) if m.contains("not a legal move")), "{err}");
    }
}

#[test]
fn bad_policy_options_are_errors() {
    let inst = benchmark_instance(5);
    for bad in [
        PolicyOptions { fallback_slack: -1.0, ..PolicyOptions::default() },
        PolicyOptions { fallback_slack: f64::NAN, ..PolicyOptions::default() },
        PolicyOptions { gate_radius: Some(0), ..PolicyOptions::default() },
        PolicyOptions { gate_radius: Some(1000), ..PolicyOptions::default() },
    ] {
        let err = solve(&inst, &opts(PlannerKind::MStar, 1.0, bad.clone()), None).unwrap_err();
        assert!(matches!(err, CoreError::InvalidArgument(_)), "{bad:?}: {err}");
    }
    let mut p = WaitWithSlack(-2.0);
    assert!(matches!(
        solve(&inst, &opts(PlannerKind::MStar, 1.0, PolicyOptions::default()), Some(&mut p)),
        Err(CoreError::InvalidArgument(_))
    ));
    assert!(BasePolicy::from_name("greedy").is_err() && PolicyMode::from_name("loose").is_err());
    assert_eq!(
        (BasePolicy::from_name("avoid").unwrap(), PolicyMode::from_name("tie-break").unwrap()),
        (BasePolicy::Avoid, PolicyMode::TieBreak)
    );
}

/// Answers every query with the same fixed answer.
struct Fixed(Answer);
impl IndividualPolicy for Fixed {
    fn answer(&mut self, _: &[u32], _: &[Cell], _: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        out.fill(self.0);
        Ok(())
    }
}

#[test]
fn non_finite_scores_and_bad_actions_are_errors_naming_the_agent() {
    let inst = benchmark_instance(10);
    for (answer, want) in [
        (Answer::Scores([0.0, f32::NAN, 1.0, 2.0, 3.0]), "the score NaN for action 1"),
        (Answer::Scores([0.0, 1.0, f32::INFINITY, 2.0, 3.0]), "the score inf for action 2"),
        (Answer::Scores([f32::NEG_INFINITY, 1.0, 2.0, 3.0, 0.0]), "the score -inf for action 0"),
        (Answer::Action(5), "action 5; actions are 0..4"),
    ] {
        for mode in [PolicyMode::Free, PolicyMode::TieBreak] {
            let o = opts(PlannerKind::ODRMStar, 1.1, PolicyOptions { mode, ..PolicyOptions::default() });
            let err = solve(&inst, &o, Some(&mut Fixed(answer))).unwrap_err();
            match &err {
                CoreError::Policy(m) => {
                    assert!(m.contains(want) && m.contains("agent "), "{answer:?} {mode:?}: {m}")
                }
                other => panic!("{answer:?} {mode:?}: {other}"),
            }
        }
    }
}

#[test]
fn replaced_answers_are_counted_as_overrides() {
    let inst = benchmark_instance(10);
    let run = |mode: PolicyMode, answer: Answer| {
        let o = opts(PlannerKind::ODRMStar, 1.1, PolicyOptions { mode, ..PolicyOptions::default() });
        let out = solve(&inst, &o, Some(&mut Fixed(answer))).unwrap();
        assert_eq!(out.status, Status::Solved, "{mode:?} {answer:?}");
        assert!(validate(&inst, &out.paths).is_valid(), "{mode:?} {answer:?}");
        (out.stats.policy_asked, out.stats.policy_overrides)
    };
    // Waiting is legal: never replaced in free mode, always in tie-break mode (an agent with a
    // choice is never on its goal, so waiting leaves every shortest path).
    let (asked, overrides) = run(PolicyMode::Free, Answer::Action(0));
    assert!(asked > 0 && overrides == 0, "free wait: {asked} asked, {overrides} overrides");
    let (asked, overrides) = run(PolicyMode::TieBreak, Answer::Action(0));
    assert!(asked > 0 && overrides == asked, "tie-break wait: {asked} asked, {overrides} overrides");
    // Scores that prefer waiting: the top action is replaced in tie-break mode only.
    let prefer_wait = Answer::Scores([10.0, 1.0, 2.0, 3.0, 4.0]);
    assert_eq!(run(PolicyMode::Free, prefer_wait).1, 0);
    let (asked, overrides) = run(PolicyMode::TieBreak, prefer_wait);
    assert_eq!(overrides, asked);
    // Always "up": replaced wherever up is blocked or off the map (free mode), or not shortest.
    let (asked, overrides) = run(PolicyMode::Free, Answer::Action(1));
    assert!(overrides > 0 && overrides < asked, "free up: {asked} asked, {overrides} overrides");
    // No external policy, no overrides.
    let out = solve(&inst, &opts(PlannerKind::ODRMStar, 1.1, PolicyOptions::default()), None).unwrap();
    assert_eq!(out.stats.policy_overrides, 0);
}

/// Scores: 2 for `phi`'s move, 1 for waiting, 0 for the rest.
struct PhiThenWait(Vec<lmstar_core::dist::DistTable>, Arc<Grid>);
impl IndividualPolicy for PhiThenWait {
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> lmstar_core::Result<()> {
        for (o, &j) in out.iter_mut().zip(ask) {
            let from = config[j as usize];
            let phi = self.0[agents[j as usize] as usize].phi(from);
            let mut scores = [0.0, 0.0, 0.0, 0.0, 0.0];
            scores[0] = 1.0;
            if let Some(a) = self.1.action_between(from, phi) {
                scores[a as usize] = 2.0;
            }
            *o = Answer::Scores(scores);
        }
        Ok(())
    }
}

#[test]
fn the_shield_keeps_scored_answers_from_meeting() {
    // Two agents cross the centre of a 3 x 3 room: both `phi` moves enter it at once.
    let grid = Arc::new(Grid::from_ascii(&["...", "...", "..."]).unwrap());
    let inst = Instance::new(grid.clone(), &[(1, 0), (0, 1)], &[(1, 2), (2, 1)]).unwrap();
    let run = |policy: Option<&mut dyn IndividualPolicy>| {
        let o = PolicyOptions { base: BasePolicy::Optimal, mode: PolicyMode::Free, ..PolicyOptions::default() };
        let out = solve(&inst, &opts(PlannerKind::MStar, 1.1, o), policy).unwrap();
        assert_eq!(out.status, Status::Solved);
        assert!(validate(&inst, &out.paths).is_valid());
        out
    };
    // `phi` alone: the agents meet in the centre and are coupled.
    let alone = run(None);
    assert_eq!((alone.stats.max_collision_set, alone.stats.conflicts), (2, 1));
    // The same moves as scores: the shield gives the second agent its next choice, a wait, so
    // the agents never meet (one override: that wait).
    let mut p = PhiThenWait(inst.dist_tables(), grid);
    let shielded = run(Some(&mut p));
    assert_eq!((shielded.stats.max_collision_set, shielded.stats.conflicts), (0, 0));
    assert_eq!(shielded.stats.policy_overrides, 1);
    // Agent 0 crosses first (cells are row * 3 + col); agent 1 waits once, then follows.
    assert_eq!(shielded.paths, vec![vec![3, 4, 5, 5], vec![1, 1, 4, 7]]);
    assert_eq!(shielded.costs.unwrap().sum_of_loss, 5);
}

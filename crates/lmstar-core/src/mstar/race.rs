//! The race: a search with a policy (`avoid`, the learned model, a callable) run against the
//! plain planner (`phi_i`, no external policy), deterministically interleaved.
//!
//! A policy changes which of the many equally short paths the uncoupled agents take, and so
//! which collision sets form. That is a win on most instances and, on a few near the frontier,
//! a loss of orders of magnitude: the search's cost is heavy-tailed in its tie choices
//! (docs/results.md, "The race"). The race bounds the loss. The two searches take turns:
//! `k * S` expansions of the policy search, then `S` of the plain one (`S`:
//! [`SolveOptions::race_slice`]), and so on, each on its own thread but never both at once (a
//! baton passes between them), so the run uses one core and the turns fall on expansion
//! counts, not on time: the same input gives the same winner every time. The first search to
//! end with an answer (a solution, or proven infeasibility) wins, and the other stops. A search
//! that stops on a limit leaves the other to run alone. The plain search's thread starts only
//! when the policy search ends its first turn, so a race that the policy search wins in that
//! turn costs nothing over the search alone.
//!
//! With [`SolveOptions::race_parallel`] the two searches run at once, on two cores. The turns
//! still decide: the winner is the search that ends with an answer in the earlier turn of the
//! serial order, so it, its solution and the work counted are the serial race's, whatever the
//! threads' timing (short of a time limit). The policy search waits, at the end of each turn,
//! until the plain one has ended as many turns, so it never runs past the point where the
//! serial race would stop it; the plain search may run ahead, and its work past that point is
//! not counted. The wall time is then about the slower search's time to the winning turn,
//! where the serial race takes the sum of both.
//!
//! So a raced run expands at most `(k + 1) / k` times what the policy search alone needs, and at
//! most `k + 1` times what the plain planner alone needs. Both searches keep M*'s cost bound in
//! the modes that keep it (`avoid`, tie-break), so the winner's solution does too.

use std::sync::{Condvar, Mutex};

use super::search::{self, RawOutput, Work};
use super::{SolveOptions, Status};
use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::instance::Instance;
use crate::policy::{IndividualPolicy, PolicyOptions};

/// The default plain search's turn, in expansions ([`SolveOptions::race_slice`]); the policy
/// search's turn is `k` times as long. Short turns cost time: the two searches' graphs take
/// turns in the processor's caches (on `room-32-32-4-random-2`, N = 25, a raced run at k = 1
/// took 9.2 s with turns of 256 and 7.5 s with 8192; docs/results.md, "The race").
pub const RACE_SLICE: u64 = 8192;

/// Which search of a race returned the result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RaceWinner {
    /// The search with the policy.
    Policy,
    /// The plain planner (`phi_i`, no external policy).
    Base,
}

impl RaceWinner {
    /// `policy` or `base`.
    pub fn as_str(self) -> &'static str {
        match self {
            RaceWinner::Policy => "policy",
            RaceWinner::Base => "base",
        }
    }
}

/// Side 0 is the policy search, side 1 the plain one. The turns are numbered in the order the
/// serial race runs them: the policy side's turn `t` is turn `2t` of the race, the plain
/// side's turn `t` is turn `2t + 1`.
#[derive(Default)]
struct State {
    /// Whose turn it is (the serial race only).
    turn: usize,
    finished: [bool; 2],
    /// The turns each side has ended.
    passed: [u64; 2],
    /// The race turn in which a side ended with an answer.
    answered: [Option<u64>; 2],
}

impl State {
    /// The race turn that `side` is in (or would start next).
    fn index(&self, side: usize) -> u64 {
        2 * self.passed[side] + side as u64
    }

    /// Whether the other side ended with an answer in an earlier race turn than `side`'s: then
    /// `side` has lost and stops.
    fn beaten(&self, side: usize) -> bool {
        self.answered[1 - side].is_some_and(|at| at < self.index(side))
    }

    /// The side that answered in the earliest race turn.
    fn winner(&self) -> Option<usize> {
        match self.answered {
            [Some(p), Some(b)] => Some(usize::from(b < p)),
            [Some(_), None] => Some(0),
            [None, Some(_)] => Some(1),
            [None, None] => None,
        }
    }
}

/// Hands the turns between the two searches of a race.
///
/// Serial (the default), the searches never run at once: one waits while the other runs its
/// turn. Parallel ([`SolveOptions::race_parallel`]), they run at once, and the winner is still
/// the side that answers in the earliest race turn, so it is the serial race's winner. The
/// policy side starts its turn `t` only when the plain side has ended its turn `t - 1`, so it
/// never runs past the point where the serial race would stop it; the plain side runs ahead
/// freely, and what it does past that point is not counted ([`RawOutput::turns`]).
#[derive(Default)]
pub(super) struct Baton {
    state: Mutex<State>,
    wake: Condvar,
    parallel: bool,
}

/// What a search of a race holds: the baton, its side and the length of its turn.
pub(super) struct Turn<'a> {
    pub baton: &'a Baton,
    pub side: usize,
    pub slice: u64,
    /// Starts the other side's thread if it has not started (the policy side only): a policy
    /// search that ends within its first turn runs no second thread.
    pub start_other: Option<&'a dyn Fn()>,
}

impl Turn<'_> {
    /// Ends this turn ([`Baton::pass`]), starting the other side first if need be.
    pub fn pass(&self) -> bool {
        if let Some(start) = self.start_other {
            start();
        }
        self.baton.pass(self.side)
    }
}

impl Baton {
    fn new(parallel: bool) -> Self {
        Baton { parallel, ..Baton::default() }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Whether `side` may start the turn it is at: serial, when the turn is its own; parallel,
    /// the plain side always, the policy side once the plain side has ended as many turns as
    /// it has. Either way, once the other side has ended.
    fn may_run(&self, st: &State, side: usize) -> bool {
        st.finished[1 - side] || if self.parallel { side == 1 || st.passed[1] >= st.passed[0] } else { st.turn == side }
    }

    /// Waits until `side` may run its turn; `false` if the other side has won (`side` should
    /// stop).
    fn wait(&self, side: usize, mut st: std::sync::MutexGuard<'_, State>) -> bool {
        while !self.may_run(&st, side) {
            st = self.wake.wait(st).unwrap_or_else(|e| e.into_inner());
        }
        !st.beaten(side)
    }

    /// Waits for `side`'s first turn; `false` if the other side won before it.
    pub fn start(&self, side: usize) -> bool {
        let st = self.lock();
        self.wait(side, st)
    }

    /// Ends `side`'s turn and waits until it may run the next (serial: passes the turn to the
    /// other side, unless that one has ended, and waits for it to come back); `false` if the
    /// other side has won meanwhile.
    pub fn pass(&self, side: usize) -> bool {
        let mut st = self.lock();
        st.passed[side] += 1;
        if !self.parallel && !st.finished[1 - side] {
            st.turn = 1 - side;
        }
        self.wake.notify_all();
        self.wait(side, st)
    }

    /// `side` has ended, with an answer (`answered`) or on a limit.
    fn finish(&self, side: usize, answered: bool) {
        let mut st = self.lock();
        st.finished[side] = true;
        if answered {
            st.answered[side] = Some(st.index(side));
        }
        st.turn = 1 - side;
        self.wake.notify_all();
    }
}

/// Ends `side`'s part if its search panics, so that the other side stops instead of waiting
/// for a turn that never comes (the panic then reaches the caller through the join).
struct PanicGuard<'a>(&'a Baton, usize);

impl Drop for PanicGuard<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.finish(self.1, true);
        }
    }
}

/// Whether a search's end is an answer that ends the race: a solution, proven infeasibility,
/// or an error (which the race returns); not a limit, a cancel or the loss of the race.
fn answers(out: &Result<RawOutput>) -> bool {
    match out {
        Ok(raw) => !raw.lost && matches!(raw.status, Status::Solved | Status::Infeasible),
        Err(CoreError::Cancelled) => false,
        Err(_) => true,
    }
}

/// A search's work at its end.
fn final_work(o: &RawOutput) -> Work {
    Work { expanded: o.stats.expanded, generated: o.stats.generated, memory_bytes: o.stats.memory_bytes }
}

/// The work of `side`'s search in the race turns before turn `at` (the winner's): all of it if
/// it ended in one of them, else its work by the end of its last turn before `at`, where the
/// serial race stops it (a parallel plain side may have run on).
fn work_before(o: &RawOutput, side: usize, at: u64) -> Work {
    // The number of the side's turns t with 2t + side < at.
    let turns = (at + 1).saturating_sub(side as u64) / 2;
    match turns {
        _ if (o.turns.len() as u64) < turns => final_work(o),
        0 => Work::default(),
        t => o.turns[t as usize - 1],
    }
}

/// `limit` split between the two sides in the ratio `k : 1` (the plain side's share rounded up,
/// each side at least 1).
fn split(limit: Option<u64>, k: u32) -> (Option<u64>, Option<u64>) {
    match limit {
        None => (None, None),
        Some(l) => {
            let base = l.div_ceil(u64::from(k) + 1).max(1);
            (Some(l.saturating_sub(base).max(1)), Some(base))
        }
    }
}

/// Runs the race (`k`: the policy search's share, see the module documentation), in turns of
/// `opts.race_slice` expansions. The node,
/// expansion and memory limits are split between the two searches in the ratio `k : 1`; the
/// time limit and the cancel flag are shared.
pub(crate) fn run(
    instance: &Instance,
    tables: &[DistTable],
    opts: &SolveOptions,
    external: Option<&mut dyn IndividualPolicy>,
    k: u32,
) -> Result<(RawOutput, Option<RaceWinner>)> {
    let t0 = std::time::Instant::now();
    let (node_p, node_b) = split(opts.node_limit, k);
    let (exp_p, exp_b) = split(opts.expansion_limit, k);
    let (mem_p, mem_b) = split(opts.memory_limit, k);
    let policy_opts =
        SolveOptions { node_limit: node_p, expansion_limit: exp_p, memory_limit: mem_p, race: None, ..opts.clone() };
    let base_opts = SolveOptions {
        node_limit: node_b,
        expansion_limit: exp_b,
        memory_limit: mem_b,
        race: None,
        policy: PolicyOptions::default(),
        ..opts.clone()
    };
    let baton = Baton::new(opts.race_parallel);
    // The plain side: waits for its first turn, which a quick policy search may never give.
    let run_base = || {
        let _guard = PanicGuard(&baton, 1);
        let out = if baton.start(1) {
            let turn = Turn { baton: &baton, side: 1, slice: opts.race_slice, start_other: None };
            search::run_turns(instance, tables, &base_opts, None, Some(turn), t0)
        } else {
            Err(CoreError::Cancelled)
        };
        baton.finish(1, answers(&out));
        out
    };
    let (policy_out, base_out) = std::thread::scope(|scope| {
        // Its thread starts at the policy side's first pass of the baton.
        let base = Mutex::new(None);
        let start_base = || {
            let mut handle = base.lock().unwrap_or_else(|e| e.into_inner());
            if handle.is_none() {
                *handle = Some(scope.spawn(run_base));
            }
        };
        let slice = opts.race_slice.saturating_mul(u64::from(k));
        let turn = Turn { baton: &baton, side: 0, slice, start_other: Some(&start_base) };
        let guard = PanicGuard(&baton, 0);
        let out = search::run_turns(instance, tables, &policy_opts, external, Some(turn), t0);
        drop(guard);
        baton.finish(0, answers(&out));
        let handle = base.into_inner().unwrap_or_else(|e| e.into_inner());
        let base_out = match handle {
            Some(h) => h.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            // Never started: a policy search that ended on a limit leaves the plain one to run
            // alone (here, with no thread); one that answered leaves it nothing to do.
            None => run_base(),
        };
        (out, base_out)
    });
    let (won, won_at) = {
        let st = baton.lock();
        let won = st.winner();
        (won, won.and_then(|w| st.answered[w]))
    };
    let (winner, mut out, other) = match won {
        Some(1) => (Some(RaceWinner::Base), base_out?, policy_out),
        Some(_) => (Some(RaceWinner::Policy), policy_out?, base_out),
        // No answer. A user's cancel reaches both searches, and a side that stopped on a limit
        // before the other was cancelled does not hide it: the race reports the cancel, like a
        // single search. An answer found before the cancel was seen is kept, as there.
        None if base_out.as_ref().is_err_and(|e| matches!(e, CoreError::Cancelled)) => {
            return Err(CoreError::Cancelled)
        }
        // Both stopped on limits: the policy search's stop is reported, with no winner.
        None => (None, policy_out?, base_out),
    };
    // The work of both searches counts, the loser's up to where the serial race stops it; the
    // graph statistics are the winner's.
    if let Ok(o) = &other {
        let loser = match winner {
            Some(RaceWinner::Base) => 0,
            _ => 1,
        };
        let work = won_at.map_or_else(|| final_work(o), |at| work_before(o, loser, at));
        let s = &mut out.stats;
        s.expanded += work.expanded;
        s.generated += work.generated;
        s.memory_bytes += work.memory_bytes;
        if winner == Some(RaceWinner::Base) {
            s.policy_time_s = o.stats.policy_time_s;
            s.policy_queries = o.stats.policy_queries;
            s.policy_asked = o.stats.policy_asked;
            s.policy_overrides = o.stats.policy_overrides;
        }
    }
    out.stats.runtime_s = t0.elapsed().as_secs_f64();
    Ok((out, winner))
}

#[cfg(test)]
mod tests {
    use super::{split, work_before, RawOutput, Work};
    use crate::mstar::{Stats, Status};

    fn work(e: u64) -> Work {
        Work { expanded: e, generated: 2 * e, memory_bytes: 3 * e }
    }

    /// A search that ended `turns.len()` turns in, with `end` expansions.
    fn output(turns: &[u64], end: u64) -> RawOutput {
        let stats = Stats { expanded: end, generated: 2 * end, memory_bytes: 3 * end, ..Stats::default() };
        let turns = turns.iter().map(|&e| work(e)).collect();
        RawOutput {
            status: Status::Timeout,
            joint_path: None,
            search_cost: None,
            coupled: vec![],
            stats,
            lost: true,
            turns,
        }
    }

    #[test]
    fn a_loser_counts_its_turns_before_the_winning_one() {
        // The plain side (1) ran 4 turns of 10 and 5 more expansions; its turn t is race turn
        // 2t + 1. The policy side won in race turn 4 (its third): the plain side's first two
        // turns (race turns 1 and 3) count, not what it ran on.
        let plain = output(&[10, 20, 30, 40], 45);
        assert_eq!(work_before(&plain, 1, 4), work(20));
        assert_eq!(work_before(&plain, 1, 0), Work::default());
        // Won after its end: all of its work counts.
        assert_eq!(work_before(&plain, 1, 12), work(45));
        // The policy side (0) ended its turns 0 and 1 (race turns 0 and 2) and lost to the plain
        // side in race turn 3: both count, and it did not run on.
        let policy = output(&[8, 16], 16);
        assert_eq!(work_before(&policy, 0, 3), work(16));
        assert_eq!(work_before(&policy, 0, 1), work(8));
    }

    #[test]
    fn limits_split_in_the_ratio_of_the_turns() {
        assert_eq!(split(None, 4), (None, None));
        assert_eq!(split(Some(100), 4), (Some(80), Some(20)));
        assert_eq!(split(Some(101), 4), (Some(80), Some(21)));
        assert_eq!(split(Some(1), 4), (Some(1), Some(1)));
        assert_eq!(split(Some(u64::MAX), 1).1, Some(u64::MAX / 2 + 1));
    }
}

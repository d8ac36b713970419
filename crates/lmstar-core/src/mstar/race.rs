//! The race: a search with a policy (`avoid`, the learned model, a callable) run against the
//! plain planner (`phi_i`, no external policy), deterministically interleaved.
//!
//! A policy changes which of the many equally short paths the uncoupled agents take, and so
//! which collision sets form. That is a win on most instances and, on a few near the frontier,
//! a loss of orders of magnitude: the search's cost is heavy-tailed in its tie choices
//! (docs/results.md, "The race"). The race bounds the loss. The two searches take turns:
//! `k * S` expansions of the policy search, then `S` of the plain one (`S`:
//! [`SolveOptions::race_slice`]), and so on, each on its own thread but never both at once (a baton passes between them), so the run
//! uses one core and the turns fall on expansion counts, not on time: the same input gives the
//! same winner every time. The first search to end with an answer (a solution, or proven
//! infeasibility) wins, and the other stops. A search that stops on a limit leaves the other to
//! run alone. The plain search's thread starts only when the policy search ends its first turn,
//! so a race that the policy search wins in that turn costs nothing over the search alone.
//!
//! So a raced run expands at most `(k + 1) / k` times what the policy search alone needs, and at
//! most `k + 1` times what the plain planner alone needs. Both searches keep M*'s cost bound in
//! the modes that keep it (`avoid`, tie-break), so the winner's solution does too.

use std::sync::{Condvar, Mutex};

use super::search::{self, RawOutput};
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

/// Side 0 is the policy search, side 1 the plain one.
#[derive(Default)]
struct State {
    turn: usize,
    finished: [bool; 2],
    /// The side that ended with an answer first.
    won: Option<usize>,
}

/// Hands the turn between the two searches of a race.
#[derive(Default)]
pub(super) struct Baton {
    state: Mutex<State>,
    wake: Condvar,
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
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Waits until it is `side`'s turn or the other side has ended; `false` if the other side
    /// has won (`side` should stop).
    fn wait(&self, side: usize, mut st: std::sync::MutexGuard<'_, State>) -> bool {
        while st.turn != side && !st.finished[1 - side] {
            st = self.wake.wait(st).unwrap_or_else(|e| e.into_inner());
        }
        st.won.is_none_or(|w| w == side)
    }

    /// Waits for `side`'s first turn; `false` if the other side won before it.
    pub fn start(&self, side: usize) -> bool {
        let st = self.lock();
        self.wait(side, st)
    }

    /// Ends `side`'s turn: passes it to the other side (unless that one has ended) and waits
    /// for it to come back; `false` if the other side won meanwhile.
    pub fn pass(&self, side: usize) -> bool {
        let mut st = self.lock();
        if st.finished[1 - side] {
            return st.won.is_none_or(|w| w == side);
        }
        st.turn = 1 - side;
        self.wake.notify_all();
        self.wait(side, st)
    }

    /// `side` has ended, with an answer (`answered`) or on a limit.
    fn finish(&self, side: usize, answered: bool) {
        let mut st = self.lock();
        st.finished[side] = true;
        if answered && st.won.is_none() {
            st.won = Some(side);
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
    let baton = Baton::default();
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
    let won = baton.lock().won;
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
    // The work of both searches counts; the graph statistics are the winner's.
    if let Ok(o) = &other {
        let s = &mut out.stats;
        s.expanded += o.stats.expanded;
        s.generated += o.stats.generated;
        s.memory_bytes += o.stats.memory_bytes;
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
    use super::split;

    #[test]
    fn limits_split_in_the_ratio_of_the_turns() {
        assert_eq!(split(None, 4), (None, None));
        assert_eq!(split(Some(100), 4), (Some(80), Some(20)));
        assert_eq!(split(Some(101), 4), (Some(80), Some(21)));
        assert_eq!(split(Some(1), 4), (Some(1), Some(1)));
        assert_eq!(split(Some(u64::MAX), 1).1, Some(u64::MAX / 2 + 1));
    }
}

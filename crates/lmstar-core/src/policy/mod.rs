//! Individual policies: how the agents outside a collision set move.
//!
//! M* moves every agent that is not coupled along an *individual policy*. This module holds the
//! one set of rules every policy follows, whichever chooses the moves:
//!
//! - a **base policy** ([`BasePolicy`]) answers every query natively, with no call out:
//!   `optimal` is `phi_i` (the first shortest move in action order), `avoid` ([`avoid`]) picks,
//!   among the shortest moves only, one whose target is not taken by another agent and whose
//!   next few steps meet the fewest of the other agents' projected paths, `paths` ([`paths`])
//!   follows each agent's shortest path chosen before the search to meet the others' least;
//! - an optional **external policy** ([`IndividualPolicy`]: a learned model, a Python callable)
//!   is asked about some of the agents: those the **gate** lets through
//!   ([`PolicyOptions::gate_radius`]: another agent within that many steps) and, in
//!   [`PolicyMode::TieBreak`], only agents with more than one shortest move. Its answers are
//!   checked for legality here, and in tie-break mode they may only re-rank shortest moves;
//! - the **collision shield** ([`PolicyMode::Free`] and [`PolicyMode::Bounded`]): where scored
//!   answers of two uncoupled agents meet (the same target, or a swap), the later agent takes
//!   its next-best scored move that meets none; in M* and ODM* it also keeps out of a coupled
//!   agent's reach where it can (`Policy::shield`);
//! - the **completeness fallback**: a node where some uncoupled agent leaves every shortest path
//!   (possible only in free and bounded mode) is also expanded with the base policy once its
//!   `f + fallback_slack` is the best open `f` ([`PolicyOptions::fallback_slack`], default
//!   [`DEFAULT_FALLBACK_SLACK`]), so the search stays complete whatever the external policy does;
//!   in [`PolicyMode::Bounded`] once `min(f + fallback_slack, eps * (g + h))` is, which keeps the
//!   cost bound.
//!
//! Base policies and tie-break mode choose only shortest moves, so M*'s guarantees stay: cost
//! within `eps` of the optimum, optimal at `eps = 1`. Bounded mode keeps them too: an open node
//! on an optimal route, or its deferred expansion, always has a key of at most `eps` times the
//! optimum, so the goal popped first costs no more.

pub mod avoid;
mod engine;
#[cfg(feature = "onnx")]
pub mod learned;
pub mod paths;

use crate::dist::{DistTable, UNREACHABLE};
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid, NO_CELL};

pub(crate) use engine::{check_answer, Policy};

/// The default [`PolicyOptions::fallback_slack`], for an external policy that does not state its
/// own ([`IndividualPolicy::fallback_slack`]; the learned policy does: `learned`'s
/// `LEARNED_FALLBACK_SLACK` in free mode, `LEARNED_BOUNDED_FALLBACK_SLACK` in bounded mode).
pub const DEFAULT_FALLBACK_SLACK: f64 = 1.0;

/// The largest accepted [`PolicyOptions::gate_radius`].
pub const MAX_GATE_RADIUS: u32 = 64;

/// The default look-ahead of the `avoid` base policy, in steps ([`PolicyOptions::avoid_horizon`]).
pub const DEFAULT_AVOID_HORIZON: u32 = avoid::HORIZON as u32;

/// The largest `avoid` look-ahead accepted.
pub const MAX_AVOID_HORIZON: u32 = 32;

/// The native policy that answers every query the external policy is not asked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BasePolicy {
    /// `phi_i`: the first shortest move in action order (up, down, left, right).
    Optimal,
    /// A shortest move whose target is neither occupied nor claimed by another agent where one
    /// exists ([`avoid`]).
    Avoid,
    /// The next cell on a shortest path chosen before the search to meet the other agents'
    /// chosen paths least ([`paths`]).
    Paths,
}

impl BasePolicy {
    /// Parses `optimal`, `avoid` or `paths`.
    pub fn from_name(name: &str) -> Result<BasePolicy> {
        match name {
            "optimal" => Ok(BasePolicy::Optimal),
            "avoid" => Ok(BasePolicy::Avoid),
            "paths" => Ok(BasePolicy::Paths),
            other => Err(CoreError::InvalidArgument(format!(
                "unknown base policy '{other}' (expected optimal, avoid or paths)"
            ))),
        }
    }
    /// The name accepted by [`BasePolicy::from_name`].
    pub fn name(self) -> &'static str {
        match self {
            BasePolicy::Optimal => "optimal",
            BasePolicy::Avoid => "avoid",
            BasePolicy::Paths => "paths",
        }
    }
}

/// What an external policy may choose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PolicyMode {
    /// Only among the agent's shortest moves (M*'s guarantees stay).
    TieBreak,
    /// Any legal move, waits and detours included (the paper's LM*; the cost bound is lost).
    Free,
    /// Any legal move, as [`PolicyMode::Free`], with the completeness fallback keyed so that the
    /// cost bound stays: a node's deferred base-policy expansion is keyed
    /// `min(f + fallback_slack, eps * (g + h))` (no slack at `eps = 1`), so the search never ends
    /// on a goal above `eps` times the optimum. The model may wait and detour while the bound
    /// leaves room: `min(fallback_slack, (eps - 1) * g)` above the node's `f`. At `eps = 1` that
    /// room is nil at every node, and the external policy is not asked at all: the search runs its
    /// base policy alone (measured in docs/results.md, "`avoid` follows `paths`"; tie-break and
    /// free mode ask it at `eps = 1` too).
    Bounded,
}

impl PolicyMode {
    /// Parses `tie-break`, `free` or `bounded`.
    pub fn from_name(name: &str) -> Result<PolicyMode> {
        match name {
            "tie-break" => Ok(PolicyMode::TieBreak),
            "free" => Ok(PolicyMode::Free),
            "bounded" => Ok(PolicyMode::Bounded),
            other => Err(CoreError::InvalidArgument(format!(
                "unknown policy mode '{other}' (expected tie-break, free or bounded)"
            ))),
        }
    }
    /// The name accepted by [`PolicyMode::from_name`].
    pub fn name(self) -> &'static str {
        match self {
            PolicyMode::TieBreak => "tie-break",
            PolicyMode::Free => "free",
            PolicyMode::Bounded => "bounded",
        }
    }
}

/// The rules of the individual policy of one search.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyOptions {
    /// The native policy (all agents without an external policy; the others where not asked).
    pub base: BasePolicy,
    /// What the external policy may choose.
    pub mode: PolicyMode,
    /// Ask the external policy only about agents with another agent of the (sub)planner within
    /// this many steps (Manhattan distance, walls ignored); `None` asks about every agent.
    pub gate_radius: Option<u32>,
    /// How much above a node's `f` its deferred base-policy expansion is keyed (see the module
    /// documentation): `0` explores the base policy's successors as soon as the node's `f` is
    /// the best, infinity only once the open list is empty. Any value keeps the search complete.
    /// In [`PolicyMode::Bounded`] the key is capped at `eps * (g + h)`, so any value keeps the
    /// cost bound too. An external policy's [`IndividualPolicy::fallback_slack`] overrides it.
    pub fallback_slack: f64,
    /// How many steps `avoid` looks ahead ([`avoid`]): 1 is its one-step penalty alone.
    pub avoid_horizon: u32,
}

impl Default for PolicyOptions {
    fn default() -> Self {
        PolicyOptions {
            base: BasePolicy::Optimal,
            mode: PolicyMode::Free,
            gate_radius: None,
            fallback_slack: DEFAULT_FALLBACK_SLACK,
            avoid_horizon: DEFAULT_AVOID_HORIZON,
        }
    }
}

impl PolicyOptions {
    /// Checks the ranges.
    pub fn check(&self) -> Result<()> {
        if self.fallback_slack.is_nan() || self.fallback_slack < 0.0 {
            return Err(CoreError::InvalidArgument(format!(
                "fallback_slack must be a number >= 0, got {}",
                self.fallback_slack
            )));
        }
        if self.avoid_horizon == 0 || self.avoid_horizon > MAX_AVOID_HORIZON {
            return Err(CoreError::InvalidArgument(format!(
                "avoid_horizon must be 1..={MAX_AVOID_HORIZON}, got {}",
                self.avoid_horizon
            )));
        }
        if let Some(r) = self.gate_radius {
            if r == 0 || r > MAX_GATE_RADIUS {
                return Err(CoreError::InvalidArgument(format!("gate_radius must be 1..={MAX_GATE_RADIUS}, got {r}")));
            }
        }
        Ok(())
    }
}

/// One answer of an external policy for one agent.
///
/// A move the search cannot take as given (into a blocked or off-map cell, or, in
/// [`PolicyMode::TieBreak`], off every shortest path) is replaced and counted in
/// [`PolicyStats::overrides`]; a malformed answer (a cell that is not the agent's or a
/// neighbour's, an action out of range, a non-finite score) is a [`CoreError::Policy`] naming the
/// agent and the value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Answer {
    /// The next cell: the current one or a free 4-neighbour. A move off every shortest path in
    /// tie-break mode is replaced by the base policy's move.
    Cell(Cell),
    /// An action (`0 wait, 1 up, 2 down, 3 left, 4 right`). A move into a blocked or off-map
    /// cell, or off every shortest path in tie-break mode, is replaced by the base policy's
    /// move.
    Action(u8),
    /// A finite score per action (same order): the highest-scored allowed action is taken (ties
    /// to the lower index). Where that is not the highest-scored action overall, the answer
    /// counts as overridden. To forbid an action, give it a very low finite score.
    Scores([f32; 5]),
}

/// An external individual policy (a learned model, a Python callable), asked in batches.
pub trait IndividualPolicy {
    /// `agents` are the global agent ids of the (sub)planner asking, ascending; `config` holds
    /// their current cells (same order). For every `k`, write into `out[k]` the answer for
    /// local agent `ask[k]` (an index into `agents`/`config`). `out.len() == ask.len() > 0`.
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> Result<()>;

    /// Overrides [`PolicyOptions::fallback_slack`] for this policy in `mode` (`None`: keep it).
    fn fallback_slack(&self, _mode: PolicyMode) -> Option<f64> {
        None
    }
}

/// Counters of the policy over one search (all planners).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolicyStats {
    /// Agent moves asked of the policy while an external policy was present.
    pub queries: u64,
    /// Agent moves passed to the external policy (the rest were answered natively).
    pub asked: u64,
    /// Answers of the external policy the search could not take as given and replaced (see
    /// [`Answer`]).
    pub overrides: u64,
    /// Seconds inside the external policy.
    pub time_s: f64,
}

/// A map from cells to small values (agent indices, counts) that clears in O(1).
pub(crate) struct StampMap {
    stamp: Vec<u32>,
    val: Vec<u32>,
    cur: u32,
}

/// The value of an unset cell of a [`StampMap`] (the search's `NONE`).
pub(crate) const UNSET: u32 = u32::MAX;

impl StampMap {
    pub(crate) fn new(cells: usize) -> StampMap {
        StampMap { stamp: vec![0; cells], val: vec![UNSET; cells], cur: 1 }
    }
    pub(crate) fn len(&self) -> usize {
        self.stamp.len()
    }
    pub(crate) fn clear(&mut self) {
        self.cur = self.cur.wrapping_add(1);
        if self.cur == 0 {
            self.stamp.fill(0);
            self.cur = 1;
        }
    }
    #[inline]
    pub(crate) fn get(&self, c: Cell) -> u32 {
        if self.stamp[c as usize] == self.cur {
            self.val[c as usize]
        } else {
            UNSET
        }
    }
    #[inline]
    pub(crate) fn set(&mut self, c: Cell, v: u32) {
        self.stamp[c as usize] = self.cur;
        self.val[c as usize] = v;
    }
    #[inline]
    pub(crate) fn unset(&mut self, c: Cell) {
        self.val[c as usize] = UNSET;
    }
}

/// Whether `to` is a shortest move from `from` for `table` (staying on the goal included).
#[inline]
pub(crate) fn is_shortest(table: &DistTable, from: Cell, to: Cell) -> bool {
    let d = table.dist(from);
    if d == 0 {
        return to == from;
    }
    d != UNREACHABLE && table.dist(to) == d - 1
}

/// Marks in `reach` the cells each coupled agent reaches in one step (stay included): the agents
/// `j` with `next[j] == NO_CELL`, whose actions the joint expansion all tries.
pub(crate) fn mark_coupled_reach(grid: &Grid, cfg: &[Cell], next: &[Cell], reach: &mut StampMap) {
    for (j, &c) in cfg.iter().enumerate().filter(|&(j, _)| next[j] == NO_CELL) {
        for &q in grid.moves(c).iter().filter(|&&q| q != NO_CELL) {
            reach.set(q, j as u32);
        }
    }
}

//! PIBT's candidate orders beyond the distance: the `paths` policy's move first, and a policy
//! asked once per configuration: `avoid`, the learned model, a callable.
//!
//! An external policy is asked, in one batch per high-level node, about the agents the gate lets
//! through (another agent within [`crate::policy::PolicyOptions::gate_radius`] steps; every agent
//! without a gate). Its answer orders that agent's candidates: in [`PolicyMode::Free`] its
//! scores (or its one move) come first and the distance breaks their ties; in
//! [`PolicyMode::TieBreak`] the distance comes first and the scores break its ties. The agents it
//! is not asked about take the base order (distance, or `paths`' move first), and so does a
//! **stuck** agent: one off its goal on the same cell, with the same neighbours occupied, as in
//! the node's parent or grandparent configuration.
//!
//! The policy's order serves the first generation from each node only; the later ones (under
//! the node's low-level constraints, once its first successor has been searched) take the base
//! order with its seeded random ties. A fixed order at every generation made PIBT repeat its
//! cycles: on random-32-32-20 with 200 agents and the shipped model, 30,057 configurations to the
//! first solution instead of 98 (docs/results.md, "LaCAM*"). LaCAM stays complete with any
//! order (its low-level constraints try every successor in the end).

use std::time::Instant;

use super::pibt::Ranking;
use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid, NO_CELL};
use crate::policy::avoid::Avoid;
use crate::policy::paths::Paths;
use crate::policy::{check_answer, Answer, IndividualPolicy, PolicyMode, PolicyStats, StampMap, UNSET};

/// The `paths` policy's move first, then the distance.
pub(super) struct PathsOrder<'a> {
    pub(super) grid: &'a Grid,
    pub(super) paths: Paths,
    pub(super) tables: &'a [DistTable],
}

impl Ranking for PathsOrder<'_> {
    #[inline]
    fn rank(&self, i: usize, from: Cell, a: usize) -> (u8, u8) {
        (u8::from(self.grid.moves(from)[a] != self.paths.next(self.tables, i, from)), 0)
    }
}

/// `avoid` (the collision-aware choice among shortest moves, following the `paths` policy's paths
/// where nothing is in the way) as PIBT's order: its move for every agent asked, first.
pub(super) struct AvoidPolicy<'a> {
    grid: &'a Grid,
    tables: &'a [DistTable],
    avoid: Avoid,
    cells: Vec<Cell>,
}

impl<'a> AvoidPolicy<'a> {
    pub(super) fn new(grid: &'a Grid, tables: &'a [DistTable], starts: &[Cell], horizon: u32) -> Self {
        let mut avoid = Avoid::with_horizon(grid.num_cells(), horizon as usize);
        avoid.coupled_reach = false; // no agent is coupled: every one is asked or ordered by distance
        avoid.paths = Some(Paths::plan(grid, tables, starts));
        AvoidPolicy { grid, tables, avoid, cells: Vec::new() }
    }
}

impl IndividualPolicy for AvoidPolicy<'_> {
    fn answer(&mut self, agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> Result<()> {
        self.cells.clear();
        self.cells.resize(ask.len(), NO_CELL);
        self.avoid.moves(self.grid, self.tables, agents, config, ask, &mut self.cells);
        for (o, &c) in out.iter_mut().zip(&self.cells) {
            *o = Answer::Cell(c);
        }
        Ok(())
    }
}

/// An external policy's order (see the module documentation), over a base order.
pub(super) struct PolicyOrder<'a, 'p> {
    grid: &'a Grid,
    goals: &'a [Cell],
    base: &'a dyn Ranking,
    policy: &'p mut dyn IndividualPolicy,
    mode: PolicyMode,
    gate_radius: Option<u32>,
    /// The current node's ranks, per agent and action: `major << 4 | minor`, or [`BASE`] for
    /// the base order. Only a node's first generation reads them (see the module documentation).
    ranks: Vec<u8>,
    /// Per node: whether it was prepared before.
    prepared: Vec<bool>,
    /// Whether the current node was prepared before (a later generation from it: the base order).
    revisit: bool,
    agents: Vec<u32>,
    ask: Vec<u32>,
    answers: Vec<Answer>,
    occ: StampMap,
    before: [StampMap; 2],
    pub(super) stats: PolicyStats,
    /// [`Ranking::patience`] (unbounded unless set).
    pub(super) patience: u64,
}

/// A rank that defers to the base order.
const BASE: u8 = u8::MAX;

impl<'a, 'p> PolicyOrder<'a, 'p> {
    /// # Errors
    /// [`CoreError::InvalidArgument`] for [`PolicyMode::Bounded`] (LaCAM has no cost bound to keep).
    pub(super) fn new(
        grid: &'a Grid,
        goals: &'a [Cell],
        base: &'a dyn Ranking,
        policy: &'p mut dyn IndividualPolicy,
        mode: PolicyMode,
        gate_radius: Option<u32>,
    ) -> Result<Self> {
        if mode == PolicyMode::Bounded {
            return Err(CoreError::InvalidArgument(
                "lacam orders PIBT's candidates by the policy (mode free) or breaks the distance's ties with it \
                 (mode tie-break); bounded mode keeps an eps bound, which lacam has not"
                    .into(),
            ));
        }
        let n = goals.len();
        let cells = grid.num_cells();
        Ok(PolicyOrder {
            grid,
            goals,
            base,
            policy,
            mode,
            gate_radius,
            ranks: Vec::new(),
            prepared: Vec::new(),
            revisit: false,
            agents: (0..n as u32).collect(),
            ask: Vec::with_capacity(n),
            answers: Vec::with_capacity(n),
            occ: StampMap::new(cells),
            before: [StampMap::new(cells), StampMap::new(cells)],
            stats: PolicyStats::default(),
            patience: u64::MAX,
        })
    }

    /// Whether another agent (on `occ`) is within the gate's radius of `c`.
    fn gated_in(&self, c: Cell) -> bool {
        let Some(r) = self.gate_radius else { return true };
        let (w, h) = (self.grid.width() as i64, self.grid.height() as i64);
        let (row, col) = ((c as i64) / w, (c as i64) % w);
        let r = i64::from(r);
        for dr in -r..=r {
            let rr = row + dr;
            if rr < 0 || rr >= h {
                continue;
            }
            let span = r - dr.abs();
            for dc in -span..=span {
                let cc = col + dc;
                if (dr, dc) == (0, 0) || cc < 0 || cc >= w {
                    continue;
                }
                if self.occ.get((rr * w + cc) as Cell) != UNSET {
                    return true;
                }
            }
        }
        false
    }

    /// Whether agent `i` on `c` is stuck: off its goal, and on `c` with the same neighbours
    /// occupied in an ancestor's configuration.
    fn stuck(&self, i: usize, c: Cell, ancestors: &[Option<&[Cell]>; 2]) -> bool {
        if c == self.goals[i] {
            return false;
        }
        ancestors.iter().zip(&self.before).any(|(cfg, occ)| {
            cfg.is_some_and(|cfg| {
                cfg[i] == c
                    && self.grid.moves(c)[1..]
                        .iter()
                        .all(|&m| m == NO_CELL || (self.occ.get(m) != UNSET) == (occ.get(m) != UNSET))
            })
        })
    }
}

/// Writes `(major << 4 | minor)` per action from one (checked) answer: the policy's ranks in
/// `mode`; [`BASE`] throughout, and `false`, where the answer is an action into a wall.
fn ranks_of(grid: &Grid, from: Cell, answer: Answer, mode: PolicyMode, out: &mut [u8]) -> bool {
    let moves = grid.moves(from);
    let mut order = [1u8; 5];
    match answer {
        Answer::Scores(scores) => {
            // Equal scores share a rank, so their ties go to the distance and then the seeded
            // random order, as in plain LaCAM (a fixed tie-break lets PIBT cycle).
            let mut distinct = scores;
            distinct.sort_by(|a, b| b.total_cmp(a));
            let mut m = 0;
            for k in 0..5 {
                if m == 0 || distinct[m - 1] != distinct[k] {
                    distinct[m] = distinct[k];
                    m += 1;
                }
            }
            for (o, &x) in order.iter_mut().zip(&scores) {
                *o = distinct[..m].iter().take_while(|&&d| d > x).count() as u8;
            }
        }
        Answer::Action(a) if moves[a as usize] != NO_CELL => order[a as usize] = 0,
        Answer::Cell(c) => order[moves.iter().position(|&m| m == c).expect("checked: a legal move")] = 0,
        Answer::Action(_) => {
            out.fill(BASE);
            return false;
        }
    }
    for (o, &r) in out.iter_mut().zip(&order) {
        *o = if mode == PolicyMode::TieBreak { r } else { r << 4 };
    }
    true
}

impl Ranking for PolicyOrder<'_, '_> {
    #[inline]
    fn rank(&self, i: usize, from: Cell, a: usize) -> (u8, u8) {
        let r = if self.revisit { BASE } else { self.ranks[i * 5 + a] };
        if r == BASE {
            self.base.rank(i, from, a)
        } else {
            (r >> 4, r & 15)
        }
    }

    fn prepare(&mut self, id: u32, from: &[Cell], ancestors: [Option<&[Cell]>; 2]) -> Result<()> {
        let id = id as usize;
        if self.prepared.len() <= id {
            self.prepared.resize(id + 1, false);
        }
        self.revisit = self.prepared[id];
        if self.revisit {
            return Ok(());
        }
        self.prepared[id] = true;
        let n = from.len();
        self.ranks.clear();
        self.ranks.resize(n * 5, BASE);
        self.occ.clear();
        for (i, &c) in from.iter().enumerate() {
            self.occ.set(c, i as u32);
        }
        for (cfg, occ) in ancestors.iter().zip(self.before.iter_mut()) {
            occ.clear();
            for (i, &c) in cfg.iter().flat_map(|c| c.iter()).enumerate() {
                occ.set(c, i as u32);
            }
        }
        self.ask.clear();
        for (i, &c) in from.iter().enumerate() {
            if self.gated_in(c) && !self.stuck(i, c, &ancestors) {
                self.ask.push(i as u32);
            }
        }
        self.stats.queries += n as u64;
        if !self.ask.is_empty() {
            self.stats.asked += self.ask.len() as u64;
            self.answers.clear();
            self.answers.resize(self.ask.len(), Answer::Action(0));
            let t = Instant::now();
            let answered = self.policy.answer(&self.agents, from, &self.ask, &mut self.answers);
            self.stats.time_s += t.elapsed().as_secs_f64();
            answered?;
            for (&i, &answer) in self.ask.iter().zip(&self.answers) {
                check_answer(self.grid, i, from[i as usize], answer)?;
                let i = i as usize;
                if !ranks_of(self.grid, from[i], answer, self.mode, &mut self.ranks[i * 5..i * 5 + 5]) {
                    self.stats.overrides += 1;
                }
            }
        }
        Ok(())
    }

    fn bytes(&self) -> u64 {
        (self.prepared.capacity() + self.ranks.capacity()) as u64
    }

    fn patience(&self) -> u64 {
        self.patience
    }
}

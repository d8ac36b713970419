//! The rule engine: [`Policy`], the one policy of a search. It decides which policy answers for
//! each agent (the base policy, or the external one where the gate and the mode let it), checks
//! and re-ranks the external answers, runs the collision shield and counts what happened
//! ([`PolicyStats`]). The rules themselves are described in the [module documentation](super).

use std::time::Instant;

use super::{
    avoid, is_shortest, mark_coupled_reach, paths, Answer, BasePolicy, IndividualPolicy, PolicyMode, PolicyOptions,
    PolicyStats, StampMap, UNSET,
};
use crate::dist::DistTable;
use crate::error::{CoreError, Result};
use crate::grid::{Cell, Grid, NO_CELL};

/// Number of shortest moves from `from` (1 on the goal).
#[inline]
fn shortest_moves(grid: &Grid, table: &DistTable, from: Cell) -> usize {
    if table.dist(from) == 0 {
        return 1;
    }
    grid.moves(from)[1..].iter().filter(|&&q| q != NO_CELL && is_shortest(table, from, q)).count()
}

/// The policy of one search: base policy, gate, external policy, rules and counters.
pub(crate) struct Policy<'a, 'p> {
    grid: &'a Grid,
    tables: &'a [DistTable],
    opts: PolicyOptions,
    external: Option<&'p mut dyn IndividualPolicy>,
    avoid: avoid::Avoid,
    /// The chosen paths of [`BasePolicy::Paths`] (`None` for the other base policies; `avoid`
    /// holds its own: it follows them).
    paths: Option<paths::Paths>,
    occ: StampMap,
    /// The collision shield's scratch (`Policy::shield`): target cell -> local agent.
    claim: StampMap,
    /// The collision shield's scratch: cells a coupled agent reaches in one step.
    reach: StampMap,
    next: Vec<Cell>,
    /// Per asked agent, its answer's scores (base prior included), NaN where it gave none.
    scored: Vec<[f32; 5]>,
    /// `(d_row, d_col)` within the gate radius, (0, 0) excluded.
    gate_offsets: Vec<(i32, i32)>,
    ask: Vec<u32>,
    ask_at: Vec<usize>,
    answers: Vec<Answer>,
    pub(crate) stats: PolicyStats,
}

impl<'a, 'p> Policy<'a, 'p> {
    /// The policy of a search from `starts`; `recursive` for rM* and ODrM* (where `avoid` does
    /// not penalise a coupled agent's reach: [`avoid`]).
    pub(crate) fn new(
        grid: &'a Grid,
        tables: &'a [DistTable],
        starts: &[Cell],
        opts: &PolicyOptions,
        external: Option<&'p mut dyn IndividualPolicy>,
        recursive: bool,
    ) -> Result<Policy<'a, 'p>> {
        let mut opts = opts.clone();
        if let Some(slack) = external.as_ref().and_then(|e| e.fallback_slack(opts.mode)) {
            opts.fallback_slack = slack;
        }
        opts.check()?;
        let gate_offsets = match opts.gate_radius {
            None => Vec::new(),
            Some(r) => {
                let r = r as i32;
                let mut v = Vec::new();
                for dr in -r..=r {
                    let left = r - dr.abs();
                    for dc in -left..=left {
                        if (dr, dc) != (0, 0) {
                            v.push((dr, dc));
                        }
                    }
                }
                v
            }
        };
        let horizon = opts.avoid_horizon as usize;
        let mut avoid = avoid::Avoid::with_horizon(grid.num_cells(), horizon);
        avoid.coupled_reach = !recursive;
        if opts.base == BasePolicy::Avoid {
            avoid.paths = Some(paths::Paths::plan(grid, tables, starts));
        }
        let paths = (opts.base == BasePolicy::Paths).then(|| paths::Paths::plan(grid, tables, starts));
        Ok(Policy {
            grid,
            tables,
            opts,
            external,
            avoid,
            paths,
            occ: StampMap::new(grid.num_cells()),
            claim: StampMap::new(grid.num_cells()),
            reach: StampMap::new(grid.num_cells()),
            next: Vec::new(),
            scored: Vec::new(),
            gate_offsets,
            ask: Vec::new(),
            ask_at: Vec::new(),
            answers: Vec::new(),
            stats: PolicyStats::default(),
        })
    }

    /// The slack of the completeness fallback (capped at `(eps - 1) * g` in [`PolicyMode::Bounded`]).
    pub(crate) fn fallback_slack(&self) -> f64 {
        self.opts.fallback_slack
    }

    /// Whether the completeness fallback is keyed to keep the cost bound ([`PolicyMode::Bounded`]).
    pub(crate) fn bounded_fallback(&self) -> bool {
        self.opts.mode == PolicyMode::Bounded
    }

    /// Writes into `out[k]` the next cell of local agent `need[k]` (`out.len() == need.len()`).
    /// With `base_only` the external policy is not asked (the completeness fallback). Returns
    /// whether some move leaves every shortest path (the search then defers a base-policy
    /// expansion of the node).
    pub(crate) fn moves(
        &mut self,
        agents: &[u32],
        cfg: &[Cell],
        need: &[u32],
        out: &mut [Cell],
        base_only: bool,
    ) -> Result<bool> {
        match self.opts.base {
            BasePolicy::Optimal => {
                for (o, &j) in out.iter_mut().zip(need) {
                    *o = self.tables[agents[j as usize] as usize].phi(cfg[j as usize]);
                }
            }
            BasePolicy::Avoid => self.avoid.moves(self.grid, self.tables, agents, cfg, need, out),
            BasePolicy::Paths => {
                let paths = self.paths.as_ref().expect("planned in Policy::new");
                for (o, &j) in out.iter_mut().zip(need) {
                    *o = paths.next(self.tables, agents[j as usize] as usize, cfg[j as usize]);
                }
            }
        }
        if base_only || self.external.is_none() || need.is_empty() {
            return Ok(false);
        }
        self.stats.queries += need.len() as u64;
        self.select(agents, cfg, need);
        if self.ask.is_empty() {
            return Ok(false);
        }
        self.stats.asked += self.ask.len() as u64;
        self.answers.clear();
        self.answers.resize(self.ask.len(), Answer::Cell(NO_CELL));
        let t0 = Instant::now();
        let external = self.external.as_mut().expect("checked above");
        let r = external.answer(agents, cfg, &self.ask, &mut self.answers);
        self.stats.time_s += t0.elapsed().as_secs_f64();
        r?;
        let mut departs = false;
        let tie_break = self.opts.mode == PolicyMode::TieBreak;
        self.scored.clear();
        for ((&j, &k), &answer) in self.ask.iter().zip(&self.ask_at).zip(&self.answers) {
            self.scored.push([f32::NAN; 5]);
            let (j, global) = (j as usize, agents[j as usize]);
            let from = cfg[j];
            let table = &self.tables[global as usize];
            let allowed = |q: Cell| q != NO_CELL && (!tie_break || is_shortest(table, from, q));
            check_answer(self.grid, global, from, answer)?;
            let (chosen, overridden) = match answer {
                Answer::Cell(to) => {
                    if allowed(to) {
                        (Some(to), false)
                    } else {
                        (None, true)
                    }
                }
                Answer::Action(a) => {
                    let q = self.grid.step(from, a as usize);
                    if allowed(q) {
                        (Some(q), false)
                    } else {
                        (None, true)
                    }
                }
                Answer::Scores(scores) => {
                    *self.scored.last_mut().expect("pushed above") = scores;
                    let top = (1..5).fold(0, |b, a| if scores[a] > scores[b] { a } else { b });
                    let mut best: Option<(usize, f32)> = None;
                    for (a, &s) in scores.iter().enumerate() {
                        if allowed(self.grid.step(from, a)) && best.is_none_or(|(_, b)| s > b) {
                            best = Some((a, s));
                        }
                    }
                    best.map_or((None, true), |(a, _)| (Some(self.grid.step(from, a)), a != top))
                }
            };
            self.stats.overrides += u64::from(overridden);
            if let Some(q) = chosen {
                out[k] = q;
                departs |= !is_shortest(table, from, q);
            }
        }
        if !tie_break && self.shield(cfg, need, out) {
            // Only asked agents can leave every shortest path (base-policy moves are shortest).
            departs = self
                .ask
                .iter()
                .zip(&self.ask_at)
                .any(|(&j, &k)| !is_shortest(&self.tables[agents[j as usize] as usize], cfg[j as usize], out[k]));
        }
        Ok(departs)
    }

    /// The collision shield over the external policy's scored answers, in free mode; returns
    /// whether it moved any. The agents of `need` are taken in order: those the external policy
    /// was not asked about keep their base-policy moves; an asked agent takes its best-scored
    /// legal move that meets no earlier one (the same target, or a swap with an agent whose move
    /// is known), and in M* and ODM* preferably one out of every coupled agent's reach (its cell
    /// or a neighbour: the joint expansion tries each of its actions). Where no move meets none
    /// it keeps its own. Either conflict would couple the agent in the successor at once.
    /// Answers without scores are left as given. Not in tie-break mode, where the alternatives
    /// are only other shortest moves (measured in docs/results.md, "The collision shield").
    fn shield(&mut self, cfg: &[Cell], need: &[u32], out: &mut [Cell]) -> bool {
        if self.scored.iter().all(|s| s[0].is_nan()) {
            return false;
        }
        self.occ.clear();
        for (j, &c) in cfg.iter().enumerate() {
            self.occ.set(c, j as u32);
        }
        // `next`: each agent's move as known so far (`NO_CELL` for a coupled agent).
        self.next.clear();
        self.next.resize(cfg.len(), NO_CELL);
        for (k, &j) in need.iter().enumerate() {
            self.next[j as usize] = out[k];
        }
        // The agents not asked keep their moves: claimed first. `ask_at` ascends (`select`).
        self.claim.clear();
        let mut asked = self.ask_at.iter().peekable();
        for (k, &j) in need.iter().enumerate() {
            if asked.next_if_eq(&&k).is_none() {
                self.claim.set(out[k], j);
            }
        }
        // In M* and ODM* a coupled agent tries every action: a move into its reach (its cell or a
        // neighbour) meets it in one of the successors, and couples this agent at once.
        self.reach.clear();
        if self.avoid.coupled_reach {
            mark_coupled_reach(self.grid, cfg, &self.next, &mut self.reach);
        }
        let mut moved = false;
        for (i, (&j, &k)) in self.ask.iter().zip(&self.ask_at).enumerate() {
            let scores = self.scored[i];
            let from = cfg[j as usize];
            let (claim, occ, next, reach) = (&self.claim, &self.occ, &self.next, &self.reach);
            let clear = |q: Cell| {
                let c = claim.get(q);
                let o = occ.get(q);
                (c == UNSET || c == j) && !(o != UNSET && o != j && next[o as usize] == from)
            };
            // Unscored answers stay; a scored one is the first best-scored legal move, which the
            // choice below would keep where it is clear and out of reach.
            let keep = scores[0].is_nan() || (clear(out[k]) && reach.get(out[k]) == UNSET);
            if !keep {
                // The best-scored move that meets no known move, out of every coupled agent's
                // reach where one is.
                let mut best: Option<(Cell, bool, f32)> = None;
                for (a, &s) in scores.iter().enumerate() {
                    let q = self.grid.step(from, a);
                    if q != NO_CELL && clear(q) {
                        let out_of_reach = reach.get(q) == UNSET;
                        if best.is_none_or(|(_, r, b)| (out_of_reach, s) > (r, b)) {
                            best = Some((q, out_of_reach, s));
                        }
                    }
                }
                if let Some((q, _, _)) = best.filter(|&(q, _, _)| q != out[k]) {
                    out[k] = q;
                    self.next[j as usize] = q;
                    self.stats.overrides += 1;
                    moved = true;
                }
            }
            self.claim.set(out[k], j);
        }
        moved
    }

    /// Fills `ask` / `ask_at` with the agents of `need` the external policy is asked about.
    fn select(&mut self, agents: &[u32], cfg: &[Cell], need: &[u32]) {
        self.ask.clear();
        self.ask_at.clear();
        let gated = self.opts.gate_radius.is_some();
        if gated {
            self.occ.clear();
            for (j, &c) in cfg.iter().enumerate() {
                self.occ.set(c, j as u32);
            }
        }
        let (h, w) = (self.grid.height() as i32, self.grid.width() as i32);
        for (k, &j) in need.iter().enumerate() {
            let from = cfg[j as usize];
            if self.opts.mode == PolicyMode::TieBreak
                && shortest_moves(self.grid, &self.tables[agents[j as usize] as usize], from) < 2
            {
                continue;
            }
            if gated {
                let (r, c) = ((from as usize / w as usize) as i32, (from as usize % w as usize) as i32);
                let near = self.gate_offsets.iter().any(|&(dr, dc)| {
                    let (rr, cc) = (r + dr, c + dc);
                    rr >= 0 && cc >= 0 && rr < h && cc < w && self.occ.get((rr * w + cc) as Cell) != UNSET
                });
                if !near {
                    continue;
                }
            }
            self.ask.push(j);
            self.ask_at.push(k);
        }
    }
}

/// The [`CoreError::Policy`] error of an answer for agent `global` on `from` that no search can
/// take: a cell that is not `from` or a neighbour, an action outside 0..4, a non-finite score.
/// (A legal move the rules forbid is replaced, not an error.)
pub(crate) fn check_answer(grid: &Grid, global: u32, from: Cell, answer: Answer) -> Result<()> {
    match answer {
        Answer::Cell(to) if to == NO_CELL || grid.action_between(from, to).is_none() => {
            Err(CoreError::Policy(format!(
                "the individual policy moved agent {global} from cell {:?} to {}, which is not a legal move",
                grid.row_col(from),
                if (to as usize) < grid.num_cells() {
                    format!("{:?}", grid.row_col(to))
                } else {
                    format!("cell index {to}, outside the map")
                }
            )))
        }
        Answer::Action(a) if a as usize >= 5 => Err(CoreError::Policy(format!(
            "the individual policy gave agent {global} action {a}; actions are 0..4 (0 wait, 1 up, 2 down, 3 left, 4 right)"
        ))),
        Answer::Scores(scores) => match scores.iter().enumerate().find(|(_, s)| !s.is_finite()) {
            Some((a, s)) => Err(CoreError::Policy(format!(
                "the individual policy gave agent {global} the score {s} for action {a}; scores must be finite"
            ))),
            None => Ok(()),
        },
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fixed scores per local agent.
    struct Scores(Vec<[f32; 5]>);
    impl IndividualPolicy for Scores {
        fn answer(&mut self, _: &[u32], _: &[Cell], ask: &[u32], out: &mut [Answer]) -> Result<()> {
            for (o, &j) in out.iter_mut().zip(ask) {
                *o = Answer::Scores(self.0[j as usize]);
            }
            Ok(())
        }
    }

    #[test]
    fn the_shield_keeps_scored_answers_out_of_a_coupled_agents_reach() {
        // A 3 x 5 map with a wall in the middle row's centre. Agent 0 on (0, 0) heads for (2, 4);
        // its scores prefer down to (1, 0), then right to (0, 1). Agent 1 waits on (2, 0), next to
        // (1, 0).
        let grid = Grid::new(3, 5, (0..15).map(|c| !matches!(c, 6..=8)).collect()).unwrap();
        let tables = [DistTable::new(&grid, 14), DistTable::new(&grid, 10)];
        let mut external = Scores(vec![[-2.0, -9.0, 0.0, -9.0, -1.0], [0.0, -9.0, -9.0, -9.0, -9.0]]);
        let opts = PolicyOptions { mode: PolicyMode::Free, ..PolicyOptions::default() };
        let mut move_of_0 = |need: &[u32], recursive: bool| {
            let mut policy = Policy::new(&grid, &tables, &[0, 10], &opts, Some(&mut external), recursive).unwrap();
            let mut out = vec![NO_CELL; need.len()];
            policy.moves(&[0, 1], &[0, 10], need, &mut out, false).unwrap();
            (out[0], policy.stats.overrides)
        };
        assert_eq!(move_of_0(&[0, 1], false), (5, 0), "both uncoupled: the top-scored move");
        assert_eq!(move_of_0(&[0], false), (1, 1), "agent 1 coupled in M*: out of its reach");
        assert_eq!(move_of_0(&[0], true), (5, 0), "agent 1 coupled in rM*: it follows its group's policy");
    }
}

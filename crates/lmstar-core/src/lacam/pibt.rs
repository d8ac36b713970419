//! PIBT with the swap technique: LaCAM's configuration generator.
//!
//! Given a configuration `from` and some agents' next cells fixed by a low-level constraint,
//! [`Pibt::generate`] fills in every other agent's next cell in priority order. Each agent ranks
//! its five candidate cells (its own and its free neighbours) by the [`Ranking`] and takes the
//! first that no agent has taken in the next configuration and that does not swap places with an
//! agent already moved. When that cell holds an agent that has not moved yet, the agent is pushed
//! (priority inheritance): it must leave, recursively; if it cannot, the next candidate is
//! tried.
//!
//! **Swap.** Plain PIBT cannot let two agents pass each other where the one pushed cannot make way:
//! it is driven into a dead end and back. Where an agent `i`'s first choice is the cell of an agent
//! `j` that has not moved, [`Gen::swap_needed`] emulates `i` pushing `j` along `i`'s way to its
//! goal: while `j`'s cell is nearer `i`'s goal, `j` steps on to its one other cell (an agent
//! resting on its goal in a dead end, and a cell already taken in the next configuration, count as
//! walls); at two or more ways on, `j` can make way and no swap is needed. At the end of the push
//! (a dead end, or `i`'s way turns), the swap is needed where `j` would rather be on `i`'s side and
//! `i` gains by passing. Then, if `i` can back off to a branch behind it, `i` takes its candidates
//! in reverse order (it backs off) and `j` follows it into its old cell; at the branch the two
//! pass. The walk looks at the map and the cells parked on or taken, not at the other agents (they
//! may move).
//!
//! **Trap rule.** At the branch, the swap alone does not make the two pass: pushed there, `j`
//! takes its best cell, which (where its goal lies ahead on `i`'s way too) is the corridor again,
//! in front of `i`, and the pair goes round forever (a livelock no configuration repeats exactly
//! in, so LaCAM's search cannot cut it short). So a pushed agent moves last the candidates ahead
//! on its pusher's way from which [`Gen::push_blocked`] says the pusher would drive it on into a
//! corridor it cannot make way in: it steps aside, and the pusher goes by. On
//! warehouse-10-20-10-2-1 with 500 agents this took the first solution from none in 5 s to about
//! 300 configurations, and the mazes at 200-300 agents from 7 and 4 of 10 solved to 10 and 10.

use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::{Cell, Grid, NO_CELL};
use crate::policy::{StampMap, UNSET};
use crate::rng::Rng;

/// How an agent orders its candidate cells: by [`Ranking::rank`]'s major key, then by distance
/// to the goal, then by its minor key, then in a seeded random order.
pub(crate) trait Ranking {
    /// Agent `i`'s `(major, minor)` keys for taking action `a` (`0` wait, `1` up, `2` down, `3`
    /// left, `4` right) from `from`, in the configuration last [`Ranking::prepare`]d.
    fn rank(&self, i: usize, from: Cell, a: usize) -> (u8, u8);

    /// Called before each generation from high-level node `id`, whose configuration is `from`;
    /// `ancestors` are the configurations of its parent and grandparent where it has them.
    ///
    /// # Errors
    /// What the ranking's policy reports.
    fn prepare(&mut self, _id: u32, _from: &[Cell], _ancestors: [Option<&[Cell]>; 2]) -> Result<()> {
        Ok(())
    }

    /// Bytes the ranking holds (counted in the search's memory).
    fn bytes(&self) -> u64 {
        0
    }

    /// The generator calls (high-level expansions) the search may make with this ranking
    /// before its first solution; past them it stops, stalled (the caller may try another).
    fn patience(&self) -> u64 {
        u64::MAX
    }
}

/// Distance order alone (plain LaCAM).
pub(crate) struct DistanceOrder;

impl Ranking for DistanceOrder {
    #[inline]
    fn rank(&self, _i: usize, _from: Cell, _a: usize) -> (u8, u8) {
        (0, 0)
    }
}

/// The generator's buffers, reused across calls.
pub(crate) struct Pibt {
    /// Cell -> the agent on it in `from`.
    occ_now: StampMap,
    /// Cell -> the agent that takes it in the next configuration.
    occ_next: StampMap,
    /// Per agent, its next cell ([`NO_CELL`] while undecided).
    to: Vec<Cell>,
    /// Longest corridor walked by the swap check.
    max_walk: usize,
}

impl Pibt {
    pub(crate) fn new(grid: &Grid, agents: usize) -> Pibt {
        let cells = grid.num_cells();
        Pibt {
            occ_now: StampMap::new(cells),
            occ_next: StampMap::new(cells),
            to: vec![NO_CELL; agents],
            max_walk: cells,
        }
    }

    /// The next configuration from `from` (agents in `order`, highest priority first) with
    /// `fixed` = `(agent, cell)` pairs imposed, written into `out`; `false` when none exists
    /// that obeys them (the constraint's cells collide, or an agent cannot leave a cell another
    /// must enter).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn generate(
        &mut self,
        grid: &Grid,
        tables: &[DistTable],
        ranking: &dyn Ranking,
        rng: &mut Rng,
        from: &[Cell],
        order: &[u32],
        fixed: &[(u32, Cell)],
        out: &mut Vec<Cell>,
    ) -> bool {
        self.occ_now.clear();
        self.occ_next.clear();
        self.to.fill(NO_CELL);
        for (i, &c) in from.iter().enumerate() {
            self.occ_now.set(c, i as u32);
        }
        for &(i, c) in fixed {
            if self.occ_next.get(c) != UNSET {
                return false; // vertex conflict inside the constraint
            }
            let k = self.occ_now.get(c);
            if k != UNSET && k != i && self.to[k as usize] == from[i as usize] {
                return false; // swap inside the constraint
            }
            self.occ_next.set(c, i);
            self.to[i as usize] = c;
        }
        let mut g = Gen { grid, tables, ranking, rng, from, s: self };
        for &i in order {
            if g.s.to[i as usize] == NO_CELL && !g.pibt(i, UNSET) {
                return false;
            }
        }
        out.clear();
        out.extend_from_slice(&self.to);
        true
    }
}

struct Gen<'a, 'r> {
    grid: &'a Grid,
    tables: &'a [DistTable],
    ranking: &'a dyn Ranking,
    rng: &'r mut Rng,
    from: &'a [Cell],
    s: &'r mut Pibt,
}

impl Gen<'_, '_> {
    /// Agent `i`'s candidates, best first: by the ranking's major key, the distance to the
    /// goal, its minor key, ties in a random order.
    fn candidates(&mut self, i: usize) -> ([Cell; 5], usize) {
        let v = self.from[i];
        let table = &self.tables[i];
        let mut keys = [(0u128, NO_CELL); 5];
        let mut k = 0;
        for (a, &u) in self.grid.moves(v).iter().enumerate() {
            if u == NO_CELL {
                continue;
            }
            let (major, minor) = self.ranking.rank(i, v, a);
            let tie = u128::from(self.rng.next_u64() >> 32);
            let key = (u128::from(major) << 96) | (u128::from(table.dist(u)) << 64) | (u128::from(minor) << 32) | tie;
            keys[k] = (key, u);
            k += 1;
        }
        keys[..k].sort_unstable();
        let mut cells = [NO_CELL; 5];
        for (c, &(_, u)) in cells.iter_mut().zip(&keys[..k]) {
            *c = u;
        }
        (cells, k)
    }

    fn pibt(&mut self, i: u32, pusher: u32) -> bool {
        let iu = i as usize;
        let v = self.from[iu];
        let (mut cells, k) = self.candidates(iu);
        if pusher != UNSET {
            // Pushed: a cell ahead on the pusher's way from which the pusher would drive this
            // agent on into a corridor where it cannot make way goes last (the trap rule).
            let p = pusher as usize;
            let tp = &self.tables[p];
            let mut m = 0;
            let mut trapped = [NO_CELL; 5];
            let mut t = 0;
            for q in 0..k {
                let u = cells[q];
                if u != v && tp.dist(u) < tp.dist(v) && self.push_blocked(p, iu, v, u) {
                    trapped[t] = u;
                    t += 1;
                } else {
                    cells[m] = u;
                    m += 1;
                }
            }
            cells[m..k].copy_from_slice(&trapped[..t]);
        }
        // Swap: i backs off and the agent it faces follows.
        let mut swap_with = UNSET;
        let j = self.s.occ_now.get(cells[0]);
        if j != UNSET && j != i && self.s.to[j as usize] == NO_CELL && self.swap_needed(iu, j as usize) {
            cells[..k].reverse();
            swap_with = j;
        }
        for &u in &cells[..k] {
            if self.s.occ_next.get(u) != UNSET {
                continue;
            }
            let m = self.s.occ_now.get(u);
            if m != UNSET && m != i && self.s.to[m as usize] == v {
                continue; // would swap with an agent already moved
            }
            self.s.occ_next.set(u, i);
            self.s.to[iu] = u;
            if m != UNSET && m != i && self.s.to[m as usize] == NO_CELL && !self.pibt(m, i) {
                continue; // m could not leave: it stays on u (and holds it)
            }
            if swap_with != UNSET && self.s.to[swap_with as usize] == NO_CELL && self.s.occ_next.get(v) == UNSET {
                self.s.to[swap_with as usize] = v;
                self.s.occ_next.set(v, swap_with);
            }
            return true;
        }
        // No cell: i stays where it is. Pushed, it takes back its cell from the agent that
        // pushed it, which then tries its next candidate; not pushed, its cell was taken by a
        // constraint and the configuration fails.
        self.s.occ_next.set(v, i);
        self.s.to[iu] = v;
        false
    }

    /// Whether `i` (whose first choice is `j`'s cell) should back off so that `j` follows it:
    /// pushed along `i`'s way, `j` cannot make way ([`Gen::push_blocked`]), and `i` can back off
    /// to a branch.
    fn swap_needed(&self, i: usize, j: usize) -> bool {
        let (vi, vj) = (self.from[i], self.from[j]);
        self.push_blocked(i, j, vi, vj) && !self.dead_end_ahead(vj, vi)
    }

    /// Emulates `pusher` (on `a`) pushing `puller` (on `b`) along the pusher's way to its goal:
    /// while the pushed agent's cell is nearer the pusher's goal, it moves on to its one other
    /// free cell (a cell with two or more ways on: it can make way, `false`). Where the push
    /// ends (a dead end, or the pusher's way turns), blocked means the puller would rather be
    /// on the pusher's side and the pusher is on its goal or gains by passing.
    fn push_blocked(&self, pusher: usize, puller: usize, a: Cell, b: Cell) -> bool {
        let (tp, tq) = (&self.tables[pusher], &self.tables[puller]);
        let (mut a, mut b) = (a, b);
        for _ in 0..self.s.max_walk {
            if tp.dist(b) >= tp.dist(a) {
                break;
            }
            let mut ways = 0;
            let mut next = NO_CELL;
            for &m in &self.grid.moves(b)[1..] {
                if m == NO_CELL || m == a {
                    continue;
                }
                let k = self.s.occ_now.get(m);
                let parked = k != UNSET && self.tables[k as usize].dist(m) == 0 && self.dead_end(m);
                if !parked && self.s.occ_next.get(m) == UNSET {
                    ways += 1;
                    next = m;
                }
            }
            if ways >= 2 {
                return false;
            }
            if ways == 0 {
                break;
            }
            (a, b) = (b, next);
        }
        tq.dist(a) < tq.dist(b) && (tp.dist(a) == 0 || tp.dist(b) < tp.dist(a))
    }

    /// Whether `c` has one free neighbour.
    fn dead_end(&self, c: Cell) -> bool {
        self.grid.moves(c)[1..].iter().filter(|&&x| x != NO_CELL).count() == 1
    }

    /// Walking from `b` away from `a` along a corridor (cells with one way on), whether the walk
    /// ends in a dead end rather than at a branch (or back where it began, on a ring).
    fn dead_end_ahead(&self, a: Cell, b: Cell) -> bool {
        let (start, mut prev, mut cur) = (a, a, b);
        for _ in 0..self.s.max_walk {
            let mut next = NO_CELL;
            let mut ways = 0;
            for &m in &self.grid.moves(cur)[1..] {
                if m != NO_CELL && m != prev {
                    ways += 1;
                    next = m;
                }
            }
            match ways {
                0 => return true,
                1 if next != start => (prev, cur) = (cur, next),
                _ => return false,
            }
        }
        false
    }
}

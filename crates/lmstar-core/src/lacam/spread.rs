//! The spread pre-pass: before an anytime search, each agent gets a preferred path that meets
//! the other agents' preferred paths least, and PIBT then ranks the next cell of that path first.
//!
//! Every agent's path is at most [`MARGIN`] steps longer than its distance to its goal and, among
//! those, has the fewest conflicts with the other agents' current paths (the same cell at the same
//! time, a rest on a goal included, or a swap), then the fewest steps. One agent's choice is a
//! dynamic programme over time layers of the cells it can be on at each step and still reach its
//! goal in time. The first round plans the agents in turn against those before; later rounds
//! re-plan each against all the others, for at most [`ROUNDS`] rounds or until a round removes no
//! conflict.
//!
//! A path never waits (it may step back and forth). PIBT follows a path's cells, not its times,
//! so a wait that dodges a conflict in time is a dodge PIBT does not make; with waits a dodge in
//! time cost one step, less than any way round (two or more), and the programme waited. Without
//! them a dodge in time costs as much as the shortest way round. On warehouse-10-20-10-2-1 with
//! 1,000 agents this took the sum of loss after 5 s from 1.78-1.85 to 1.65-1.71 times the lower
//! bound, and the first solution from about 2 s to about 1.1 s (docs/results.md, "LaCAM\*").
//!
//! Paths that never wait can also lead PIBT into a livelock on a maze (one at 300 agents found
//! no solution in 10 s): [`Spread::patience`] bounds the generator calls the search spends with
//! them before its first solution; past it the search starts again with paths that may wait
//! (`super::spread_search`).
//!
//! PIBT orders an agent's candidates by whether the move is its path's next move from its cell
//! (where the path visits that cell), then by the distance: agents that would crowd the same
//! corridors on shortest paths take parallel ones, which makes the first solution cheaper on
//! large crowded maps (docs/results.md, "LaCAM*").

use rustc_hash::FxHashMap;

use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::{Cell, Grid, NO_CELL};
use crate::policy::{Answer, IndividualPolicy, UNSET};

/// Steps beyond its distance an agent's preferred path may take.
pub(crate) const MARGIN: u32 = 10;
/// Rounds of re-planning every agent against the others at most.
pub(crate) const ROUNDS: usize = 3;
/// Space-time cells the pre-pass may hold (cells times its horizon); above, no spread.
const MAX_TABLE: usize = 1 << 23;
/// Generator calls per step of the horizon the search may spend with the spread before its
/// first solution ([`Spread::patience`]); where it finds one, it takes about one per step.
const PATIENCE: u64 = 8;

/// Per agent and cell, the next cell of the agent's preferred path (see the module
/// documentation).
pub(crate) struct Spread {
    next: FxHashMap<u64, Cell>,
    cells: u64,
    /// The longest path allowed: the largest distance plus the margin, plus one.
    horizon: usize,
    /// Conflicts among the preferred paths after each round.
    #[cfg_attr(not(test), allow(dead_code))]
    conflicts: Vec<u64>,
}

/// The preferred paths and who is where, per time and cell.
struct Table {
    cells: usize,
    horizon: usize,
    /// `count[t * cells + c]`: paths on `c` at `t` (rests on goals excluded).
    count: Vec<u16>,
    /// `who[t * cells + c]`: one agent on `c` at `t`, for swaps.
    who: Vec<u32>,
    /// Per cell, from when its goal's agent rests on it ([`UNSET`] while unplanned).
    rest_from: Vec<u32>,
    paths: Vec<Vec<Cell>>,
}

impl Table {
    /// An empty table for `n` agents' paths, `horizon` times of `cells` cells.
    fn new(cells: usize, horizon: usize, n: usize) -> Table {
        Table {
            cells,
            horizon,
            count: vec![0; cells * horizon],
            who: vec![UNSET; cells * horizon],
            rest_from: vec![UNSET; cells],
            paths: vec![Vec::new(); n],
        }
    }

    /// Counts path `i`, and its rest on its goal (its last cell) from its arrival.
    fn add(&mut self, i: usize) {
        let path = &self.paths[i];
        for (t, &c) in path.iter().enumerate() {
            let k = t * self.cells + c as usize;
            self.count[k] += 1;
            self.who[k] = i as u32;
        }
        self.rest_from[path[path.len() - 1] as usize] = (path.len() - 1) as u32;
    }

    fn remove(&mut self, i: usize) {
        let path = &self.paths[i];
        for (t, &c) in path.iter().enumerate() {
            self.count[t * self.cells + c as usize] -= 1;
        }
        self.rest_from[path[path.len() - 1] as usize] = UNSET;
    }

    /// The other paths on `c` at `t` (a rest included).
    #[inline]
    fn vertex(&self, c: Cell, t: usize) -> u32 {
        let r = self.rest_from[c as usize];
        let resting = u32::from(r != UNSET && r as usize <= t);
        let moving = if t < self.horizon { u32::from(self.count[t * self.cells + c as usize]) } else { 0 };
        moving + resting
    }

    /// Whether a path moves `to -> from` between `t` and `t + 1` (a swap with `from -> to`).
    #[inline]
    fn swap(&self, from: Cell, to: Cell, t: usize) -> u32 {
        if t + 1 >= self.horizon {
            return 0;
        }
        let (a, b) = (t * self.cells + to as usize, (t + 1) * self.cells + from as usize);
        if self.count[a] == 0 || self.count[b] == 0 {
            return 0;
        }
        let k = self.who[a];
        let path = &self.paths[k as usize];
        u32::from(path.get(t) == Some(&to) && path.get(t + 1) == Some(&from))
    }

    /// Conflicts of path `i` with the others.
    fn conflicts(&self, i: usize) -> u64 {
        let path = &self.paths[i];
        let mut n = 0;
        for (t, &c) in path.iter().enumerate() {
            // Less itself (twice on its goal at the end: its step and its rest).
            n += u64::from(self.vertex(c, t)) - 1 - u64::from(t + 1 == path.len());
            if let Some(&d) = path.get(t + 1) {
                n += u64::from(d != c && self.swap(c, d, t) > 0);
            }
        }
        // Others passing the goal after the arrival.
        let goal = *path.last().expect("a path has its start");
        n + (path.len()..self.horizon).map(|t| u64::from(self.count[t * self.cells + goal as usize])).sum::<u64>()
    }
}

impl Spread {
    /// Plans the preferred paths (with `waits`, paths may wait; see the module documentation),
    /// or `None` where the space-time table would take more than
    /// `max_bytes` (or [`MAX_TABLE`] entries), for more than 65,535 agents, or where `late()`
    /// turns true in the first round (later rounds are skipped once it is).
    pub(crate) fn plan(
        grid: &Grid,
        tables: &[DistTable],
        starts: &[Cell],
        goals: &[Cell],
        waits: bool,
        max_bytes: Option<u64>,
        late: &dyn Fn() -> bool,
    ) -> Option<Spread> {
        let n = starts.len();
        let cells = grid.num_cells();
        let horizon = (0..n).map(|i| tables[i].dist(starts[i]) + MARGIN + 1).max().unwrap_or(1) as usize;
        let entries = cells.checked_mul(horizon)?;
        // (Per cell and time the table counts up to every agent in 16 bits.)
        if n > usize::from(u16::MAX) || entries > MAX_TABLE || max_bytes.is_some_and(|b| (entries * 6) as u64 > b) {
            return None;
        }
        let mut table = Table::new(cells, horizon, n);
        let mut dp = Programme::new(cells);
        let mut conflicts = Vec::new();
        for round in 0..ROUNDS {
            if round > 0 && late() {
                break;
            }
            for i in 0..n {
                if round == 0 && i % 64 == 63 && late() {
                    return None;
                }
                if round > 0 {
                    table.remove(i);
                }
                table.paths[i] = dp.choose(grid, &tables[i], starts[i], goals[i], waits, &table);
                table.add(i);
            }
            let total: u64 = (0..n).map(|i| table.conflicts(i)).sum();
            let done = conflicts.last().is_some_and(|&c| total >= c) || total == 0;
            conflicts.push(total);
            if done {
                break;
            }
        }
        let mut next = FxHashMap::default();
        for (i, path) in table.paths.iter().enumerate() {
            // A later visit's entry replaces an earlier one's: following them never loops.
            for w in path.windows(2) {
                if w[0] != w[1] {
                    next.insert(i as u64 * cells as u64 + u64::from(w[0]), w[1]);
                }
            }
            // Its last visit to its goal is its arrival to rest there.
            next.remove(&(i as u64 * cells as u64 + u64::from(goals[i])));
        }
        Some(Spread { next, cells: cells as u64, horizon, conflicts })
    }

    /// The generator calls the search may make with the spread's order before it finds its
    /// first solution: [`PATIENCE`] per step of the horizon.
    pub(crate) fn patience(&self) -> u64 {
        PATIENCE * self.horizon as u64
    }

    /// Agent `i`'s preferred next cell from `from`, if its path passes `from`.
    #[inline]
    pub(crate) fn next(&self, i: usize, from: Cell) -> Option<Cell> {
        self.next.get(&(i as u64 * self.cells + u64::from(from))).copied()
    }
}

/// One agent's programme: per time layer, the cells it can be on, each with its fewest
/// conflicts so far and where it came from.
struct Programme {
    /// Cell -> its index in the layer being built, valid where stamped with `stamp`.
    slot: Vec<(u32, u32)>,
    /// The layer being built, counted over every layer of every agent (so no slot is reset).
    stamp: u32,
    layers: Vec<Vec<(Cell, u32, u32)>>,
    /// Per time, the paths on the goal after it.
    passing: Vec<u64>,
}

impl Programme {
    fn new(cells: usize) -> Programme {
        Programme { slot: vec![(UNSET, 0); cells], stamp: 0, layers: Vec::new(), passing: Vec::new() }
    }

    /// The path of fewest conflicts, then fewest steps, within the margin.
    fn choose(
        &mut self,
        grid: &Grid,
        table: &DistTable,
        start: Cell,
        goal: Cell,
        waits: bool,
        board: &Table,
    ) -> Vec<Cell> {
        let limit = table.dist(start) + MARGIN;
        self.layers.clear();
        self.layers.push(vec![(start, 0, UNSET)]);
        // (conflicts, time, index in its layer) of the best arrival to rest on the goal.
        let mut best: Option<(u64, usize, usize)> = None;
        // Paths on the goal after each time, counted from the end.
        let passing = &mut self.passing;
        passing.clear();
        passing.resize(board.horizon + 1, 0);
        for t in (0..board.horizon).rev() {
            passing[t] = passing[t + 1] + u64::from(board.count[t * board.cells + goal as usize]);
        }
        for t in 0..=limit as usize {
            for (k, &(c, conf, _)) in self.layers[t].iter().enumerate() {
                if c == goal {
                    let total = u64::from(conf) + self.passing[(t + 1).min(board.horizon)];
                    if best.is_none_or(|b| total < b.0) {
                        best = Some((total, t, k));
                    }
                }
            }
            if t == limit as usize || best.is_some_and(|b| b.0 == 0) {
                break;
            }
            let mut layer = Vec::new();
            self.stamp += 1;
            let stamp = self.stamp;
            for (k, &(c, conf, _)) in self.layers[t].iter().enumerate() {
                // (Action 0 is the wait.)
                for &m in &grid.moves(c)[usize::from(!waits)..] {
                    if m == NO_CELL || t as u32 + 1 + table.dist(m) > limit {
                        continue;
                    }
                    let mut cost = conf + board.vertex(m, t + 1);
                    if m != c {
                        cost += board.swap(c, m, t);
                    }
                    let s = &mut self.slot[m as usize];
                    if s.0 != stamp {
                        *s = (stamp, layer.len() as u32);
                        layer.push((m, cost, k as u32));
                    } else if cost < layer[s.1 as usize].1 {
                        layer[s.1 as usize] = (m, cost, k as u32);
                    }
                }
            }
            self.layers.push(layer);
        }
        let (_, t, mut k) = best.expect("the goal is reachable in its distance");
        let mut path = vec![NO_CELL; t + 1];
        for tt in (0..=t).rev() {
            let (c, _, parent) = self.layers[tt][k];
            path[tt] = c;
            k = parent as usize;
        }
        path
    }
}

/// The preferred paths as an individual policy: an agent on its path answers its next cell;
/// elsewhere it answers no preference. Through [`super::order::PolicyOrder`] in free mode this
/// takes the first generation from each configuration only, and a stuck agent falls back to
/// the distance: a fixed preference at every generation stalled PIBT on 2 of 7 instances at
/// 300 agents on the 32 x 32 maps.
pub(super) struct SpreadPolicy(pub(super) Spread);

impl IndividualPolicy for SpreadPolicy {
    fn answer(&mut self, _agents: &[u32], config: &[Cell], ask: &[u32], out: &mut [Answer]) -> Result<()> {
        for (o, &i) in out.iter_mut().zip(ask) {
            *o = match self.0.next(i as usize, config[i as usize]) {
                Some(c) => Answer::Cell(c),
                None => Answer::Scores([0.0; 5]),
            };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::grid::Grid;
    use crate::instance::Instance;

    /// Agent `i`'s preferred path, followed from its start (waits left out).
    fn follow(s: &Spread, i: usize, start: Cell, goal: Cell) -> Vec<Cell> {
        let mut path = vec![start];
        while let Some(c) = s.next(i, *path.last().unwrap()) {
            path.push(c);
            assert!(path.len() < 1000, "the preferred moves loop");
        }
        assert_eq!(*path.last().unwrap(), goal);
        path
    }

    #[test]
    fn two_agents_head_on_in_a_wide_corridor_take_different_rows() {
        // Row 1 is both agents' shortest way; a spread sends one of them along row 0 or 2.
        let grid = Arc::new(Grid::from_ascii(&[".....", ".....", "....."]).unwrap());
        let inst = Instance::from_cells(grid.clone(), vec![5, 9], vec![9, 5]).unwrap();
        let tables = inst.dist_tables();
        let s = Spread::plan(&grid, &tables, inst.starts(), inst.goals(), false, None, &|| false).unwrap();
        assert_eq!(*s.conflicts.last().unwrap(), 0, "{:?}", s.conflicts);
        let a = follow(&s, 0, 5, 9);
        let b = follow(&s, 1, 9, 5);
        assert!(a.len() == 5 || b.len() == 5, "one agent keeps its shortest path");
        assert!(a.len() + b.len() <= 5 + 7, "the other detours by two steps");
        let middle = |p: &[Cell]| p[1..p.len() - 1].iter().all(|&c| (5..10).contains(&c));
        assert!(!(middle(&a) && middle(&b)), "both stayed on row 1");
    }

    #[test]
    fn a_crossing_is_dodged_without_waiting() {
        // Agent 1 crosses the centre at time 1 on its way down the middle column; agent 0 goes
        // along the middle row. A one-step wait would dodge it (three steps); without waits the
        // dodge takes two steps more than the distance: round the centre, or back and forth.
        let grid = Grid::from_ascii(&["...", "...", "..."]).unwrap();
        let inst = Instance::from_cells(Arc::new(grid.clone()), vec![3, 1], vec![5, 7]).unwrap();
        let tables = inst.dist_tables();
        let (cells, horizon) = (grid.num_cells(), 2 + MARGIN as usize + 1);
        let mut board = Table::new(cells, horizon, 2);
        board.paths[1] = vec![1, 4, 7];
        board.add(1);
        let path = Programme::new(cells).choose(&grid, &tables[0], 3, 5, false, &board);
        board.paths[0] = path.clone();
        board.add(0);
        assert_eq!(board.conflicts(0), 0, "{path:?}");
        assert_eq!(path.len(), 5, "{path:?}");
        assert!(path.windows(2).all(|w| w[0] != w[1]), "a wait: {path:?}");
        // Where paths may wait, it waits one step.
        board.remove(0);
        let path = Programme::new(cells).choose(&grid, &tables[0], 3, 5, true, &board);
        assert_eq!(path, vec![3, 3, 4, 5]);
    }

    #[test]
    fn preferred_paths_lead_to_the_goals_within_the_margin_and_repeat() {
        use crate::gen::{random_instance, random_map};
        use crate::rng::Rng;
        let mut rng = Rng::new(9);
        for k in 0..8 {
            let grid = Arc::new(random_map(16, 16, 0.2, &mut rng));
            let Ok(inst) = random_instance(grid.clone(), 30 + 5 * k, &mut rng) else { continue };
            let tables = inst.dist_tables();
            let s = Spread::plan(&grid, &tables, inst.starts(), inst.goals(), false, None, &|| false).unwrap();
            let again = Spread::plan(&grid, &tables, inst.starts(), inst.goals(), false, None, &|| false).unwrap();
            assert_eq!(s.next, again.next, "the same instance gives the same paths");
            assert!(s.conflicts.last() <= s.conflicts.first(), "re-planning added conflicts: {:?}", s.conflicts);
            for (i, table) in tables.iter().enumerate() {
                let (start, goal) = (inst.starts()[i], inst.goals()[i]);
                let path = follow(&s, i, start, goal);
                assert!(path.len() as u32 <= table.dist(start) + MARGIN + 1);
                for w in path.windows(2) {
                    assert!(grid.moves(w[0])[1..].contains(&w[1]), "{} -> {} is no move", w[0], w[1]);
                }
            }
        }
    }
}

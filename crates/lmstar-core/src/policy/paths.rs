//! `paths`: individual optimal paths chosen once, before the search, to meet each other least.
//!
//! `phi_i` breaks the ties between an agent's shortest moves by action order alone, so the
//! agents' individual paths may cross where other shortest paths would not. `paths` chooses, for
//! every agent, among all its shortest paths from its start, one that meets the fewest other
//! agents' chosen paths: a vertex conflict (the same cell at the same step, a parked agent's goal
//! included) or a swap, each counted once. The agents are taken in order, each against the
//! others' current paths (at first their `phi` paths), for [`ROUNDS`] rounds or until a round
//! changes nothing.
//!
//! One agent's choice is a small dynamic programme over its shortest-path DAG: a cell `v` at
//! distance `d` from the start is reached at step `d` on every shortest path, so the fewest
//! conflicts from `v` on depend on `v` alone. The policy it leaves is, per agent, the next cell
//! from every cell of that DAG (`phi` elsewhere): like `phi_i`, a fixed function of the agent's
//! own cell, so an uncoupled agent's moves never depend on where the others are. Every move is a
//! shortest move, so M*'s guarantees are untouched; ties go to the first move in action order, so
//! with no conflict to avoid `paths` is exactly `phi_i`.

use rustc_hash::FxHashMap;

use super::{is_shortest, StampMap, UNSET};
use crate::dist::{DistTable, UNREACHABLE};
use crate::grid::{Cell, Grid, NO_CELL};

/// Rounds of re-choosing every agent's path against the others' (fewer where a round changes
/// nothing).
pub(crate) const ROUNDS: usize = 3;

/// The per-agent next cells of `paths` (see the module documentation).
pub(crate) struct Paths {
    /// `(global agent, cell)` -> its next cell, where that is not `phi`'s.
    differs: FxHashMap<(u32, Cell), Cell>,
    /// Per cell: some agent's next cell there is not `phi`'s.
    marked: Vec<bool>,
}

/// One step of a chosen path: `agent` is on the cell at `step` and moves to `next` (its own cell
/// once parked on its goal, from `step` on).
#[derive(Clone, Copy)]
struct Visit {
    step: u32,
    agent: u32,
    next: Cell,
}

/// The agents' chosen paths, per cell, for counting conflicts.
struct Board {
    /// Per agent, its path `path[0..=T]` (`path[T]` its goal, where it then stays).
    paths: Vec<Vec<Cell>>,
    /// Per cell, the visits of the chosen paths (the parked agent's last one included).
    visits: Vec<Vec<Visit>>,
}

impl Board {
    fn add(&mut self, j: usize) {
        let path = &self.paths[j];
        for (t, &c) in path.iter().enumerate() {
            let next = path.get(t + 1).copied().unwrap_or(c);
            self.visits[c as usize].push(Visit { step: t as u32, agent: j as u32, next });
        }
    }

    fn remove(&mut self, j: usize) {
        for &c in &self.paths[j] {
            self.visits[c as usize].retain(|v| v.agent != j as u32);
        }
    }

    /// The other agents at `v` at step `t` (a parked one included).
    fn vertex(&self, v: Cell, t: u32) -> u32 {
        let parked = |x: &Visit| x.next == v && x.step < t;
        self.visits[v as usize].iter().filter(|x| x.step == t || parked(x)).count() as u32
    }

    /// The other agents moving `u -> v` between `t` and `t + 1` (a swap with `v -> u`).
    fn swap(&self, v: Cell, u: Cell, t: u32) -> u32 {
        self.visits[u as usize].iter().filter(|x| x.step == t && x.next == v && v != u).count() as u32
    }

    /// The other agents that pass `goal` after step `t` (an agent parked there from `t` would
    /// block them).
    fn passing(&self, goal: Cell, t: u32) -> u32 {
        self.visits[goal as usize].iter().filter(|x| x.step > t).count() as u32
    }
}

/// Scratch state of one agent's programme, sized to the grid.
struct Scratch {
    /// Cell -> the fewest conflicts from reaching it on (this agent's DAG).
    cost: StampMap,
    /// Cell -> its best next cell.
    best: StampMap,
    layers: Vec<Vec<Cell>>,
}

impl Paths {
    /// Chooses every agent's path (`tables[i]` and `starts[i]` per agent).
    pub(crate) fn plan(grid: &Grid, tables: &[DistTable], starts: &[Cell]) -> Paths {
        let n = starts.len();
        let cells = grid.num_cells();
        let mut scratch = Scratch { cost: StampMap::new(cells), best: StampMap::new(cells), layers: Vec::new() };
        let follow = |i: usize, scratch: Option<&Scratch>| {
            let mut path = vec![starts[i]];
            let mut c = starts[i];
            while tables[i].dist(c) != 0 && tables[i].dist(c) != UNREACHABLE {
                c = match scratch.map(|s| s.best.get(c)) {
                    Some(b) if b != UNSET => b,
                    _ => tables[i].phi(c),
                };
                path.push(c);
            }
            path
        };
        let mut board = Board { paths: (0..n).map(|i| follow(i, None)).collect(), visits: vec![Vec::new(); cells] };
        for j in 0..n {
            board.add(j);
        }
        // Per agent, its DAG cells whose best next cell is not `phi`'s (from its last choice).
        let mut differs: Vec<Vec<(Cell, Cell)>> = vec![Vec::new(); n];
        for _ in 0..ROUNDS {
            let mut changed = false;
            for i in 0..n {
                board.remove(i);
                choose(grid, &tables[i], starts[i], &board, &mut scratch);
                differs[i].clear();
                for &v in scratch.layers.iter().flatten() {
                    let b = scratch.best.get(v);
                    if b != UNSET && b != tables[i].phi(v) {
                        differs[i].push((v, b));
                    }
                }
                let path = follow(i, Some(&scratch));
                changed |= path != board.paths[i];
                board.paths[i] = path;
                board.add(i);
            }
            if !changed {
                break;
            }
        }
        let mut paths = Paths { differs: FxHashMap::default(), marked: vec![false; cells] };
        for (i, d) in differs.iter().enumerate() {
            for &(v, b) in d {
                paths.differs.insert((i as u32, v), b);
                paths.marked[v as usize] = true;
            }
        }
        paths
    }

    /// The next cell of global agent `i` from `from`.
    #[inline]
    pub(crate) fn next(&self, tables: &[DistTable], i: usize, from: Cell) -> Cell {
        if self.marked[from as usize] {
            if let Some(&b) = self.differs.get(&(i as u32, from)) {
                return b;
            }
        }
        tables[i].phi(from)
    }
}

/// The programme of one agent: per cell of its shortest-path DAG from `start` (into
/// `scratch.layers`), the next cell on a shortest path from it that meets the fewest other agents
/// on `board` (into `scratch.best`; unset on the goal).
fn choose(grid: &Grid, table: &DistTable, start: Cell, board: &Board, scratch: &mut Scratch) {
    let total = table.dist(start);
    scratch.cost.clear();
    scratch.best.clear();
    scratch.layers.clear();
    if total == 0 || total == UNREACHABLE {
        return;
    }
    // layers[t]: the cells at step t of some shortest path (distance total - t from the goal);
    // `cost` marks the cells seen so far.
    scratch.layers.push(vec![start]);
    for t in 0..total as usize {
        let mut layer = Vec::new();
        for &v in &scratch.layers[t] {
            for &u in &grid.moves(v)[1..] {
                if u != NO_CELL && is_shortest(table, v, u) && scratch.cost.get(u) == UNSET {
                    scratch.cost.set(u, 0);
                    layer.push(u);
                }
            }
        }
        scratch.layers.push(layer);
    }
    let goal = table.goal();
    scratch.cost.set(goal, board.vertex(goal, total) + board.passing(goal, total));
    for t in (0..total).rev() {
        for k in 0..scratch.layers[t as usize].len() {
            let v = scratch.layers[t as usize][k];
            let mut best: Option<(u32, Cell)> = None;
            for &u in &grid.moves(v)[1..] {
                if u != NO_CELL && is_shortest(table, v, u) {
                    let c = scratch.cost.get(u) + board.swap(v, u, t);
                    if best.is_none_or(|(b, _)| c < b) {
                        best = Some((c, u));
                    }
                }
            }
            let (c, u) = best.expect("a cell of the DAG off the goal has a shortest move");
            scratch.cost.set(v, c + board.vertex(v, t));
            scratch.best.set(v, u);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 x 5 map with a wall in the middle row's centre: two shortest paths from the top-left
    /// corner to the bottom-right one, over the top row or down the left column and along the
    /// bottom row.
    fn ring() -> Grid {
        let free = (0..15).map(|c| !matches!(c, 6..=8)).collect();
        Grid::new(3, 5, free).unwrap()
    }

    fn path(grid: &Grid, tables: &[DistTable], paths: &Paths, i: usize, mut c: Cell) -> Vec<Cell> {
        let mut out = vec![c];
        while tables[i].dist(c) > 0 {
            c = paths.next(tables, i, c);
            assert!(is_shortest(&tables[i], *out.last().unwrap(), c) && grid.is_free(c));
            out.push(c);
        }
        out
    }

    #[test]
    fn alone_it_is_phi() {
        let grid = ring();
        let tables = [DistTable::new(&grid, 14)];
        let paths = Paths::plan(&grid, &tables, &[0]);
        for from in (0..15).filter(|&c| grid.is_free(c)) {
            assert_eq!(paths.next(&tables, 0, from), tables[0].phi(from), "from {from}");
        }
    }

    #[test]
    fn it_leaves_a_path_another_agent_blocks() {
        // Agent 1 goes from (2, 3) to its goal (2, 1), where it parks at step 2: `phi` (down the
        // left column first) would meet it there. `paths` goes along the top row.
        let grid = ring();
        let tables = [DistTable::new(&grid, 14), DistTable::new(&grid, 11)];
        assert_eq!(tables[0].phi(0), 5);
        let paths = Paths::plan(&grid, &tables, &[0, 13]);
        assert_eq!(path(&grid, &tables, &paths, 0, 0), vec![0, 1, 2, 3, 4, 9, 14]);
        assert_eq!(path(&grid, &tables, &paths, 1, 13), vec![13, 12, 11]);
    }

    #[test]
    fn it_avoids_swaps() {
        // Agent 1 goes from (2, 3) to (2, 0): on the bottom row it would swap with agent 0 going
        // down the left column and along the bottom row.
        let grid = ring();
        let tables = [DistTable::new(&grid, 14), DistTable::new(&grid, 10)];
        let paths = Paths::plan(&grid, &tables, &[0, 13]);
        let (p0, p1) = (path(&grid, &tables, &paths, 0, 0), path(&grid, &tables, &paths, 1, 13));
        let meets = (0..p0.len().max(p1.len())).any(|t| {
            let at = |p: &Vec<Cell>, t: usize| p[t.min(p.len() - 1)];
            at(&p0, t) == at(&p1, t) || (t > 0 && at(&p0, t) == at(&p1, t - 1) && at(&p1, t) == at(&p0, t - 1))
        });
        assert!(!meets, "{p0:?} {p1:?}");
    }

    /// Pairwise conflicts of full paths, counted independently of `Board`: the same cell at the
    /// same step (an agent stays on its goal after its path ends) or a swap.
    fn conflicts(paths: &[Vec<Cell>]) -> usize {
        let at = |p: &Vec<Cell>, t: usize| p[t.min(p.len() - 1)];
        let horizon = paths.iter().map(|p| p.len()).max().unwrap_or(0);
        let mut n = 0;
        for a in 0..paths.len() {
            for b in a + 1..paths.len() {
                for t in 0..horizon {
                    let (pa, pb) = (&paths[a], &paths[b]);
                    n += usize::from(at(pa, t) == at(pb, t));
                    n += usize::from(t > 0 && at(pa, t) == at(pb, t - 1) && at(pb, t) == at(pa, t - 1));
                }
            }
        }
        n
    }

    #[test]
    fn the_chosen_paths_meet_no_more_than_phis_and_are_shortest() {
        // Each re-choice is a best response on pairwise conflicts, so the total cannot grow.
        let mut fewer = 0;
        for seed in 0..40 {
            let mut rng = crate::rng::Rng::new(seed);
            let grid = std::sync::Arc::new(crate::gen::random_map(10, 10, 0.15, &mut rng));
            let inst = crate::gen::random_instance(grid.clone(), 8, &mut rng).unwrap();
            let tables = inst.dist_tables();
            let paths = Paths::plan(&grid, &tables, inst.starts());
            let mut chosen = Vec::new();
            let mut phi = Vec::new();
            for i in 0..inst.num_agents() {
                chosen.push(path(&grid, &tables, &paths, i, inst.starts()[i]));
                let mut p = vec![inst.starts()[i]];
                while tables[i].dist(*p.last().unwrap()) > 0 {
                    p.push(tables[i].phi(*p.last().unwrap()));
                }
                assert_eq!(p.len(), chosen[i].len(), "seed {seed} agent {i}: not a shortest path");
                phi.push(p);
            }
            let (c, p) = (conflicts(&chosen), conflicts(&phi));
            assert!(c <= p, "seed {seed}: {c} conflicts against phi's {p}");
            fewer += usize::from(c < p);
        }
        assert!(fewer >= 10, "fewer conflicts than phi on only {fewer} of 40 instances");
    }
}

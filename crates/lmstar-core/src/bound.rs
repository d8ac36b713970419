//! A lower bound on the optimal sum of loss above the sum of the agents' distances: the
//! **pairwise bound**, the certificate behind an anytime run's proven bound.
//!
//! For two agents `i` and `j`, let `OPT(i, j)` be the optimal sum of loss of the instance with
//! those two agents alone. The optimal joint plan, restricted to `i` and `j`, is a plan for that
//! two-agent instance (the other agents only take cells away), and the sum of loss adds up over
//! the agents, so the plan's cost for `i` and `j` is at least `OPT(i, j)`. Over a set of
//! disjoint pairs (a matching), every other agent costing at least its distance:
//!
//! ```text
//! C* >= sum of d_k over all agents + sum over the matched pairs of (OPT(i, j) - d_i - d_j)
//! ```
//!
//! Only pairs whose `phi_i` paths meet (a vertex or a swap at some step, an agent resting on its
//! goal included) can have `OPT(i, j) > d_i + d_j`; each is solved to optimality by ODrM\* at
//! inflation 1 within a node limit and the deadline (a pair not solved in time adds nothing, and
//! the bound stays valid). The matching is greedy by the gain, largest first (any matching gives a
//! valid bound).

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::Cell;
use crate::instance::Instance;
use crate::mstar::{solve_with_tables, PlannerKind, SolveOptions, Status};
use crate::policy::{StampMap, UNSET};

/// Nodes a pair's search may generate before it is given up (a pair that needs more adds nothing).
pub const PAIR_NODE_LIMIT: u64 = 200_000;

/// The pairwise bound and how it was reached.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LowerBound {
    /// The bound on the optimal sum of loss (at least the sum of the agents' distances).
    pub value: u64,
    /// The sum of the agents' distances (the bound without pairs).
    pub soc_lb: u64,
    /// Pairs whose `phi_i` paths meet (the candidates).
    pub candidates: u64,
    /// Candidates solved to optimality.
    pub solved: u64,
    /// Pairs in the matching with a positive gain.
    pub matched: u64,
    /// Whether every candidate was solved (`false`: the deadline or a node limit cut it short).
    pub complete: bool,
    /// Whether some pair cannot reach its goals together: then the instance has no plan at all.
    pub infeasible: bool,
}

/// The agents' `phi_i` paths, each to its goal (where it then stays).
fn phi_paths(instance: &Instance, tables: &[DistTable]) -> Vec<Vec<Cell>> {
    instance
        .starts()
        .iter()
        .zip(tables)
        .map(|(&s, t)| {
            let mut path = vec![s];
            let mut c = s;
            while t.dist(c) > 0 {
                c = t.phi(c);
                path.push(c);
            }
            path
        })
        .collect()
}

/// Per step, the agents on each cell: the first one per cell, and a chain through the others.
struct Occupancy {
    first: StampMap,
    then: Vec<u32>,
}

impl Occupancy {
    fn fill(&mut self, cells: impl Iterator<Item = Cell>) {
        self.first.clear();
        for (i, c) in cells.enumerate() {
            self.then[i] = self.first.get(c);
            self.first.set(c, i as u32);
        }
    }
    fn on(&self, c: Cell) -> impl Iterator<Item = usize> + '_ {
        std::iter::successors(Some(self.first.get(c)), |&k| (k != UNSET).then(|| self.then[k as usize]))
            .take_while(|&k| k != UNSET)
            .map(|k| k as usize)
    }
}

/// The pairs `(i, j)`, `i < j`, whose paths meet: the same cell at the same step or a swap, each
/// agent staying on its last cell after its path ends. One pass per step over the agents on
/// each cell at that step and the next (`cells` cells in the map).
fn meeting_pairs(paths: &[Vec<Cell>], cells: usize) -> Vec<(usize, usize)> {
    let at = |p: &Vec<Cell>, t: usize| p[t.min(p.len() - 1)];
    let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
    let empty = || Occupancy { first: StampMap::new(cells), then: vec![UNSET; paths.len()] };
    let (mut now, mut next) = (empty(), empty());
    let mut pairs = Vec::new();
    now.fill(paths.iter().map(|p| at(p, 0)));
    for t in 0..horizon {
        next.fill(paths.iter().map(|p| at(p, t + 1)));
        for (i, p) in paths.iter().enumerate() {
            let c = at(p, t + 1);
            // The same cell at step t + 1 (each pair once, from its later agent).
            pairs.extend(next.on(c).filter(|&k| k < i).map(|k| (k, i)));
            // A swap: an agent on i's next cell now moves onto i's cell.
            let back = at(p, t);
            pairs.extend(now.on(c).filter(|&k| k != i && at(&paths[k], t + 1) == back).map(|k| (k.min(i), k.max(i))));
        }
        std::mem::swap(&mut now, &mut next);
    }
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// The pairwise bound of `instance` (see the module documentation), computing pairs until
/// `deadline` (`None`: all of them) or `cancel` is set. `tables[i]` leads to agent `i`'s goal.
///
/// # Errors
/// What a pair's search reports other than a limit (it does not fail on valid input).
pub fn pairwise_lower_bound(
    instance: &Instance,
    tables: &[DistTable],
    deadline: Option<Instant>,
    cancel: Option<Arc<AtomicBool>>,
) -> Result<LowerBound> {
    let d: Vec<u64> = instance.starts().iter().zip(tables).map(|(&s, t)| u64::from(t.dist(s))).collect();
    let soc_lb: u64 = d.iter().sum();
    let pairs = meeting_pairs(&phi_paths(instance, tables), instance.grid().num_cells());
    let mut gains: Vec<(u64, usize, usize)> = Vec::new();
    let mut solved = 0;
    let mut complete = true;
    let mut infeasible = false;
    for &(i, j) in &pairs {
        let left = match deadline {
            Some(end) => match end.checked_duration_since(Instant::now()) {
                Some(left) if !left.is_zero() => Some(left),
                _ => {
                    complete = false;
                    break;
                }
            },
            None => None,
        };
        let pair = Instance::from_cells(
            instance.grid_arc().clone(),
            vec![instance.starts()[i], instance.starts()[j]],
            vec![instance.goals()[i], instance.goals()[j]],
        )?;
        let opts = SolveOptions {
            planner: PlannerKind::ODRMStar,
            inflation: 1.0,
            time_limit: left.map(|l| l.max(Duration::from_micros(1))),
            node_limit: Some(PAIR_NODE_LIMIT),
            cancel: cancel.clone(),
            ..SolveOptions::default()
        };
        let out = solve_with_tables(&pair, &[tables[i].clone(), tables[j].clone()], &opts, None)?;
        match (out.status, out.search_cost) {
            (Status::Solved, Some(cost)) => {
                solved += 1;
                let gain = cost.saturating_sub(d[i] + d[j]);
                if gain > 0 {
                    gains.push((gain, i, j));
                }
            }
            // Two agents that cannot both arrive: the whole instance has no plan (any bound holds).
            (Status::Infeasible, _) => {
                solved += 1;
                infeasible = true;
            }
            _ => complete = false,
        }
    }
    gains.sort_by(|a, b| b.0.cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; instance.num_agents()];
    let (mut value, mut matched) = (soc_lb, 0);
    for (gain, i, j) in gains {
        if !used[i] && !used[j] {
            used[i] = true;
            used[j] = true;
            value += gain;
            matched += 1;
        }
    }
    Ok(LowerBound { value, soc_lb, candidates: pairs.len() as u64, solved, matched, complete, infeasible })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Every pair against every step: the reference for [`meeting_pairs`].
    fn meeting_pairs_brute(paths: &[Vec<Cell>]) -> Vec<(usize, usize)> {
        let at = |p: &Vec<Cell>, t: usize| p[t.min(p.len() - 1)];
        let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
        let mut pairs = Vec::new();
        for i in 0..paths.len() {
            for j in i + 1..paths.len() {
                let (a, b) = (&paths[i], &paths[j]);
                if (0..horizon).any(|t| at(a, t) == at(b, t) || (at(a, t) == at(b, t + 1) && at(a, t + 1) == at(b, t)))
                {
                    pairs.push((i, j));
                }
            }
        }
        pairs
    }

    #[test]
    fn meeting_pairs_match_the_all_pairs_check_on_random_walks() {
        let mut rng = Rng::new(3);
        for _ in 0..300 {
            let cells = 2 + (rng.next_u64() % 8) as u32;
            let n = 1 + (rng.next_u64() % 6) as usize;
            // Distinct starts, then random steps between neighbouring cells of a line.
            let mut starts: Vec<Cell> = (0..cells).collect();
            rng.shuffle(&mut starts);
            let paths: Vec<Vec<Cell>> = starts[..n.min(cells as usize)]
                .iter()
                .map(|&s| {
                    let len = 1 + (rng.next_u64() % 6) as usize;
                    let mut p = vec![s];
                    for _ in 1..len {
                        let c = *p.last().unwrap();
                        let step = match rng.next_u64() % 3 {
                            0 if c > 0 => c - 1,
                            1 if c + 1 < cells => c + 1,
                            _ => c,
                        };
                        p.push(step);
                    }
                    p
                })
                .collect();
            assert_eq!(meeting_pairs(&paths, cells as usize), meeting_pairs_brute(&paths), "{paths:?}");
        }
    }
}

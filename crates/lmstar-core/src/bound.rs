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
//!
//! **Groups.** The same argument holds for any disjoint groups of agents: `C* >= soc_lb + sum
//! over the groups of (OPT(G) - sum of d_k over G)`, and a group's gain is at least that of any
//! matching inside it (the group's optimal plan, restricted to each pair, is a plan for the
//! pair). So while time remains the matched pairs grow: a group takes in an agent whose `phi_i`
//! path meets one of its members (with that agent's own group, if it has one) when the union,
//! solved by ODrM\* at inflation 1, gains more than the two did apart, up to [`MAX_GROUP`]
//! agents. The bound rises with the time it is given and is valid whenever it stops.

use std::collections::HashMap;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::dist::DistTable;
use crate::error::Result;
use crate::grid::Cell;
use crate::instance::Instance;
use crate::mstar::{solve_with_tables, PlannerKind, SolveOptions, Status};
use crate::policy::{StampMap, UNSET};

/// Nodes a pair's or a group's search may generate before it is given up (one that needs more
/// adds nothing).
pub const PAIR_NODE_LIMIT: u64 = 200_000;
/// Nodes a union's search may generate while the groups grow: many small unions before a few
/// large ones (with a deadline, the unions cut short are tried again at ten times it while time
/// remains, up to [`PAIR_NODE_LIMIT`]).
pub const GROUP_NODE_LIMIT: u64 = 20_000;
/// Agents in a group at most.
pub const MAX_GROUP: usize = 6;
/// Without a deadline, unions tried per agent at most when growing the groups.
const UNIONS_PER_AGENT: usize = 4;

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
    /// The bound from the matched pairs alone, before they grew into groups.
    pub pairs_value: u64,
    /// Groups of three or more agents in the bound.
    pub groups: u64,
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
        match optimum(instance, tables, &[i, j], deadline, &cancel, PAIR_NODE_LIMIT)? {
            Optimum::Cost(cost) => {
                solved += 1;
                let gain = cost.saturating_sub(d[i] + d[j]);
                if gain > 0 {
                    gains.push((gain, i, j));
                }
            }
            // Two agents that cannot both arrive: the whole instance has no plan (any bound holds).
            Optimum::Infeasible => {
                solved += 1;
                infeasible = true;
            }
            Optimum::Unknown { late } => {
                complete = false;
                if late {
                    break;
                }
            }
        }
    }
    gains.sort_by(|a, b| b.0.cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; instance.num_agents()];
    let (mut value, mut matched) = (soc_lb, 0);
    let mut groups = Vec::new();
    for (gain, i, j) in gains {
        if !used[i] && !used[j] {
            used[i] = true;
            used[j] = true;
            value += gain;
            matched += 1;
            groups.push((vec![i, j], gain));
        }
    }
    let pairs_value = value;
    if !infeasible {
        let limit = deadline.is_none().then_some(UNIONS_PER_AGENT * instance.num_agents());
        value += grow(instance, tables, &d, &pairs, &mut groups, deadline, &cancel, limit)?;
    }
    let groups = groups.iter().filter(|g| g.0.len() > 2).count() as u64;
    Ok(LowerBound {
        value,
        soc_lb,
        candidates: pairs.len() as u64,
        solved,
        matched,
        pairs_value,
        groups,
        complete,
        infeasible,
    })
}

/// What one group's search found.
enum Optimum {
    Cost(u64),
    Infeasible,
    /// Not solved: a limit, or the deadline or a cancel (`late`).
    Unknown {
        late: bool,
    },
}

/// The optimal sum of loss of `agents` alone (ODrM\* at inflation 1), within the node limit and
/// `deadline`.
fn optimum(
    instance: &Instance,
    tables: &[DistTable],
    agents: &[usize],
    deadline: Option<Instant>,
    cancel: &Option<Arc<AtomicBool>>,
    node_limit: u64,
) -> Result<Optimum> {
    let left = match deadline {
        Some(end) => match end.checked_duration_since(Instant::now()) {
            Some(left) if !left.is_zero() => Some(left),
            _ => return Ok(Optimum::Unknown { late: true }),
        },
        None => None,
    };
    let cancelled = || cancel.as_ref().is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
    if cancelled() {
        return Ok(Optimum::Unknown { late: true });
    }
    let sub = Instance::from_cells(
        instance.grid_arc().clone(),
        agents.iter().map(|&k| instance.starts()[k]).collect(),
        agents.iter().map(|&k| instance.goals()[k]).collect(),
    )?;
    let opts = SolveOptions {
        planner: PlannerKind::ODRMStar,
        inflation: 1.0,
        time_limit: left.map(|l| l.max(Duration::from_micros(1))),
        node_limit: Some(node_limit),
        cancel: cancel.clone(),
        ..SolveOptions::default()
    };
    let sub_tables: Vec<DistTable> = agents.iter().map(|&k| tables[k].clone()).collect();
    let out = solve_with_tables(&sub, &sub_tables, &opts, None)?;
    Ok(match (out.status, out.search_cost) {
        (Status::Solved, Some(cost)) => Optimum::Cost(cost),
        (Status::Infeasible, _) => Optimum::Infeasible,
        (Status::Timeout, _) => Optimum::Unknown { late: true },
        _ => Optimum::Unknown { late: cancelled() },
    })
}

/// Grows `groups` (agents, gain) as the module documentation says, until a pass over them gains
/// nothing, the deadline or a cancel, or `limit` unions tried; returns the gain added.
#[allow(clippy::too_many_arguments)]
fn grow(
    instance: &Instance,
    tables: &[DistTable],
    d: &[u64],
    pairs: &[(usize, usize)],
    groups: &mut [(Vec<usize>, u64)],
    deadline: Option<Instant>,
    cancel: &Option<Arc<AtomicBool>>,
    limit: Option<usize>,
) -> Result<u64> {
    let n = instance.num_agents();
    let mut meets = vec![Vec::new(); n];
    for &(i, j) in pairs {
        meets[i].push(j);
        meets[j].push(i);
    }
    const NONE: usize = usize::MAX;
    let mut group_of = vec![NONE; n];
    for (g, (agents, _)) in groups.iter().enumerate() {
        for &k in agents {
            group_of[k] = g;
        }
    }
    // Unions tried, and whether the search settled them (solved, or infeasible).
    let mut tried: HashMap<Vec<usize>, bool> = HashMap::new();
    let mut added = 0;
    // With a deadline, the unions a pass left at the node limit are tried again at ten times it.
    let mut node_limit = GROUP_NODE_LIMIT;
    loop {
        let mut grew = false;
        let mut cut = false;
        // The largest gains first (ties: the group found first).
        let mut order: Vec<usize> = (0..groups.len()).filter(|&g| !groups[g].0.is_empty()).collect();
        order.sort_by_key(|&g| std::cmp::Reverse(groups[g].1));
        for g in order {
            if groups[g].0.is_empty() {
                continue; // merged into another
            }
            let mut others: Vec<usize> = groups[g].0.iter().flat_map(|&a| meets[a].iter().copied()).collect();
            // Single agents before groups (smaller unions solve sooner), then by index.
            others.sort_unstable_by_key(|&k| (group_of[k] != NONE, k));
            others.dedup();
            for k in others {
                if group_of[k] == g {
                    continue;
                }
                let other = group_of[k];
                let mut union = groups[g].0.clone();
                match other {
                    NONE => union.push(k),
                    o => union.extend_from_slice(&groups[o].0),
                }
                if union.len() > MAX_GROUP {
                    continue;
                }
                union.sort_unstable();
                match tried.get(&union) {
                    Some(true) => continue,
                    Some(false) if node_limit == GROUP_NODE_LIMIT => continue,
                    _ => {}
                }
                if limit.is_some_and(|l| tried.len() >= l) {
                    return Ok(added);
                }
                let before = groups[g].1 + if other == NONE { 0 } else { groups[other].1 };
                let found = optimum(instance, tables, &union, deadline, cancel, node_limit)?;
                tried.insert(union.clone(), !matches!(found, Optimum::Unknown { .. }));
                match found {
                    Optimum::Cost(cost) => {
                        let gain = cost.saturating_sub(union.iter().map(|&a| d[a]).sum());
                        if gain > before {
                            added += gain - before;
                            if other != NONE {
                                groups[other] = (Vec::new(), 0);
                            }
                            for &a in &union {
                                group_of[a] = g;
                            }
                            groups[g] = (union, gain);
                            grew = true;
                            break; // its members changed: their neighbours next pass
                        }
                    }
                    // (Only a pair proves the instance infeasible in the result; any bound holds.)
                    Optimum::Infeasible => return Ok(added),
                    Optimum::Unknown { late: true } => return Ok(added),
                    Optimum::Unknown { late: false } => cut = true,
                }
            }
        }
        if !grew {
            if !cut || deadline.is_none() || node_limit >= PAIR_NODE_LIMIT {
                return Ok(added);
            }
            node_limit *= 10;
        }
    }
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

//! Sub-planners of the recursive variants (rM*, ODrM*): the optimal joint policy of a
//! collision-set group, computed by a planner of its own keyed by the group's global agent ids,
//! with its solved paths cached in its nodes.

use super::search::{step_cost, Ctx, Planner, QueryEnd, SResult};
use super::store::{CACHED, DEAD_END, INTERMEDIATE, NONE};
use crate::grid::Cell;

impl Ctx<'_, '_> {
    /// After an exact (eps = 1) query from `root` whose optimal cost is now cached, raises the
    /// heuristic of every node expanded in it to `cost(root) - g(s)`. That stays admissible:
    /// `cost(root) <= g*(s) + h*(s) <= g(s) + h*(s)`. Later queries of the same sub-planner, which
    /// start from nearby configurations, then expand far fewer nodes (as in real-time adaptive A*).
    /// Runs only with [`super::SolveOptions::learn_heuristic`].
    fn learn_heuristic(&mut self, sp: &mut Planner, root: u32) {
        let total = sp.store.nodes[root].cache_cost;
        for &s in &sp.expanded_log {
            let node = &mut sp.store.nodes[s];
            if node.epoch == sp.epoch && node.g <= total {
                node.h = node.h.max(total - node.g);
            }
        }
    }

    /// The standard nodes from the query's root to `end`, into `path`.
    pub(super) fn path_to(p: &Planner, end: u32, path: &mut Vec<u32>) {
        path.clear();
        let mut x = end;
        while x != NONE {
            let node = &p.store.nodes[x];
            if !node.has(INTERMEDIATE) {
                path.push(x);
            }
            x = node.parent;
        }
        path.reverse();
    }

    /// The next joint step of the group `global` (ascending global ids) from `cfg` along its
    /// sub-problem's optimal policy, into `step`; `false` if the group cannot reach its goals
    /// from there.
    pub(super) fn sub_policy(&mut self, global: &[u32], cfg: &[Cell], step: &mut Vec<Cell>) -> SResult<bool> {
        let pid = match self.planner_index.get(global) {
            Some(&pid) => pid,
            None => {
                let pid = self.planners.len();
                self.planners.push(Some(Box::new(Planner::new(global.to_vec(), self.goals, false, false))));
                self.planner_index.insert(global.to_vec(), pid);
                self.stats.subplanners += 1;
                pid
            }
        };
        let mut sp = self.planners[pid].take().expect("a sub-planner is never queried while it runs");
        let r = self.sub_query(&mut sp, cfg, step);
        self.planners[pid] = Some(sp);
        r
    }

    /// One query of the sub-planner `sp` from `cfg`, answered from its cache when it can be.
    fn sub_query(&mut self, sp: &mut Planner, cfg: &[Cell], step: &mut Vec<Cell>) -> SResult<bool> {
        if let Some(id) = sp.store.find(cfg) {
            let node = &sp.store.nodes[id];
            if node.has(CACHED) {
                step.clear();
                step.extend_from_slice(sp.store.config(node.cache_next));
                return Ok(true);
            }
            if node.has(DEAD_END) {
                return Ok(false);
            }
        }
        let end = match self.search(sp, cfg)? {
            QueryEnd::Exhausted => {
                if let Some(id) = sp.store.find(cfg) {
                    sp.store.nodes[id].flags |= DEAD_END;
                }
                return Ok(false);
            }
            QueryEnd::Goal(end) => {
                let node = &mut sp.store.nodes[end];
                node.flags |= CACHED;
                node.cache_next = end;
                node.cache_cost = 0;
                end
            }
            QueryEnd::Cached(end) => end,
        };
        // Cached costs are summed from the path's own steps (not from g, which may be stale
        // for nodes whose parent improved after they were reached).
        let mut path = std::mem::take(&mut self.path);
        Self::path_to(sp, end, &mut path);
        let mut to_go = sp.store.nodes[end].cache_cost;
        for w in path.windows(2).rev() {
            let cost: u32 = {
                let (x, y) = (sp.store.config(w[0]), sp.store.config(w[1]));
                (0..x.len()).map(|j| step_cost(x[j], y[j], sp.goal[j])).sum()
            };
            to_go += cost;
            let node = &mut sp.store.nodes[w[0]];
            node.flags |= CACHED;
            node.cache_next = w[1];
            node.cache_cost = to_go;
        }
        let root = path[0];
        self.path = path;
        if self.learn {
            self.learn_heuristic(sp, root);
        }
        step.clear();
        step.extend_from_slice(sp.store.config(sp.store.nodes[root].cache_next));
        Ok(true)
    }
}

//! The node store of one (sub)planner: joint configurations in one flat arena, a hash index
//! over them, per-node search data and the back-propagation edges.
//!
//! A node is a joint configuration of the planner's agents. Operator-decomposition
//! intermediate nodes keep, for every agent that already moved in the current step, the flag
//! [`MOVED`] and the action taken (bits 28..31) above the cell index, so the key also says
//! where the moved agents came from.

use hashbrown::HashTable;
use rustc_hash::FxHasher;
use std::hash::Hasher;

use super::cset::CsetId;
use crate::grid::Cell;

/// "No node" / "no value".
pub(crate) const NONE: u32 = u32::MAX;
/// Infinite cost.
pub(crate) const INF: u32 = u32::MAX;
/// OD flag: the agent has been assigned its move in the current step.
pub(crate) const MOVED: u32 = 1 << 31;
/// OD: the assigned action is stored at bits 28..31.
pub(crate) const ACTION_SHIFT: u32 = 28;
/// Mask of the cell index in an encoded entry.
pub(crate) const CELL_MASK: u32 = (1 << 28) - 1;

/// Node flag: has a valid entry in the open list.
pub(crate) const IN_OPEN: u8 = 1;
/// Node flag: an OD intermediate node.
pub(crate) const INTERMEDIATE: u8 = 2;
/// Node flag: lies on a cached path to the goal (`cache_next`, `cache_cost` are valid).
pub(crate) const CACHED: u8 = 4;
/// Node flag: proven to have no path to the goal (sub-planner roots).
pub(crate) const DEAD_END: u8 = 8;

/// Per-node data. `g`, `parent` and `IN_OPEN` are only meaningful when `epoch` equals the
/// planner's current query; everything else (collision set, back-propagation edges, cache)
/// does not depend on where a query starts and is kept across queries.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Node {
    pub g: u32,
    pub h: u32,
    pub parent: u32,
    pub cset: CsetId,
    pub bp_head: u32,
    pub epoch: u32,
    pub cache_next: u32,
    pub cache_cost: u32,
    pub flags: u8,
}

impl Node {
    pub(crate) fn new(h: u32, cset: CsetId, intermediate: bool) -> Node {
        Node {
            g: INF,
            h,
            parent: NONE,
            cset,
            bp_head: NONE,
            epoch: 0,
            cache_next: NONE,
            cache_cost: 0,
            flags: if intermediate { INTERMEDIATE } else { 0 },
        }
    }
    #[inline]
    pub(crate) fn has(&self, flag: u8) -> bool {
        self.flags & flag != 0
    }
}

/// Nodes of one planner.
pub(crate) struct Store {
    width: usize,
    configs: Vec<Cell>,
    pub nodes: Vec<Node>,
    index: HashTable<u32>,
    /// Back-propagation edges: `(predecessor, next edge of the same node)`.
    edges: Vec<(u32, u32)>,
}

#[inline]
fn hash_config(c: &[Cell]) -> u64 {
    let mut h = FxHasher::default();
    for &x in c {
        h.write_u32(x);
    }
    h.finish()
}

impl Store {
    pub(crate) fn new(width: usize) -> Store {
        Store { width, configs: Vec::new(), nodes: Vec::new(), index: HashTable::new(), edges: Vec::new() }
    }

    /// The (encoded) configuration of node `id`.
    #[inline]
    pub(crate) fn config(&self, id: u32) -> &[Cell] {
        let s = id as usize * self.width;
        &self.configs[s..s + self.width]
    }

    /// The node with this configuration, if it exists.
    pub(crate) fn find(&self, cfg: &[Cell]) -> Option<u32> {
        let (configs, w) = (&self.configs, self.width);
        self.index
            .find(hash_config(cfg), |&id| &configs[id as usize * w..(id as usize + 1) * w] == cfg)
            .copied()
    }

    /// The node with this configuration, created by `make` if new; `true` when created.
    pub(crate) fn find_or_insert(&mut self, cfg: &[Cell], make: impl FnOnce() -> Node) -> (u32, bool) {
        let hash = hash_config(cfg);
        let (configs, w) = (&self.configs, self.width);
        if let Some(&id) = self.index.find(hash, |&id| &configs[id as usize * w..(id as usize + 1) * w] == cfg) {
            return (id, false);
        }
        let id = self.nodes.len() as u32;
        self.configs.extend_from_slice(cfg);
        self.nodes.push(make());
        let configs = &self.configs;
        self.index.insert_unique(hash, id, |&i| hash_config(&configs[i as usize * w..(i as usize + 1) * w]));
        (id, true)
    }

    /// Records `pred` in the back-propagation set of `node` (once).
    pub(crate) fn add_edge(&mut self, node: u32, pred: u32) {
        let mut e = self.nodes[node as usize].bp_head;
        while e != NONE {
            let (p, next) = self.edges[e as usize];
            if p == pred {
                return;
            }
            e = next;
        }
        let head = self.nodes[node as usize].bp_head;
        self.edges.push((pred, head));
        self.nodes[node as usize].bp_head = (self.edges.len() - 1) as u32;
    }

    /// Appends the back-propagation set of `node` to `out`.
    pub(crate) fn preds_into(&self, node: u32, out: &mut Vec<u32>) {
        let mut e = self.nodes[node as usize].bp_head;
        while e != NONE {
            let (p, next) = self.edges[e as usize];
            out.push(p);
            e = next;
        }
    }

    /// Number of nodes.
    pub(crate) fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Approximate bytes held.
    pub(crate) fn bytes(&self) -> u64 {
        (self.configs.capacity() * 4
            + self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.index.capacity() * 5
            + self.edges.capacity() * 8) as u64
    }
}


//! The node store of one (sub)planner: joint configurations in one flat arena, a hash index
//! over them, per-node search data and the back-propagation edges.
//!
//! A node is a joint configuration of the planner's agents. Operator-decomposition
//! intermediate nodes keep, for every agent that already moved in the current step, the flag
//! [`MOVED`] and the action taken (bits 28..31) above the cell index, so the key also says
//! where the moved agents came from.

use std::collections::TryReserveError;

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

/// Nodes per storage chunk (a power of two, so locating a node is a shift and a mask).
const CHUNK_BITS: u32 = 14;
const CHUNK: usize = 1 << CHUNK_BITS;

/// An append-only sequence of fixed-width slots stored in fixed-size chunks: growing never
/// copies what is stored, and never holds more than one partly filled chunk of slack (a `Vec`
/// doubling would hold up to twice the data, and briefly three times during the copy). The
/// first chunk starts small and doubles up to the chunk size, so the many small sub-planners
/// of rM* stay small.
pub(crate) struct Chunked<T> {
    stride: usize,
    chunks: Vec<Vec<T>>,
    len: usize,
}

impl<T: Copy> Chunked<T> {
    pub(crate) fn new(stride: usize) -> Chunked<T> {
        Chunked { stride: stride.max(1), chunks: Vec::new(), len: 0 }
    }
    #[inline]
    pub(crate) fn slot(&self, i: u32) -> &[T] {
        let (c, o) = ((i >> CHUNK_BITS) as usize, (i as usize & (CHUNK - 1)) * self.stride);
        &self.chunks[c][o..o + self.stride]
    }
    #[inline]
    pub(crate) fn slot_mut(&mut self, i: u32) -> &mut [T] {
        let (c, o) = ((i >> CHUNK_BITS) as usize, (i as usize & (CHUNK - 1)) * self.stride);
        &mut self.chunks[c][o..o + self.stride]
    }
    pub(crate) fn push(&mut self, items: &[T]) {
        debug_assert_eq!(items.len(), self.stride);
        let c = self.len / CHUNK;
        if c == self.chunks.len() {
            let slots = if self.chunks.is_empty() { 64 } else { CHUNK };
            self.chunks.push(Vec::with_capacity(slots * self.stride));
        }
        self.chunks[c].extend_from_slice(items);
        self.len += 1;
    }
    /// The bytes the next [`Chunked::push`] allocates (a new chunk, or the first chunk
    /// doubling); 0 when it fits.
    #[inline]
    pub(crate) fn growth(&self) -> u64 {
        let c = self.len / CHUNK;
        let slots = match self.chunks.get(c) {
            None if self.chunks.is_empty() => 64 * self.stride,
            None => CHUNK * self.stride,
            Some(v) if v.len() == v.capacity() => v.capacity(),
            Some(_) => 0,
        };
        (slots * std::mem::size_of::<T>()) as u64
    }
    /// Makes the allocation of [`Chunked::growth`] fallibly, so the next push allocates nothing.
    pub(crate) fn try_grow(&mut self) -> Result<(), TryReserveError> {
        let c = self.len / CHUNK;
        if c == self.chunks.len() {
            let slots = if self.chunks.is_empty() { 64 } else { CHUNK };
            self.chunks.try_reserve(1)?;
            let mut v = Vec::new();
            v.try_reserve_exact(slots * self.stride)?;
            self.chunks.push(v);
        } else {
            let v = &mut self.chunks[c];
            if v.len() == v.capacity() {
                let extra = v.capacity().min(CHUNK * self.stride - v.capacity());
                v.try_reserve_exact(extra)?;
            }
        }
        Ok(())
    }
    pub(crate) fn len(&self) -> usize {
        self.len
    }
    pub(crate) fn bytes(&self) -> u64 {
        (self.chunks.iter().map(|c| c.capacity()).sum::<usize>() * std::mem::size_of::<T>()
            + self.chunks.capacity() * std::mem::size_of::<Vec<T>>()) as u64
    }
}

/// Node data, indexable by node id.
pub(crate) struct Nodes(Chunked<Node>);

impl std::ops::Index<u32> for Nodes {
    type Output = Node;
    #[inline]
    fn index(&self, i: u32) -> &Node {
        &self.0.slot(i)[0]
    }
}
impl std::ops::IndexMut<u32> for Nodes {
    #[inline]
    fn index_mut(&mut self, i: u32) -> &mut Node {
        &mut self.0.slot_mut(i)[0]
    }
}

/// Bytes per slot of the hash index: the `(hash, id)` entry and hashbrown's control byte.
const INDEX_SLOT: u64 = 9;

/// Nodes of one planner.
pub(crate) struct Store {
    configs: Chunked<Cell>,
    pub nodes: Nodes,
    /// Entries `(hash_config, node id)`. The hash sits beside the id so that growing the index
    /// rehashes from the table alone: neither hashing every stored configuration again nor
    /// reading every node at random (either made growth a pause of 0.1-0.6 s at 2 M nodes,
    /// during which the time limit went unchecked).
    index: HashTable<(u32, u32)>,
    /// Back-propagation edges: `(predecessor, next edge of the same node)`.
    edges: Chunked<(u32, u32)>,
}

/// 32-bit hash of a configuration.
#[inline]
fn hash_config(c: &[Cell]) -> u32 {
    let mut h = FxHasher::default();
    for &x in c {
        h.write_u32(x);
    }
    let x = h.finish();
    (x >> 32) as u32 ^ x as u32
}

/// Spreads a 32-bit hash over 64 bits (the index uses both the low and the top bits).
#[inline]
fn spread(h: u32) -> u64 {
    (u64::from(h) | u64::from(h) << 32).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

impl Store {
    pub(crate) fn new(width: usize) -> Store {
        Store {
            configs: Chunked::new(width),
            nodes: Nodes(Chunked::new(1)),
            index: HashTable::new(),
            edges: Chunked::new(1),
        }
    }

    /// The (encoded) configuration of node `id`.
    #[inline]
    pub(crate) fn config(&self, id: u32) -> &[Cell] {
        self.configs.slot(id)
    }

    /// The node with this configuration, if it exists.
    pub(crate) fn find(&self, cfg: &[Cell]) -> Option<u32> {
        self.lookup(hash_config(cfg), cfg)
    }

    /// The node with this configuration, whose `hash_config` is `h32`.
    #[inline]
    fn lookup(&self, h32: u32, cfg: &[Cell]) -> Option<u32> {
        let configs = &self.configs;
        self.index.find(spread(h32), |&(h, id)| h == h32 && configs.slot(id) == cfg).map(|&(_, id)| id)
    }

    /// The node with this configuration, created by `make` if new; `true` when created.
    // Inlined into the search's successor step whichever codegen unit that lands in.
    #[inline]
    pub(crate) fn find_or_insert(&mut self, cfg: &[Cell], make: impl FnOnce() -> Node) -> (u32, bool) {
        let h32 = hash_config(cfg);
        if let Some(id) = self.lookup(h32, cfg) {
            return (id, false);
        }
        let id = self.configs.len() as u32;
        self.configs.push(cfg);
        self.nodes.0.push(&[make()]);
        self.index.insert_unique(spread(h32), (h32, id), |&(h, _)| spread(h));
        (id, true)
    }

    /// Records `pred` in the back-propagation set of `node` (once).
    pub(crate) fn add_edge(&mut self, node: u32, pred: u32) {
        let mut e = self.nodes[node].bp_head;
        while e != NONE {
            let (p, next) = self.edges.slot(e)[0];
            if p == pred {
                return;
            }
            e = next;
        }
        let head = self.nodes[node].bp_head;
        self.edges.push(&[(pred, head)]);
        self.nodes[node].bp_head = (self.edges.len() - 1) as u32;
    }

    /// Appends the back-propagation set of `node` to `out`.
    pub(crate) fn preds_into(&self, node: u32, out: &mut Vec<u32>) {
        let mut e = self.nodes[node].bp_head;
        while e != NONE {
            let (p, next) = self.edges.slot(e)[0];
            out.push(p);
            e = next;
        }
    }

    /// The bytes that inserting one node and one back-propagation edge may allocate (new
    /// chunks, a larger hash index: estimated as doubling); 0 when both fit.
    #[inline]
    pub(crate) fn growth(&self) -> u64 {
        let index = if self.index.len() == self.index.capacity() {
            self.index.capacity().max(3) as u64 * INDEX_SLOT
        } else {
            0
        };
        self.configs.growth() + self.nodes.0.growth() + self.edges.growth() + index
    }

    /// Makes the allocations of [`Store::growth`] fallibly.
    pub(crate) fn try_grow(&mut self) -> Result<(), ()> {
        self.configs.try_grow().map_err(|_| ())?;
        self.nodes.0.try_grow().map_err(|_| ())?;
        self.edges.try_grow().map_err(|_| ())?;
        if self.index.len() == self.index.capacity() {
            self.index.try_reserve(1, |&(h, _)| spread(h)).map_err(|_| ())?;
        }
        Ok(())
    }

    /// Approximate bytes held.
    pub(crate) fn bytes(&self) -> u64 {
        self.configs.bytes() + self.nodes.0.bytes() + self.edges.bytes() + self.index.capacity() as u64 * INDEX_SLOT
    }
}

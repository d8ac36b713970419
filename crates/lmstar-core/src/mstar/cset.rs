//! Collision sets, interned.
//!
//! A collision set is a set of disjoint groups of (planner-local) agents; M* and ODM* keep a
//! single group, rM* and ODrM* keep several. Every distinct set is stored once in a
//! [`CsetTable`] and nodes refer to it by a [`CsetId`], so a node pays four bytes for its set and
//! merges and subset tests are memoised.
//!
//! Groups are bitsets of `words` 64-bit words; a set is its groups in ascending order of their
//! words (a canonical form, so equal sets have equal ids).

use hashbrown::HashTable;
use rustc_hash::{FxHashMap, FxHasher};
use std::hash::Hasher;

/// Index of an interned collision set.
pub(crate) type CsetId = u32;

/// The empty collision set.
pub(crate) const EMPTY: CsetId = 0;

#[derive(Clone, Copy)]
struct SetEntry {
    /// Offset of the set's groups in `group_words`.
    start: u32,
    /// Number of groups.
    groups: u32,
    /// Size of the largest group.
    max_group: u32,
}

/// All collision sets of one (sub)planner.
pub(crate) struct CsetTable {
    words: usize,
    flat: bool,
    group_words: Vec<u64>,
    union_words: Vec<u64>,
    sets: Vec<SetEntry>,
    index: HashTable<u32>,
    merge_memo: FxHashMap<(CsetId, CsetId), CsetId>,
    pair_memo: FxHashMap<(u32, u32), CsetId>,
}

fn hash_words(w: &[u64]) -> u64 {
    let mut h = FxHasher::default();
    for &x in w {
        h.write_u64(x);
    }
    h.write_usize(w.len());
    h.finish()
}

fn subset_bits(a: &[u64], b: &[u64]) -> bool {
    a.iter().zip(b).all(|(x, y)| x & !y == 0)
}

fn intersects(a: &[u64], b: &[u64]) -> bool {
    a.iter().zip(b).any(|(x, y)| x & y != 0)
}

fn popcount(a: &[u64]) -> u32 {
    a.iter().map(|x| x.count_ones()).sum()
}

impl CsetTable {
    /// A table for `agents` agents; `flat` keeps one group (M*, ODM*).
    pub(crate) fn new(agents: usize, flat: bool) -> CsetTable {
        let words = agents.div_ceil(64).max(1);
        let mut t = CsetTable {
            words,
            flat,
            group_words: Vec::new(),
            union_words: Vec::new(),
            sets: Vec::new(),
            index: HashTable::new(),
            merge_memo: FxHashMap::default(),
            pair_memo: FxHashMap::default(),
        };
        let empty = t.intern(Vec::new());
        debug_assert_eq!(empty, EMPTY);
        t
    }

    /// Number of words per group.
    pub(crate) fn words(&self) -> usize {
        self.words
    }

    /// The groups of a set, as a flat slice of `groups * words` words.
    pub(crate) fn groups(&self, id: CsetId) -> &[u64] {
        let e = self.sets[id as usize];
        let s = e.start as usize;
        &self.group_words[s..s + e.groups as usize * self.words]
    }

    /// The union of all groups (which agents are coupled at all).
    pub(crate) fn union(&self, id: CsetId) -> &[u64] {
        let s = id as usize * self.words;
        &self.union_words[s..s + self.words]
    }

    /// Whether `agent` is in some group.
    #[inline]
    pub(crate) fn contains(&self, id: CsetId, agent: usize) -> bool {
        self.union(id)[agent / 64] >> (agent % 64) & 1 == 1
    }

    /// Whether agents `a` and `b` are in the same group.
    pub(crate) fn same_group(&self, id: CsetId, a: usize, b: usize) -> bool {
        if !self.contains(id, a) || !self.contains(id, b) {
            return false;
        }
        self.groups(id)
            .chunks_exact(self.words)
            .any(|g| g[a / 64] >> (a % 64) & 1 == 1 && g[b / 64] >> (b % 64) & 1 == 1)
    }

    /// Size of the largest group.
    pub(crate) fn max_group(&self, id: CsetId) -> u32 {
        self.sets[id as usize].max_group
    }

    /// Interns a list of groups (each `words` long, non-empty, pairwise disjoint).
    fn intern(&mut self, mut groups: Vec<Vec<u64>>) -> CsetId {
        groups.sort_unstable();
        let flat_words: Vec<u64> = groups.iter().flatten().copied().collect();
        let hash = hash_words(&flat_words);
        let words = self.words;
        let (sets, gw) = (&self.sets, &self.group_words);
        if let Some(&id) = self.index.find(hash, |&id| {
            let e = sets[id as usize];
            let s = e.start as usize;
            gw[s..s + e.groups as usize * words] == flat_words[..]
        }) {
            return id;
        }
        let id = self.sets.len() as CsetId;
        let mut union = vec![0u64; words];
        for g in &groups {
            for (u, x) in union.iter_mut().zip(g) {
                *u |= x;
            }
        }
        let max_group = groups.iter().map(|g| popcount(g)).max().unwrap_or(0);
        self.sets.push(SetEntry { start: self.group_words.len() as u32, groups: groups.len() as u32, max_group });
        self.group_words.extend_from_slice(&flat_words);
        self.union_words.extend_from_slice(&union);
        let (sets, gw) = (&self.sets, &self.group_words);
        self.index.insert_unique(hash, id, |&i| {
            let e = sets[i as usize];
            let s = e.start as usize;
            hash_words(&gw[s..s + e.groups as usize * words])
        });
        id
    }

    /// The set `{{a, b}}`.
    pub(crate) fn pair(&mut self, a: usize, b: usize) -> CsetId {
        let key = (a.min(b) as u32, a.max(b) as u32);
        if let Some(&id) = self.pair_memo.get(&key) {
            return id;
        }
        let mut g = vec![0u64; self.words];
        g[a / 64] |= 1 << (a % 64);
        g[b / 64] |= 1 << (b % 64);
        let id = self.intern(vec![g]);
        self.pair_memo.insert(key, id);
        id
    }

    /// `small ⊆ big`: every group of `small` lies inside some group of `big`.
    pub(crate) fn is_subset(&self, small: CsetId, big: CsetId) -> bool {
        if small == big || small == EMPTY {
            return true;
        }
        if !subset_bits(self.union(small), self.union(big)) {
            return false;
        }
        let w = self.words;
        let bg = self.groups(big);
        self.groups(small).chunks_exact(w).all(|g| bg.chunks_exact(w).any(|h| subset_bits(g, h)))
    }

    /// The smallest set containing both `a` and `b`: overlapping groups merge (rM*), or
    /// everything merges into one group (flat tables).
    pub(crate) fn merge(&mut self, a: CsetId, b: CsetId) -> CsetId {
        if self.is_subset(b, a) {
            return a;
        }
        if self.is_subset(a, b) {
            return b;
        }
        let key = (a.min(b), a.max(b));
        if let Some(&id) = self.merge_memo.get(&key) {
            return id;
        }
        let w = self.words;
        let result = if self.flat {
            let u: Vec<u64> = self.union(a).iter().zip(self.union(b)).map(|(x, y)| x | y).collect();
            vec![u]
        } else {
            let mut groups: Vec<Vec<u64>> = self.groups(a).chunks_exact(w).map(|g| g.to_vec()).collect();
            let add: Vec<Vec<u64>> = self.groups(b).chunks_exact(w).map(|g| g.to_vec()).collect();
            for mut g in add {
                groups.retain(|h| {
                    if intersects(h, &g) {
                        for (x, y) in g.iter_mut().zip(h) {
                            *x |= y;
                        }
                        false
                    } else {
                        true
                    }
                });
                groups.push(g);
            }
            groups
        };
        let id = self.intern(result);
        self.merge_memo.insert(key, id);
        id
    }

    /// Approximate bytes held.
    pub(crate) fn bytes(&self) -> u64 {
        ((self.group_words.capacity() + self.union_words.capacity()) * 8
            + self.sets.capacity() * std::mem::size_of::<SetEntry>()
            + self.index.capacity() * 5
            + (self.merge_memo.capacity() + self.pair_memo.capacity()) * 13) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(t: &mut CsetTable, groups: &[&[usize]]) -> CsetId {
        let mut id = EMPTY;
        for g in groups {
            for w in g.windows(2) {
                let p = t.pair(w[0], w[1]);
                id = t.merge(id, p);
            }
        }
        id
    }

    #[test]
    fn recursive_merge_joins_overlapping_groups() {
        let mut t = CsetTable::new(8, false);
        let c = set(&mut t, &[&[0, 3], &[2, 4]]);
        assert_eq!(t.max_group(c), 2);
        let add = t.pair(2, 3);
        let m = t.merge(c, add);
        let want = set(&mut t, &[&[0, 2, 3, 4]]);
        assert_eq!(m, want);
        assert!(t.is_subset(c, m));
        assert!(!t.is_subset(m, c));
        assert!(t.same_group(m, 0, 4));
        assert!(!t.same_group(c, 0, 4));
    }

    #[test]
    fn flat_merge_is_one_group() {
        let mut t = CsetTable::new(8, true);
        let a = t.pair(0, 1);
        let b = t.pair(5, 6);
        let m = t.merge(a, b);
        assert_eq!(t.max_group(m), 4);
        assert!(t.same_group(m, 0, 6));
    }

    #[test]
    fn subset_needs_group_containment() {
        let mut t = CsetTable::new(130, false);
        let c = set(&mut t, &[&[0, 100], &[64, 129]]);
        let d = t.pair(0, 129);
        assert!(!t.is_subset(d, c));
        let e = t.pair(129, 64);
        assert!(t.is_subset(e, c));
        assert_eq!(t.merge(EMPTY, c), c);
        assert_eq!(t.merge(c, e), c);
    }
}

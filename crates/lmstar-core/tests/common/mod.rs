//! Shared test helpers: an independent joint-space A* reference (no code shared with the
//! planners) and small instance builders.
#![allow(dead_code)]

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, VecDeque};

pub fn neighbours(h: usize, w: usize, free: &[bool], c: usize) -> Vec<usize> {
    let (r, col) = (c / w, c % w);
    let mut out = vec![c];
    if r > 0 && free[c - w] {
        out.push(c - w);
    }
    if r + 1 < h && free[c + w] {
        out.push(c + w);
    }
    if col > 0 && free[c - 1] {
        out.push(c - 1);
    }
    if col + 1 < w && free[c + 1] {
        out.push(c + 1);
    }
    out
}

pub fn bfs(h: usize, w: usize, free: &[bool], goal: usize) -> Vec<u32> {
    let mut d = vec![u32::MAX; h * w];
    d[goal] = 0;
    let mut q = VecDeque::from([goal]);
    while let Some(c) = q.pop_front() {
        for m in neighbours(h, w, free, c) {
            if d[m] == u32::MAX {
                d[m] = d[c] + 1;
                q.push_back(m);
            }
        }
    }
    d
}

/// Optimal sum of loss by joint-space A*, or `None` when infeasible.
pub fn reference_optimum(h: usize, w: usize, free: &[bool], starts: &[usize], goals: &[usize]) -> Option<u64> {
    let n = starts.len();
    let dists: Vec<Vec<u32>> = goals.iter().map(|&g| bfs(h, w, free, g)).collect();
    let heur = |s: &[usize]| -> u64 { s.iter().enumerate().map(|(i, &c)| dists[i][c] as u64).sum() };
    let mut best: HashMap<Vec<usize>, u64> = HashMap::new();
    let mut open = BinaryHeap::new();
    best.insert(starts.to_vec(), 0);
    open.push(Reverse((heur(starts), 0u64, starts.to_vec())));
    while let Some(Reverse((_, g, s))) = open.pop() {
        if best.get(&s).is_some_and(|&b| b < g) {
            continue;
        }
        if s == goals {
            return Some(g);
        }
        let options: Vec<Vec<usize>> = s.iter().map(|&c| neighbours(h, w, free, c)).collect();
        let mut idx = vec![0usize; n];
        'combos: loop {
            let next: Vec<usize> = (0..n).map(|i| options[i][idx[i]]).collect();
            let mut ok = true;
            for a in 0..n {
                for b in a + 1..n {
                    if next[a] == next[b] || (next[a] == s[b] && next[b] == s[a]) {
                        ok = false;
                    }
                }
            }
            if ok {
                let cost: u64 = (0..n).map(|i| u64::from(!(s[i] == goals[i] && next[i] == goals[i]))).sum();
                let ng = g + cost;
                if best.get(&next).is_none_or(|&b| ng < b) {
                    best.insert(next.clone(), ng);
                    open.push(Reverse((ng + heur(&next), ng, next)));
                }
            }
            for i in 0..n {
                idx[i] += 1;
                if idx[i] < options[i].len() {
                    continue 'combos;
                }
                idx[i] = 0;
            }
            break;
        }
    }
    None
}


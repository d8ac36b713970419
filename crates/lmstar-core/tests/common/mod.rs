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

/// A tiny self-contained LCG so the instance stream does not depend on the crate's generator.
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

pub struct Case {
    pub h: usize,
    pub w: usize,
    pub free: Vec<bool>,
    pub starts: Vec<usize>,
    pub goals: Vec<usize>,
}

impl Case {
    pub fn instance(&self) -> lmstar_core::Instance {
        let grid = std::sync::Arc::new(lmstar_core::Grid::new(self.h, self.w, self.free.clone()).unwrap());
        lmstar_core::Instance::from_cells(
            grid,
            self.starts.iter().map(|&c| c as u32).collect(),
            self.goals.iter().map(|&c| c as u32).collect(),
        )
        .unwrap()
    }
}

/// Random tiny instances: up to 6x6, up to 4 agents, obstacle density 0..40 %, individually
/// solvable (some are jointly infeasible).
pub fn random_cases(count: usize, seed: u64) -> Vec<Case> {
    let mut rng = Lcg(seed);
    let mut cases = Vec::new();
    while cases.len() < count {
        let h = 2 + rng.below(5) as usize;
        let w = 2 + rng.below(5) as usize;
        let p = rng.below(5); // 0..40 %
        let free: Vec<bool> = (0..h * w).map(|_| rng.below(10) >= p).collect();
        let cells: Vec<usize> = (0..h * w).filter(|&c| free[c]).collect();
        let n = 1 + rng.below(4) as usize;
        if cells.len() < n + 1 {
            continue;
        }
        let mut pick = |k: usize| -> Vec<usize> {
            let mut pool = cells.clone();
            (0..k).map(|_| pool.swap_remove(rng.below(pool.len() as u64) as usize)).collect()
        };
        let starts = pick(n);
        let goals = pick(n);
        let reachable = (0..n).all(|i| bfs(h, w, &free, goals[i])[starts[i]] != u32::MAX);
        if reachable {
            cases.push(Case { h, w, free, starts, goals });
        }
    }
    cases
}

/// The first `n` agents of the shipped random-32-32-20 scenario 1.
pub fn benchmark_instance(n: usize) -> lmstar_core::Instance {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/movingai");
    let grid = std::sync::Arc::new(lmstar_core::io::read_map(format!("{dir}/random-32-32-20.map")).unwrap());
    let scen = format!("{dir}/random-32-32-20-random-1.scen");
    let entries = lmstar_core::io::read_scen(&scen).unwrap();
    lmstar_core::io::scen_instance(grid, &entries, n, scen.as_ref()).unwrap()
}

//! Shared by the benchmark harnesses: loading the shipped benchmark instances.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;

use lmstar_core::{gen, io, Instance};

/// The shipped MovingAI folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/movingai"))
}

/// The first `n` agents of `<map>-random-<scen>.scen` on `<map>.map`.
pub fn movingai(map: &str, scen: usize, n: usize) -> Instance {
    let dir = data_dir();
    let grid = Arc::new(io::read_map(dir.join(format!("{map}.map"))).expect("shipped map"));
    let path = dir.join(format!("{map}-random-{scen}.scen"));
    let entries = io::read_scen(&path).expect("shipped scenario");
    io::scen_instance(grid, &entries, n, &path).expect("valid instance")
}

/// A seeded random 32x32 map with exactly 20 % blocked cells and `n` agents.
pub fn seeded_random(seed: u64, n: usize) -> Instance {
    let grid = Arc::new(gen::unseen_map(seed, 0));
    gen::unseen_instance(seed, 0, grid, n).expect("generated instance")
}

/// Peak resident memory of this process in bytes (Linux), if known.
pub fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

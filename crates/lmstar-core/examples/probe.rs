use std::sync::Arc;
use std::time::Duration;
use lmstar_core::io;
use lmstar_core::mstar::{solve, PlannerKind, SolveOptions};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let map = &args[1]; let scen = &args[2];
    let planner = PlannerKind::from_name(&args[3]).unwrap();
    let eps: f64 = args[4].parse().unwrap();
    let grid = Arc::new(io::read_map(map).unwrap());
    let entries = io::read_scen(scen).unwrap();
    for n in args[5].split(',').map(|s| s.parse::<usize>().unwrap()) {
        let inst = io::scen_instance(grid.clone(), &entries, n, scen.as_ref()).unwrap();
        let o = SolveOptions { planner, inflation: eps, time_limit: Some(Duration::from_secs(10)), node_limit: None };
        let out = solve(&inst, &o, None).unwrap();
        let s = &out.stats;
        println!("N={n} {} soc={:?} t={:.3}s exp={} gen={} exp/s={:.0} gen/s={:.0} mcs={} conf={} sub={} mem={}MB", out.status.as_str(), out.costs.map(|c| c.sum_of_loss), s.runtime_s, s.expanded, s.generated, s.expanded as f64 / s.runtime_s, s.generated as f64/s.runtime_s, s.max_collision_set, s.conflicts, s.subplanners, s.memory_bytes/1_000_000);
    }
}

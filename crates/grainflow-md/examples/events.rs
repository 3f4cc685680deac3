//! Events per second for the paper's workload:
//! N = 100, 120 x 30 box, unit cells, alpha = 0.85, Delta = 0.1643, W0 = 2.
//!     cargo run --release -p grainflow-md --example events [-- events N]
use grainflow_md::{CellGrid, CellPotential, Params, Simulation};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let target: u64 = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000_000);
    let scale: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0); // box scale at fixed density
    let (lx, ly) = ((120.0 * scale).round(), (30.0 * scale).round());
    let n = (100.0 / 3600.0 * lx * ly).round() as usize;
    let grid = CellGrid::new(lx, ly, 1.0, 1.0).unwrap();
    let tau = 2.0 * std::f64::consts::PI;
    let pot = CellPotential::from_fn(grid, |x, y| {
        -2.0 * ((tau * x / lx).cos() + (tau * y / ly).cos())
    })
    .unwrap();
    let params = Params {
        alpha: 0.85,
        delta: 0.1643,
        mass: 1.0,
        diameter: 1.0,
        block: 1000.0,
    };
    let mut sim: Simulation = Simulation::random(params, pot, n, 1.0, 1).unwrap();
    if std::env::var("NOMEASURE").is_err() {
        sim.start_measuring();
    }
    let start = Instant::now();
    let mut events = 0u64;
    // chunks of about 1e5 events (N disks make ~3.4 N events per unit time here)
    let chunk = (1e5 / (3.4 * n as f64)).max(1e-3);
    while events < target {
        events += sim.run(chunk, |_| false);
    }
    let secs = start.elapsed().as_secs_f64();
    let c = sim.counts();
    println!(
        "N = {n}: {events} events in {secs:.2} s = {:.2} M events/s (collisions {}, crossings {}, reflections {}, stale {})",
        events as f64 / secs / 1e6, c.collisions, c.crossings, c.reflections, c.stale
    );
}

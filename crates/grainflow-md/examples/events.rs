//! Events per second.
//! 2D, the paper's workload (default): N = 100, 120 x 30 box, unit cells, alpha = 0.85,
//! Delta = 0.1643, W0 = 2; `scale` grows the box at fixed density:
//!     cargo run --release -p grainflow-md --example events [-- EVENTS [SCALE]]
//! 3D: N spheres at packing fraction 0.02 in a cube of unit cells, the three-mode
//! potential with W0 = 2, same alpha and Delta:
//!     cargo run --release -p grainflow-md --example events -- EVENTS 3d N
//! GRAINFLOW_MD_ISA=baseline runs the baseline loop instead of the x86-64-v3 one.
use grainflow_md::{CellGrid, CellPotential, CollisionRule, Params, Simulation};
use std::f64::consts::{PI, TAU};
use std::time::Instant;

fn params() -> Params {
    Params {
        alpha: 0.85,
        delta: 0.1643,
        mass: 1.0,
        diameter: 1.0,
        // BLOCK=... shortens the blocks (a memory measurement wants one closed)
        block: std::env::var("BLOCK")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1000.0),
    }
}

/// Run about `target` events in chunks of ~1e5 and print the rate.
fn time_it<const D: usize, R: CollisionRule>(mut sim: Simulation<D, R>, target: u64, rate: f64) {
    if std::env::var("NOMEASURE").is_err() {
        sim.start_measuring();
    }
    let n = sim.n();
    let start = Instant::now();
    let mut events = 0u64;
    let chunk = (1e5 / (rate * n as f64)).max(1e-3);
    while events < target {
        events += sim.run(chunk, |_| false);
    }
    let secs = start.elapsed().as_secs_f64();
    let c = sim.counts();
    let m = sim.memory();
    println!("event loop: {}", grainflow_md::Isa::selected().name());
    println!(
        "memory: {:.1} B per cell ({} cells), {:.1} B per particle, {:.3} GB in all",
        m.cell_bytes as f64 / m.cells as f64,
        m.cells,
        m.particle_bytes as f64 / m.particles as f64,
        m.total() as f64 / 1e9
    );
    println!(
        "D = {D}, N = {n}: {events} events in {secs:.2} s = {:.2} M events/s, {:.1} ns/event \
         (collisions {}, crossings {}, reflections {}, stale {})",
        events as f64 / secs / 1e6,
        secs / events as f64 * 1e9,
        c.collisions,
        c.crossings,
        c.reflections,
        c.stale
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let target: u64 = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000_000);
    if args.get(2).map(String::as_str) == Some("3d") {
        let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1000);
        let side = (n as f64 * PI / 6.0 / 0.02).cbrt().round();
        let n = (0.02 * side.powi(3) / (PI / 6.0)).round() as usize;
        let grid = CellGrid::new([side; 3], 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |r| {
            -2.0 * r.iter().map(|x| (TAU * x / side).cos()).sum::<f64>()
        })
        .unwrap();
        let sim: Simulation<3> = Simulation::random(params(), pot, n, 1.0, 1).unwrap();
        time_it(sim, target, 6.0);
        return;
    }
    let scale: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let (lx, ly) = ((120.0 * scale).round(), (30.0 * scale).round());
    let n = (100.0 / 3600.0 * lx * ly).round() as usize;
    let grid = CellGrid::new([lx, ly], 1.0, 1.0).unwrap();
    let pot = CellPotential::from_fn(grid, |[x, y]| {
        -2.0 * ((TAU * x / lx).cos() + (TAU * y / ly).cos())
    })
    .unwrap();
    let sim: Simulation = Simulation::random(params(), pot, n, 1.0, 1).unwrap();
    // N disks make ~3.4 N events per unit time here
    time_it(sim, target, 3.4);
}

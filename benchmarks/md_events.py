"""Events per second of the EDMD engine (one core), through the Python API.

    .venv/bin/python benchmarks/md_events.py [--events 1e8]

1. The paper's workload: N = 100, 120 x 30 box, unit cells, alpha = 0.85,
   Delta = 0.1643, W0 = 2, measuring on.
2. Cost per event for N = 1e2 ... 1e6 at the same density (box scaled; N = 1e6 is a
   12000 x 3000 box of 3.6e7 cells and needs 3.4 GB: `--max-n 1e5` skips it).
The pure-Rust equivalent: `cargo run --release -p grainflow-md --example events -- EVENTS SCALE`.
"""

import argparse
import time

from grainflow.md import MDConfig, Simulation


def rate(n_box_scale: float, events: float) -> tuple[int, float, str]:
    """(N, events per second, the event mix and the state's bytes per cell and per disk).
    The mix differs between the boxes (the small one's gas sits in the well: more
    collisions and reflections), so it is printed beside the rate."""
    lx, ly = round(120 * n_box_scale), round(30 * n_box_scale)
    n = round(100 / 3600 * lx * ly)
    sim = Simulation(MDConfig(n_particles=n, lengths=(lx, ly), alpha=0.85, delta=0.1643, w0=2.0, block=1000.0), 1)
    sim.start_measuring()
    per_time = 3.4 * n  # events per unit time for this gas
    before = sim.counts()
    done, t0 = 0, time.perf_counter()
    while done < events:
        done += sim.run(max(1e5 / per_time, 1e-3) * 10, progress=False, chunks=10).events
    seconds = time.perf_counter() - t0
    c = {k: v - before.get(k, 0) for k, v in sim.counts().items()}
    mem = sim.memory()
    mix = (f"collisions {100 * c['collisions'] / done:.1f} %, reflections {100 * c['reflections'] / done:.1f} %; "
           f"{mem['cell_bytes'] / mem['cells']:.0f} B/cell, {mem['particle_bytes'] / mem['particles']:.0f} B/disk")
    return n, done / seconds, mix


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--events", type=float, default=2e7)
    ap.add_argument("--max-n", type=float, default=1e6)
    args = ap.parse_args()
    n, r, mix = rate(1.0, args.events)
    print(f"paper workload (N = {n}): {r / 1e6:.2f} M events/s ({mix})")
    for scale in (1.0, 10**0.5, 10.0, 10**1.5, 100.0):
        if 100 * scale**2 > 1.01 * args.max_n:
            break
        n, r, mix = rate(scale, 3e6)
        print(f"N = {n:7d}: {r / 1e6:.2f} M events/s  ({1e9 / r:.0f} ns/event; {mix})")

"""The engine in the Knudsen scan's boxes: memory per cell and the cost per event
relative to the smallest box, measured in one run (Lx/Ly = 4, n = 0.028, W0 = 2).

    .venv/bin/python benchmarks/md_large_boxes.py [--ly 30 120 240 480]

Each box runs in its own process (so the resident size is its own). Reported: the
checkpoint size per cell (the engine state), the peak resident size, and events per
second relative to the first box. For speed against the C peer use
`../shared/bench/edmd-peer/compare --large` (interleaved ratios).
"""

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
from grainflow.md import MDConfig, Simulation
ly, duration = float(sys.argv[1]), float(sys.argv[2])
L = (4 * ly, ly); N = round(0.028 * L[0] * L[1])
cfg = MDConfig(n_particles=N, lengths=L, w0=2.0, block=500.0)
sim = Simulation(cfg, 1); sim.run(500, progress=False); sim.start_measuring()
st = sim.run(duration, progress=False)
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
cells = cfg.grid.shape[0] * cfg.grid.shape[1]
print(json.dumps({"ly": ly, "n": N, "cells": cells, "events_per_second": st.events / st.wall_seconds,
                  "checkpoint_bytes_per_cell": len(sim.engine_bytes()) / cells, "peak_rss_mb": rss / 2**20}))
"""

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--ly", type=float, nargs="+", default=[30, 120, 240, 480])
    args = ap.parse_args()
    rows = []
    for ly in args.ly:
        out = subprocess.run([sys.executable, "-c", CHILD, str(ly), str(1000.0 if ly < 480 else 300.0)],
                             capture_output=True, text=True, check=True).stdout
        rows.append(json.loads(out))
    base = rows[0]["events_per_second"]
    for r in rows:
        print(f"Ly {r['ly']:g}: N {r['n']}, {r['cells']} cells, events/s {r['events_per_second'] / base:.2f} of "
              f"Ly {rows[0]['ly']:g}, {r['checkpoint_bytes_per_cell']:.0f} bytes per cell (checkpoint), "
              f"peak RSS {r['peak_rss_mb']:.0f} MB")

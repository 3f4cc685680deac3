"""Is the measured equilibration long enough in the largest quick box? Independent pilot
realisations (seeds 2000 + k) from t = 0, the flow's mode amplitude in windows of 4000.

    .venv/bin/python benchmarks/relaxation_large_box.py [--realisations 8] [--duration 16000]

(Ly = 240, Lx/Ly = 4, W0 = 2.) With equilibration measured by `compare`'s settling rule
(2900 there) the quick preset gives A = 1.15e-5 +- 0.04e-5; this prints the windows
after t = 1500, which should agree with each other and with it.
"""

import argparse
import concurrent.futures as cf

import numpy as np

from grainflow.md import MDConfig
from grainflow.md.relaxation import relaxation_series
from grainflow.potentials import two_mode_shape

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--realisations", type=int, default=8)
    ap.add_argument("--duration", type=float, default=16000.0)
    args = ap.parse_args()
    L = (960.0, 240.0)
    cfg = MDConfig(n_particles=6451, lengths=L, w0=2.0, block=1000.0)
    x, y = cfg.grid.centres()
    shape = two_mode_shape(x, y, L)
    with cf.ProcessPoolExecutor() as ex:
        runs = list(ex.map(relaxation_series, [cfg] * args.realisations,
                           [2000 + k for k in range(args.realisations)],
                           [args.duration] * args.realisations, [500.0] * args.realisations,
                           [shape] * args.realisations))
    t = runs[0]["time"]
    A = np.array([r["flow_mode"] for r in runs])
    R = len(runs)
    for lo in np.arange(1500.0, args.duration, 4000.0):
        m = (t - 500 >= lo - 1e-6) & (t <= lo + 4000 + 1e-6)
        per = A[:, m].mean(1)
        print(f"({lo:5.0f}, {min(lo + 4000, args.duration):5.0f}]: A = {per.mean():.3e} +- {per.std(ddof=1) / np.sqrt(R):.1e}")
    late = A[:, t > 1500].mean(1)
    print(f"after 1500: A = {late.mean():.3e} +- {late.std(ddof=1) / np.sqrt(R):.1e}")

"""Grid convergence of the hydro state in the largest quick box (960 x 240): the mode
amplitude sampled on the MD cells, on compare's default grid and twice as fine.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/hydro_grid_large_box.py
"""

import time

import numpy as np

from grainflow.experiments.convection import default_hydro_shape
from grainflow.grids import spectral_sample as _spectral_sample
from grainflow.hydro import steady_state
from grainflow.potentials import two_mode_shape
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.periodic import two_mode_potential

if __name__ == "__main__":
    L = (960.0, 240.0)
    model = DeltaModel(0.85, 0.1643, 6451 / (L[0] * L[1]))
    x, y = np.arange(960) + 0.5, np.arange(240) + 0.5
    sx, sy = two_mode_shape(x, y, L)
    for w0 in (2.0, 0.5):
        amps = []
        for shape in (default_hydro_shape(L), tuple(2 * s for s in default_hydro_shape(L))):
            t0 = time.perf_counter()
            ds = steady_state(two_mode_potential(L, w0), L, model, n0=model.density, shape=shape)
            n = np.exp(_spectral_sample(np.log(ds.n.values), L, x, y))
            ux, uy = (_spectral_sample(ds[k].values, L, x, y) for k in ("ux", "uy"))
            amps.append(float((n * ux * sx + n * uy * sy).sum() / (n * (sx**2 + sy**2)).sum()))
            print(f"W0 {w0:g}, grid {shape}: mode amplitude {amps[-1]:.9e} ({time.perf_counter() - t0:.1f} s)")
        print(f"  relative change on doubling: {abs(amps[1] / amps[0] - 1):.1e}")

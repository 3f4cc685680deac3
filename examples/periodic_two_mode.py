"""The paper's two-mode potential in a 4:1 periodic box (Figs. 1, B):
spectral solver versus the closed forms Eqs. (ukinpart), (upart).

    .venv/bin/python examples/periodic_two_mode.py
"""

import numpy as np

from grainflow.grids import mesh
from grainflow.reproduce.plotting import plot_flow
from grainflow.theory.periodic import solve, two_mode_flow, two_mode_potential, two_mode_ukin

Lx, Ly, xi, gamma, eta0, W0 = 120.0, 30.0, 3.0, 1.0, 1.0, 1.0
ds = solve(two_mode_potential((Lx, Ly), W0), (Lx, Ly), shape=(128, 32), xi=xi, gamma=gamma, eta0=eta0)
print(f"u_kin (spectral)    = {ds.attrs['u_kin']:.15g}")
print(f"u_kin (Eq. ukinpart) = {two_mode_ukin(Lx, Ly, xi, gamma, eta0, W0):.15g}")
ux, uy = two_mode_flow(*mesh((Lx, Ly), (128, 32)), Lx, Ly, xi, gamma, eta0, W0)
print(f"max |u - u(Eq. upart)| = {max(np.abs(ds.ux - ux).max(), np.abs(ds.uy - uy).max()):.2e}")
plot_flow(ds, "results/example_flow.png")
print("figure: results/example_flow.png")

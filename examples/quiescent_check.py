"""Which potentials admit a quiescent steady state? (Eq. stat3)

    .venv/bin/python examples/quiescent_check.py
"""

import numpy as np

from grainflow.theory.quiescent import assess

x = np.linspace(-5, 5, 101)
X, Y = np.meshgrid(x, x, indexing="ij")
h = x[1] - x[0]
for name, W in [("gravity", 2 * Y), ("isotropic well", X**2 + Y**2), ("anisotropic well", X**2 + 3 * Y**2)]:
    v = assess(W, h, periodic=False)
    print(f"{name:18s} {v.case:55s} spread={v.level_set_spread:.2e} defect={v.collinearity_defect:.2e}")

"""u_kin versus W0 along a continuation of steady states (the nonlinear hydrodynamics
beside the perturbative closed form)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from .. import __version__
from ..theory.periodic import two_mode_potential, two_mode_ukin
from .errors import SolverError
from .steady import steady_state


def scan_w0(lengths, model, amplitudes, *, shape, tol: float = 1e-10, progress=None) -> xr.Dataset:
    """u_kin of the two-mode potential W = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)] (Eq. Wpart)
    versus W0, nonlinear (steady_state) beside the perturbative closed form (Eq. ukinpart).

    A continuation along the scan: each W0 starts from the last converged steady state, so
    give the amplitudes in increasing order. A W0 whose solve fails is kept (its last state's
    u_kin, `converged` = 0) and the next one starts again from the last converged state.
    `progress`: called after each amplitude."""
    lx, ly = (float(v) for v in lengths)
    values = np.asarray(amplitudes, dtype=float)
    nonlinear, perturbative, converged = [], [], []
    previous = None
    for w0 in values:
        try:
            ds = steady_state(two_mode_potential((lx, ly), float(w0)), (lx, ly), model, n0=model.density,
                              shape=shape, tol=tol, initial=previous)
            previous = ds
            converged.append(1)
        except SolverError as exc:
            if exc.result is None:
                raise
            ds = exc.result
            converged.append(0)
        nonlinear.append(ds.attrs["u_kin"])
        perturbative.append(two_mode_ukin(lx, ly, model.xi, model.gamma, model.eta0, float(w0)))
        if progress is not None:
            progress()
    return xr.Dataset({"u_kin_nonlinear": ("W0", np.asarray(nonlinear)),
                       "u_kin_perturbative": ("W0", np.asarray(perturbative)),
                       "converged": ("W0", np.asarray(converged, dtype=int))},
                      coords={"W0": values},
                      attrs={"lengths": [lx, ly], "shape": list(shape), "alpha": model.alpha, "delta": model.delta,
                             "density": model.density, "grainflow_version": __version__})

"""u_kin versus W0 along a continuation of steady states (the nonlinear hydrodynamics
beside the perturbative closed form)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from .. import __version__
from ..errors import GrainflowInputError
from ..theory.periodic import two_mode_potential, two_mode_ukin
from ..validation import callback, lengths_for, numbers, positive, shape_of
from .errors import SolverError
from .steady import steady_state


def scan_w0(lengths, model, amplitudes, *, shape, tol: float = 1e-10, progress=None) -> xr.Dataset:
    """u_kin of the two-mode potential W = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)] (Eq. Wpart)
    versus W0, nonlinear (steady_state) beside the perturbative closed form (Eq. ukinpart).

    A continuation along the scan: each W0 starts from the last converged steady state, so
    give the amplitudes in increasing order. A W0 whose solve fails is kept (its last state's
    u_kin, `converged` = 0) and the next one starts again from the last converged state.
    `progress`: called after each amplitude."""
    # every argument before the first solve (a string length or an empty scan is refused by name)
    lx, ly = lengths_for("lengths", lengths, 2)
    values = numbers("amplitudes", amplitudes)
    shape = shape_of("shape", shape, ndim=(2,), minimum=8)
    tol = positive("tol", tol)
    callback("progress", progress)
    missing = [a for a in ("density", "alpha", "delta", "xi", "gamma", "eta0") if not hasattr(model, a)]
    if missing:
        raise GrainflowInputError(f"model must be a DeltaModel (scan_w0 reads its {', '.join(missing)}), got "
                                  f"{type(model).__name__}")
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

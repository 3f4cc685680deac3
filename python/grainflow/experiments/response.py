"""The gas's own linear response in MD: xi, gamma and the density shift of Eq. (rhodef)
measured from a weak potential W(z) = w0 sum_m cos(k_m z), k_m = 2 pi m / L, in a 3D
periodic box without an intruder.

At first order the heat potential rho = n1 + s W (s = n0 kappa0/(p_n kappa0 - p_T mu0),
`HomogeneousState.rho_shift`) obeys xi^2 rho'' - rho = gamma W (Eq. rhobvp), so each Fourier
mode responds on its own (modes at different k do not mix at first order):

    n1_k / W_k = -(gamma / (1 + xi^2 k^2) + s),         # Eqs. (rhobvp), (rhodef)
    T1_k / W_k = -(n0 + p_n n1_k / W_k) / p_T          # first-order hydrostatic balance

The k-dependence of n1_k measures gamma and xi, its large-k limit the shift s. Three or
more modes give the three numbers; errors come from the spread of the realisations. The
prediction of the kinetic theory (`GASES` of `phoresis_md`: Enskog, Enskog pressure, ideal)
is reported beside the measurement, and nothing is fitted to it. In the elastic control
(alpha = 1, delta = 0) the response is the equilibrium compressibility: n1_k/W_k = -n0/p_n
for every k (to O(k sigma)^2) and T1 = 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ..errors import GrainflowInputError
from ..io import json_safe
from ..validation import positive

__all__ = ["GasResponse", "measure_gas_response", "response_theory"]


@dataclass
class GasResponse:
    """n1_k/W_k and T1_k/W_k per mode, MD (with errors) and theory, and the fitted numbers."""

    alpha: float
    delta: float
    density: float
    box: float
    modes: list
    k: list
    w0: float
    n_response: list
    n_response_err: list
    T_response: list
    T_response_err: list
    #: fitted from n_response: gamma, xi, shift (None when the fit has no solution with xi^2 > 0)
    gamma: float | None
    xi: float | None
    shift: float | None
    fit_note: str
    #: gas name -> {"n_response": [...], "T_response": [...], "gamma", "xi", "shift"}
    theory: dict
    realisations: int
    duration: float
    seed: int
    events: int
    wall_seconds: float
    profiles: xr.Dataset = field(repr=False, default_factory=xr.Dataset)

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import fields

        return json_safe({f.name: getattr(self, f.name) for f in fields(self) if f.name != "profiles"})


def response_theory(alpha: float, delta: float, density: float, k, gas: str = "enskog") -> dict:
    """The kinetic theory's n1_k/W_k and T1_k/W_k (module docstring) for `gas`."""
    from ..theory.kinetics import DeltaModel
    from .phoresis import GASES, is_equilibrium

    k = np.asarray(k, dtype=float)
    if is_equilibrium(alpha, delta):
        # equilibrium at T = 1: n1 = -n0 W/p_n (local), T1 = 0
        n0 = float(density)
        p_n = 1.0 if GASES[gas]["pressure"] == "ideal" else _enskog_elastic_p_n(n0, 1.0)
        return {"n_response": (-n0 / p_n * np.ones_like(k)).tolist(), "T_response": np.zeros_like(k).tolist(),
                "gamma": 0.0, "xi": None, "shift": n0 / p_n}
    model = DeltaModel(alpha, delta, density, dim=3, **GASES[gas])
    s = model.reference_state()
    n_resp = -(s.gamma / (1 + s.xi**2 * k**2) + s.rho_shift)
    T_resp = -(s.n0 + s.p_n * n_resp) / s.p_T
    return {"n_response": n_resp.tolist(), "T_response": T_resp.tolist(), "gamma": s.gamma, "xi": s.xi,
            "shift": s.rho_shift}


def _enskog_elastic_p_n(n0: float, T: float) -> float:
    """d p/d n of elastic hard spheres (`kinetics.enskog_pressure` with alpha = 1, delta = 0)."""
    from ..theory.kinetics import enskog_pressure

    h = 1e-6 * n0
    return float(enskog_pressure(n0 + h, T, alpha=1.0, delta=0.0, dim=3)
                 - enskog_pressure(n0 - h, T, alpha=1.0, delta=0.0, dim=3)) / (2 * h)


def _fit(k: np.ndarray, y: np.ndarray, err: np.ndarray) -> tuple[float | None, float | None, float | None, str]:
    """gamma, xi, s from y = -(gamma/(1 + xi^2 k^2) + s), weighted least squares over xi^2 > 0."""
    from scipy.optimize import minimize_scalar

    w = 1.0 / np.where(np.isfinite(err) & (err > 0), err, np.nanmax(err) if np.any(np.isfinite(err)) else 1.0)

    def linear(x2):  # for fixed xi^2 the model is linear in (gamma, s)
        A = -np.stack([1 / (1 + x2 * k**2), np.ones_like(k)], 1)
        coef, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
        return coef, float(np.sum(((A @ coef - y) * w) ** 2))

    if k.size < 3:
        return None, None, None, "fewer than 3 modes: gamma, xi and s are not all determined"
    grid = np.geomspace(1e-3, 1e4, 400) / float(np.min(k)) ** 2
    chi = [linear(x2)[1] for x2 in grid]
    i = int(np.argmin(chi))
    if i in (0, grid.size - 1):
        return None, None, None, "the best xi^2 lies at the edge of the searched range: not determined by the data"
    res = minimize_scalar(lambda t: linear(math.exp(t))[1], bracket=(math.log(grid[i - 1]), math.log(grid[i]),
                                                                      math.log(grid[i + 1])))
    x2 = math.exp(res.x)
    (gamma, s), _ = linear(x2)
    return float(gamma), math.sqrt(x2), float(s), "fitted (weighted least squares)"


def measure_gas_response(*, alpha: float, delta: float, density: float, box: float = 24.0, modes=(1, 2, 3),
                         w0: float = 0.15, realisations: int = 4, duration: float = 2e4,
                         equilibrate: float = 1000.0, seed: int = 0, executor=None, workers: int | None = None,
                         store=None, progress: bool = False, cell_size: float = 1.0) -> GasResponse:
    """MD of the gas in W(z) = w0 sum_m cos(2 pi m z/L) in an L^3 periodic box (module
    docstring): the measured n1_k/W_k, T1_k/W_k per mode with realisation errors, the fitted
    gamma, xi, shift, and the kinetic theory's values for the three gases beside them."""
    from ..md import MDConfig, run_ensemble
    from ..md.cells import CellGrid
    from ..md.fields import CellFields
    from .phoresis import GASES

    L = positive("box", box)
    w0 = positive("w0", w0)
    density = positive("density", density)
    duration = positive("duration", duration)
    modes_list = [int(m) for m in modes] if not isinstance(modes, int | float) else []
    if not modes_list or any(m < 1 for m in modes_list) or len(set(modes_list)) != len(modes_list):
        raise GrainflowInputError(f"modes must be distinct positive integers, got {modes!r}")
    if not isinstance(realisations, int) or isinstance(realisations, bool) or realisations < 1:
        raise GrainflowInputError(f"realisations must be a positive integer, got {realisations!r}")
    grid = CellGrid(L, L, L, cell_size=cell_size)
    z = grid.centres()[2]
    if max(modes_list) > z.size // 4:
        raise GrainflowInputError(f"modes up to {max(modes_list)} need at least {4 * max(modes_list)} cells along z, "
                                  f"the box has {z.size}")
    k = 2 * math.pi * np.asarray(modes_list, dtype=float) / L
    Wz = w0 * np.cos(np.outer(k, z)).sum(0)
    shape = tuple(len(c) for c in grid.centres())
    values = np.broadcast_to(Wz[None, None, :], shape).copy()
    n_particles = int(round(density * L**3))
    config = MDConfig(n_particles=n_particles, lengths=(L, L, L), alpha=alpha, delta=delta, potential=values,
                      cell_size=cell_size, block=duration / 10)
    t0 = time.perf_counter()
    res = run_ensemble(config, realisations, seed=seed, equilibrate=equilibrate, duration=duration,
                       executor=executor, store=store, workers=workers, progress=progress,
                       description=f"gas response ({len(modes_list)} modes)")
    rows_n, rows_T, prof_n, prof_T = [], [], [], []
    cells = CellFields.from_datasets(res.datasets)  # the one reader of the measured integrals
    for r in range(cells.realisations):
        t = float(cells.time[r])
        count = cells.count[r].sum((0, 1))
        kin = cells.kinetic[r].sum((0, 1))
        p = np.stack([cells.momentum[r, a].sum((0, 1)) for a in range(3)])
        n_z = count / (t * shape[0] * shape[1] * cell_size**3)
        T_z = (2.0 / 3.0) * (kin / count - 0.5 * ((p / count) ** 2).sum(0))
        prof_n.append(n_z)
        prof_T.append(T_z)
        proj = 2.0 / z.size * np.cos(np.outer(k, z))        # cos-coefficient of each mode
        rows_n.append(proj @ n_z / w0)
        rows_T.append(proj @ T_z / w0)
    An, AT = np.array(rows_n), np.array(rows_T)

    def mean_err(a):
        err = a.std(0, ddof=1) / math.sqrt(a.shape[0]) if a.shape[0] > 1 else np.full(a.shape[1], np.nan)
        return a.mean(0), err
    n_resp, n_err = mean_err(An)
    T_resp, T_err = mean_err(AT)
    gamma, xi, shift, note = _fit(k, n_resp, n_err)
    theory = {}
    for gas in GASES:
        try:
            theory[gas] = response_theory(alpha, delta, n_particles / L**3, k, gas)
        except GrainflowInputError as exc:
            theory[gas] = {"error": str(exc)}
    profiles = xr.Dataset({"n": (("realisation", "z"), np.array(prof_n)), "T": (("realisation", "z"), np.array(prof_T)),
                           "W": ("z", Wz)}, coords={"z": z})
    return GasResponse(alpha=float(alpha), delta=float(delta), density=n_particles / L**3, box=L, modes=modes_list,
                       k=k.tolist(), w0=w0, n_response=n_resp.tolist(), n_response_err=n_err.tolist(),
                       T_response=T_resp.tolist(), T_response_err=T_err.tolist(), gamma=gamma, xi=xi, shift=shift,
                       fit_note=note, theory=theory, realisations=len(res.datasets), duration=duration,
                       seed=int(seed), events=int(sum(int(ds.attrs["events"]) for ds in res.datasets)),
                       wall_seconds=time.perf_counter() - t0, profiles=profiles)

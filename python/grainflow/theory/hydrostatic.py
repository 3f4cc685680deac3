"""The local-density law: the density of a gas at rest and at uniform temperature in a
static potential, from the hydrostatic balance grad p = -n grad W (Eq. hydrostatic0 of
the paper at all orders in W, with the pressure p(n, T) of the gas).

With h(n) = integral of (1/n) dp/dn dn (the enthalpy per particle at fixed T) the balance
integrates to h(n(r)) + W(r) = C, the constant fixed by the mean density. For the ideal
gas h = T ln n and this is the barometric law n ~ exp(-W/T); for hard disks (Henderson)
or spheres (Carnahan-Starling) with the Delta model's Enskog pressure
(`DeltaModel(pressure="enskog")`) the dense wells hold fewer particles than the
barometric law puts there.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..errors import GrainflowInputError

#: points of the tabulated h(n) (log-spaced in n): interpolation error ~1e-9 relative
TABLE_POINTS = 20_001


def local_density(W, model, *, mean_density: float | None = None, temperature: float | None = None) -> np.ndarray:
    """n(r) solving h(n) + W = C on the cells of W (any shape, equal cell volumes), with
    mean(n) = `mean_density` (default `model.density`) and T = `temperature` (default
    the model's T_st). `model` is a `DeltaModel`: its `p(n, T)` is the equation of state
    (ideal or Enskog with Henderson's / Carnahan-Starling's contact value)."""
    W = np.asarray(W, dtype=float)
    if W.size == 0 or not np.all(np.isfinite(W)):
        raise GrainflowInputError("W must be a non-empty array of finite values")
    n0 = float(model.density if mean_density is None else mean_density)
    T = float(model.steady_temperature if temperature is None else temperature)
    if not (n0 > 0 and T > 0 and math.isfinite(n0) and math.isfinite(T)):
        raise GrainflowInputError(f"mean_density and temperature must be positive, got {n0}, {T}")
    if model.pressure == "ideal":  # closed form, no table
        w = -(W - W.min()) / T
        n = np.exp(w)
        return n * (n0 / n.mean())
    u, h = _enthalpy_table(model, T, n0, float(W.max() - W.min()))

    def n_of(C):
        return np.exp(np.interp(C - W, h, u))

    # mean n is increasing in C: bracket between the dilute and the dense ends of the table
    lo, hi = h[0] + W.max(), h[-1] + W.min()
    f = lambda C: n_of(C).mean() - n0  # noqa: E731
    if not f(lo) < 0 < f(hi):
        raise GrainflowInputError(f"the local-density law has no solution with mean density {n0:g} "
                                  "below close packing in this potential")
    C = brentq(f, lo, hi, xtol=1e-13 * max(1.0, abs(hi)), rtol=1e-14)
    return n_of(C)


def _enthalpy_table(model, T: float, n0: float, w_range: float) -> tuple[np.ndarray, np.ndarray]:
    """(ln n, h(n)) on a log grid from far below n0 exp(-w_range/T) to 0.99 of close
    packing; dh/d(ln n) = dp/dn (central differences of model.p)."""
    from .kinetics import CLOSE_PACKING, packing_fraction

    per_particle = packing_fraction(1.0, model.diameter, model.dim)
    n_max = 0.99 * CLOSE_PACKING[model.dim] / per_particle
    n_min = n0 * math.exp(-w_range / T - 10.0)
    u = np.linspace(math.log(n_min), math.log(n_max), TABLE_POINTS)
    n = np.exp(u)
    eps = 1e-6
    p_n = np.array([(model.p(v * (1 + eps), T) - model.p(v * (1 - eps), T)) / (2 * eps * v) for v in n])
    if np.any(p_n <= 0):
        raise GrainflowInputError("the equation of state is not mechanically stable (dp/dn <= 0)")
    h = np.concatenate([[0.0], np.cumsum(0.5 * (p_n[1:] + p_n[:-1]) * np.diff(u))])
    return u, h

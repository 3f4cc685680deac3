"""Power laws read off data: local log-log slopes and fitted asymptotes.

Used to establish, not assume, laws like u_kin ~ xi^2 (xi -> 0) and
u_kin ~ xi^-2 (xi -> infinity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import GrainflowInputError


@dataclass(frozen=True)
class PowerLaw:
    """y ~ prefactor * x**exponent fitted on [x_min, x_max]."""

    exponent: float
    prefactor: float
    x_min: float
    x_max: float

    def __call__(self, x):
        return self.prefactor * np.asarray(x, dtype=float) ** self.exponent


def fit_power_law(x, y) -> PowerLaw:
    """Least-squares line through (log x, log |y|)."""
    x, y = np.asarray(x, dtype=float), np.abs(np.asarray(y, dtype=float))
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        raise GrainflowInputError("a power-law fit needs at least two positive points")
    slope, intercept = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return PowerLaw(float(slope), float(np.exp(intercept)), float(x[ok].min()), float(x[ok].max()))


def asymptotes(x, y, decades: float = 1.0) -> tuple[PowerLaw, PowerLaw]:
    """Power laws fitted over the first and over the last `decades` of x."""
    x = np.asarray(x, dtype=float)
    if x.min() <= 0 or np.log10(x.max() / x.min()) < 2 * decades:
        raise GrainflowInputError(f"x must span at least {2 * decades:g} decades to fit both asymptotes")
    lo = x <= x.min() * 10**decades
    hi = x >= x.max() / 10**decades
    y = np.asarray(y, dtype=float)
    return fit_power_law(x[lo], y[lo]), fit_power_law(x[hi], y[hi])


def end_slopes(x, y, *, known: tuple[float | None, float | None] = (None, None), tol: float = 0.05) -> dict:
    """The asymptotic exponents a scan can claim: the local log-log slope at each end of
    the scanned range (one-sided difference of the last two points), with the known law
    where the caller knows it and whether the local slope has converged to it (within
    `tol`); also the power laws fitted over the first and the last decade, which lag
    behind the asymptote when it is approached slowly (the Janus intruder's xi^3).

    Keys: slope_small_xi, slope_large_xi (local), law_small_xi, law_large_xi (or None),
    slope_small_xi_converged, slope_large_xi_converged (None without a law),
    slope_small_xi_fit, slope_large_xi_fit (None below two decades)."""
    x, y = np.asarray(x, dtype=float), np.abs(np.asarray(y, dtype=float))
    if x.size < 2 or np.any(x <= 0) or np.any(y <= 0):
        raise GrainflowInputError("end slopes need at least two points with x > 0 and y != 0")
    lx, ly = np.log(x), np.log(y)
    small = float((ly[1] - ly[0]) / (lx[1] - lx[0]))
    large = float((ly[-1] - ly[-2]) / (lx[-1] - lx[-2]))
    out: dict = {"slope_small_xi": small, "slope_large_xi": large,
                 "law_small_xi": known[0], "law_large_xi": known[1],
                 "slope_small_xi_converged": None if known[0] is None else bool(abs(small - known[0]) < tol),
                 "slope_large_xi_converged": None if known[1] is None else bool(abs(large - known[1]) < tol),
                 "slope_small_xi_fit": None, "slope_large_xi_fit": None}
    if np.log10(x.max() / x.min()) >= 2:
        lo, hi = asymptotes(x, y)
        out.update(slope_small_xi_fit=lo.exponent, slope_large_xi_fit=hi.exponent)
    return out


def refined_maximum(f, x_grid, y_grid, *, log: bool = True) -> tuple[float, float]:
    """The maximum of f found by a bounded scalar optimisation (Brent) between the grid
    neighbours of the largest sampled value, in log x when `log`: (x_max, f(x_max)).
    A maximum at an end of the grid is returned as sampled (it is not bracketed)."""
    from scipy.optimize import minimize_scalar

    x_grid, y_grid = np.asarray(x_grid, dtype=float), np.asarray(y_grid, dtype=float)
    i = int(np.argmax(y_grid))
    if i == 0 or i == x_grid.size - 1:
        return float(x_grid[i]), float(y_grid[i])
    to_x = np.exp if log else (lambda s: s)
    lo, hi = (np.log(x_grid[i - 1]), np.log(x_grid[i + 1])) if log else (x_grid[i - 1], x_grid[i + 1])
    res = minimize_scalar(lambda s: -float(f(float(to_x(s)))), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-6})
    x_best = float(to_x(res.x))
    y_best = -float(res.fun)
    if y_best < y_grid[i]:  # never report less than what was sampled
        return float(x_grid[i]), float(y_grid[i])
    return x_best, y_best

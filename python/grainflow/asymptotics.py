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


def local_slopes(x, y) -> np.ndarray:
    """d log y / d log x by centred differences."""
    return np.gradient(np.log(np.abs(np.asarray(y, dtype=float))), np.log(np.asarray(x, dtype=float)))

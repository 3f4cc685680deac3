"""One mode of W at +w0 and -w0, shared by the response and flux experiments: the potential, the
odd/even split of a measured amplitude, the mean and error over realisations, the elastic
control's dilute transport."""

from __future__ import annotations

import math

import numpy as np


def odd_even(plus, minus, w0: float) -> tuple[np.ndarray, np.ndarray]:
    """The parts of an amplitude measured at +w0 and -w0 per unit w0: odd = (A+ - A-)/(2 w0),
    even = (A+ + A-)/(2 w0). For A = a1 w0 + a2 w0^2 + a3 w0^3: odd = a1 + a3 w0^2, even = a2 w0."""
    plus, minus = np.asarray(plus, dtype=float), np.asarray(minus, dtype=float)
    return (plus - minus) / (2 * w0), (plus + minus) / (2 * w0)


def _mean_err(values: np.ndarray) -> tuple[float, float]:
    values = np.asarray(values, dtype=float)
    err = float(values.std(ddof=1) / math.sqrt(values.size)) if values.size > 1 else float("nan")
    return float(values.mean()), err


def _elastic_dilute(n0: float, dim: int) -> tuple[float, float]:
    """(shear viscosity, mean free path) of dilute elastic hard disks or spheres at T = m = sigma = 1
    (Chapman-Enskog, first approximation): eta = sqrt(1/pi)/2 and lambda = 1/(2 sqrt(2) n) in 2D,
    eta = (5/16) sqrt(1/pi) and lambda = 1/(sqrt(2) pi n) in 3D."""
    if dim == 2:
        return 0.5 / math.sqrt(math.pi), 1.0 / (2 * math.sqrt(2) * n0)
    return 5.0 / 16.0 / math.sqrt(math.pi), 1.0 / (math.sqrt(2) * math.pi * n0)


def _cosine_values(x, *rest, w0, k):
    return w0 * np.cos(k * np.asarray(x, dtype=float)) + 0.0 * sum(np.asarray(r, dtype=float) for r in rest)


def _cosine(w0: float, k: float):
    """W = w0 cos(k x) of the box-corner coordinates (picklable: a worker builds its cells)."""
    from functools import partial

    return partial(_cosine_values, w0=w0, k=k)

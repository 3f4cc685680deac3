"""The statistics every estimator shares: one noise-corrected kinetic sum, one jackknife."""

from __future__ import annotations

import numpy as np


def kinetic_sums(n: np.ndarray, j: np.ndarray, *, corrected: bool = True) -> tuple[float, float]:
    """(sum_c |j_c|^2 / n_c, sum_c n_c) over cells of the ensemble means of n (R, cells...)
    and j (R, D, cells...), the two sums of Eq. (ukin): u_kin^2 = first / second. With
    `corrected` (and R > 1), |mean j|^2 is replaced by |mean j|^2 - var(mean j), the
    square of a noisy mean being biased up by its variance. Every u_kin of grainflow
    (MD and theory, 2D and 3D) is this function."""
    R = n.shape[0]
    nb, jb = n.mean(0), j.mean(0)
    j2 = np.sum(jb**2, axis=0)
    if corrected and R > 1:
        j2 = j2 - np.sum(j.var(0, ddof=1), axis=0) / R
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(np.where(nb > 0, j2 / nb, 0.0).sum()), float(nb.sum())


#: below this many effective samples an error is flagged as resting on too few
FEW_SAMPLES = 8
#: the fewest independent samples a jackknife error is given for (below: NaN)
JACKKNIFE_MIN = 3


def jackknife(values: np.ndarray, estimator):
    """The estimate `estimator(values)` and its delete-one jackknife standard error over
    axis 0 (independent realisations or blocks): sqrt((R-1)/R sum (e_(r) - mean e_())^2).
    Scalar or array-valued estimators alike; the error is NaN below `JACKKNIFE_MIN` samples.
    The one jackknife of grainflow (every estimator below and `response_coefficients`)."""
    R = values.shape[0]
    full = np.asarray(estimator(values), dtype=float)
    if R < JACKKNIFE_MIN:
        err = np.full(full.shape, np.nan)
    else:
        loo = np.array([estimator(np.delete(values, r, axis=0)) for r in range(R)], dtype=float)
        err = np.sqrt((R - 1) / R * np.sum((loo - loo.mean(axis=0)) ** 2, axis=0))
    if full.ndim == 0:
        return float(full), float(err)
    return full, err




"""Errors from the blocks inside each realisation.

A realisation measured by `md.ensemble` keeps the low Fourier modes of each of its blocks'
fields (`block_modes_re`/`_im`: n, j, e per block). A projection of j onto a band-limited
shape is then known per block, so its error can use the R x B blocks, not only the R
realisations: a jackknife over 4 values is itself uncertain by ~40 %.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GrainflowInputError
from .statistics import FEW_SAMPLES, jackknife


def _window_spectrum(field: np.ndarray, K: int) -> tuple[np.ndarray, float]:
    """The Fourier coefficients |m_i| <= K of a cell field (normalised as the blocks' modes)
    and the fraction of its power outside that window."""
    F = np.fft.fftn(field) / field.size
    index = np.ix_(*[np.arange(-K, K + 1) % n for n in field.shape])
    inside = F[index]
    window = np.zeros(field.shape, dtype=bool)
    window[index] = True
    # the power outside summed directly (total - inside would leave round-off of 1e-16)
    outside = float(np.sum(np.abs(F[~window]) ** 2))
    total = float(np.sum(np.abs(F) ** 2))
    return inside, (outside / total if total > 0 else 0.0)


def autocorrelation_time(series: np.ndarray) -> tuple[float, float]:
    """(lag-1 autocorrelation, integrated autocorrelation time) of block series
    (realisations, blocks), mean-subtracted per realisation: tau = 1 + 2 sum_k rho_k,
    summed while rho_k > 0 (Sokal's window, the first non-positive lag ends it); tau = 1
    for independent blocks, at least 1."""
    x = np.asarray(series, dtype=float)
    x = x - x.mean(axis=1, keepdims=True)
    var = float(np.sum(x * x))
    if var == 0 or x.shape[1] < 3:
        return float("nan"), 1.0
    rhos = []
    for lag in range(1, x.shape[1] // 2 + 1):
        rhos.append(float(np.sum(x[:, :-lag] * x[:, lag:])) / var)
    tau = 1.0
    for r in rhos:
        if r <= 0:
            break
        tau += 2 * r
    return rhos[0], max(tau, 1.0)


def block_mode_amplitude(datasets, mode_shape, *, weight: str = "density", n0: float | None = None) -> dict | None:
    """The amplitude of the measured flow along `mode_shape` (D arrays per cell), with an
    error from all R x B blocks of the realisations (None when the datasets carry no
    blocks, or the shape is not band-limited within their stored modes).

    weight="density": A = sum(j . s) / sum(n |s|^2), `flow_estimators`' mode_amplitude;
    weight="uniform": A = sum(j . s) / (n0 sum |s|^2), `flow_estimates`' (v = j/n0).
    Sums by Parseval over the stored modes (exact for such a shape). The value pooled over
    blocks (time-weighted) is the full-run value. Error: the delete-one-block jackknife of
    the ratio of the pooled sums, times sqrt(tau) with tau the integrated autocorrelation
    time of the blocks' numerators (1 when blocks are independent). `effective_samples` =
    R B / tau; `few_samples` when that is below FEW_SAMPLES."""
    datasets = list(datasets)
    if not datasets or any("block_modes_re" not in ds for ds in datasets):
        return None
    first = datasets[0]
    shape = first["n"].shape
    D = len(shape)
    s = np.stack([np.asarray(c, dtype=float) for c in mode_shape])
    if s.shape != (D, *shape):
        raise GrainflowInputError(f"mode_shape must hold {D} arrays of shape {shape}, got {s.shape}")
    K = (first.sizes[f"m_{first['n'].dims[0]}"] - 1) // 2
    s_hat, s_out = zip(*(_window_spectrum(c, K) for c in s), strict=True)
    s2_hat, s2_out = _window_spectrum(np.sum(s * s, axis=0), K)
    if max(*s_out, s2_out) > 1e-20:
        return None  # not band-limited within the stored window: no exact block projection
    cells = math.prod(shape)
    nums, dens, taus = [], [], []
    for ds in datasets:
        modes = ds["block_modes_re"].values + 1j * ds["block_modes_im"].values  # (B, 2 + D, m...)
        n_hat, j_hat = modes[:, 0], modes[:, 1:1 + D]
        box_axes = tuple(range(1, D + 1))
        num = cells * np.real(np.sum([np.sum(j_hat[:, k] * np.conj(s_hat[k]), axis=box_axes) for k in range(D)],
                                     axis=0))
        if weight == "density":
            den = cells * np.real(np.sum(n_hat * np.conj(s2_hat), axis=tuple(range(1, D + 1))))
        elif weight == "uniform":
            if n0 is None:
                raise GrainflowInputError("weight='uniform' needs n0")
            den = np.full(num.shape, float(n0) * float(np.sum(s * s)))
        else:
            raise GrainflowInputError(f"weight must be 'density' or 'uniform', got {weight!r}")
        nums.append(num)
        dens.append(den)
        taus.append(ds["block_time"].values)
    if len({len(t) for t in taus}) != 1:
        return None  # realisations of different block counts: pool them by realisation instead
    tau_w = np.asarray(taus)
    num_rb, den_rb = np.asarray(nums) * tau_w, np.asarray(dens) * tau_w  # (R, B), time-weighted
    R, B = num_rb.shape
    samples = np.stack([num_rb.ravel(), den_rb.ravel()], axis=1)
    value, err = jackknife(samples, lambda x: x[:, 0].sum() / x[:, 1].sum())
    lag1, tau = autocorrelation_time(num_rb / tau_w)
    effective = R * B / tau
    return {"value": value, "err": err * math.sqrt(tau), "err_independent_blocks": err, "realisations": R,
            "blocks": B, "lag1_autocorrelation": lag1, "autocorrelation_time_blocks": tau,
            "effective_samples": effective, "few_samples": bool(effective < FEW_SAMPLES)}

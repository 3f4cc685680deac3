"""The gas's linear response to the two-mode W measured from cell fields (MD or theory alike)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import GrainflowInputError
from .statistics import jackknife


def _stack(a, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3:
        raise GrainflowInputError(f"{name} must have shape (nx, ny) or (realisations, nx, ny), got {arr.shape}")
    return arr



def response_coefficients(n, jx, jy, e, *, x, y, lengths, w0: float, state, mass: float = 1.0) -> dict:
    """The gas's linear response to the two modes of W = -W0 [cos(kx x) + cos(ky y)],
    and the xi and gamma it implies (Eqs. rhodef, heatlin, hydrostatic1).

    From the cells: n_k = 2 sum(n cos(k.r)) / cells and T_k = 2 sum(T cos(k.r)) / cells
    with T = e/n - m |u|^2/2 per cell (cells never visited count as the mean T): the
    cosine coefficients of n1 and T1, exact for linear fields (products of two modes
    have no component on either mode). Meant for weak W0, where every cell is visited. Eq. (rhodef) gives the
    auxiliary field's coefficient,
    rho_k = -p_T (mu n_k + kappa T_k) / (p_n kappa - p_T mu), and Eq. (heatlin) says
    rho_k = -g_k W_k with g_k = gamma / (1 + xi^2 k^2), W_k = -W0. Two modes give g_kx,
    g_ky, hence xi^2 = (g_kx - g_ky) / (g_ky ky^2 - g_kx kx^2) and gamma = g_kx (1 + xi^2 kx^2).
    The flow depends on W only through g_kx - g_ky (the constant part of rho is
    baroclinically inert), and by the first form of Eq. (rhodef), rho_k = n_k - c W0 with
    c = n0 kappa / (p_n kappa - p_T mu), the same for both modes, so

        g_difference = (n_kx - n_ky) / W0

    is coefficient-free: the baroclinic source measured from the density alone (the
    barometric nonlinearity exp(-W/T) is the same for both modes and cancels too). The
    individual g_k, xi and gamma go through the temperature (second form of Eq. rhodef),
    which needs the equation of state p_n, p_T and mu/kappa of `state`;
    `g_difference_temperature` = g_kx - g_ky that way. The two agree for any field that
    obeys Eq. (hydrostatic1) with that equation of state.

    Fields (R, nx, ny) or (nx, ny); errors by jackknife over realisations (R >= 3)."""
    n, jx, jy, e = (_stack(a, k) for a, k in ((n, "n"), (jx, "jx"), (jy, "jy"), (e, "e")))
    Lx, Ly = (float(v) for v in lengths)
    kx, ky = 2 * np.pi / Lx, 2 * np.pi / Ly
    X, Y = np.meshgrid(np.asarray(x, float), np.asarray(y, float), indexing="ij")
    modes = {"x": np.cos(kx * X), "y": np.cos(ky * Y)}
    cells = X.size
    w0 = float(w0)
    if w0 == 0:
        raise GrainflowInputError("w0 = 0: there is no response to measure")
    ratio_mu = state.mu0 / state.kappa0
    stacked = np.stack([n, jx, jy, e], axis=1)

    def coeffs(s):
        nb, jxb, jyb, eb = (s[:, k].mean(0) for k in range(4))
        # n != 0, not n > 0: a linear-response theory field may be negative somewhere, and
        # e/n still returns its T there exactly
        visited = nb != 0
        with np.errstate(invalid="ignore", divide="ignore"):
            T = np.where(visited, eb / nb - 0.5 * mass * (jxb**2 + jyb**2) / nb**2, 0.0)
        T_bar = float(T[visited].mean())
        T = np.where(visited, T, T_bar)  # an unvisited cell carries no information
        out = {}
        for key, c in modes.items():
            n_k = 2 * float((nb * c).sum()) / cells
            T_k = 2 * float((T * c).sum()) / cells
            # rho_k = -g_k W_k with W_k = -w0  =>  g_k = rho_k / w0
            rho_k = -state.p_T * (ratio_mu * n_k + T_k) / (state.p_n - state.p_T * ratio_mu)
            out[key] = (n_k, T_k, rho_k / w0)
        gx, gy = out["x"][2], out["y"][2]
        den = gy * ky**2 - gx * kx**2
        xi2 = (gx - gy) / den if den != 0 else float("nan")
        gamma = gx * (1 + xi2 * kx**2)
        return np.array([out["x"][0], out["y"][0], out["x"][1], out["y"][1], gx, gy,
                         math.sqrt(xi2) if xi2 > 0 else float("nan"), gamma,
                         (out["x"][0] - out["y"][0]) / w0, gx - gy])

    names = ("n_kx", "n_ky", "T_kx", "T_ky", "g_kx", "g_ky", "xi", "gamma", "g_difference",
             "g_difference_temperature")
    full, err = jackknife(stacked, coeffs)
    result = {}
    for k, v, s in zip(names, full, err, strict=False):
        result[k] = float(v)
        result[f"{k}_err"] = float(s)
    return result



"""One set of flow estimators for MD and every theory alike (conventions.md,
"Comparing a flow with a theory").

Input: per-cell fields on the MD cell grid, stacked over realisations (axis 0): the
number density n, the momentum density per mass j = n u (jx, jy) and the kinetic
energy density per mass e = n (T + m |u|^2 / 2) (D = 2). A theory is one
"realisation" (R = 1): no noise correction, no error. For R >= 3 the non-linear
estimators carry jackknife errors from the spread between realisations.

Estimators (sums over cells c, cell area h^2):

- `u_kin`: Eq. (ukin) with the local density, u_kin^2 = sum |j|^2/n / sum n, where
  for R > 1 |mean j|^2 is replaced by |mean j|^2 - var(mean j) (the square of a noisy
  mean overestimates |j|^2 by its variance).
- `mode_amplitude`: A = sum(j . s) / sum(n |s|^2) with the perturbative two-mode shape
  s = (Lx sin(kx x) cos(ky y), -Ly cos(kx x) sin(ky y)), Eq. (upart).
- `hydro_field_amplitude`: the same with s = the nonlinear hydrodynamic velocity field
  (exactly 1 for the hydro solution itself).
- `correlation_mode`, `correlation_hydro`: the density-weighted cosine
  sum(j . s) / sqrt(sum(|j|^2/n) sum(n |s|^2)), noise-corrected like u_kin.
- `density_contrast` (max - min)/mean, `density_ratio` n_max/n_min and
  `temperature_range` T_max - T_min, all on coarse blocks of `coarse` cells (so that
  the empty cells of a finite MD run do not decide them; the theory gets the same blocks).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

from .errors import GrainflowInputError
from .md.simulation import dataset_config
from .potentials import two_mode_shape  # noqa: F401  (re-exported: the estimators' projection direction)


def _stack(a, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3:
        raise GrainflowInputError(f"{name} must have shape (nx, ny) or (realisations, nx, ny), got {arr.shape}")
    return arr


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



def coarse_blocks(field: np.ndarray, block: tuple[int, int]) -> np.ndarray:
    """Sum of a (..., nx, ny) field over blocks of bx x by cells (edge cells dropped if
    the block does not divide the grid)."""
    bx, by = block
    nx, ny = field.shape[-2:]
    mx, my = nx // bx, ny // by
    f = field[..., : mx * bx, : my * by]
    return f.reshape(*f.shape[:-2], mx, bx, my, by).sum(axis=(-3, -1))


def default_block(shape: tuple[int, int]) -> tuple[int, int]:
    """Blocks of Ly/8 on a side (8 blocks across the shorter side), at least one cell."""
    nx, ny = shape
    side = max(1, min(nx, ny) // 8)
    return side, side


def flow_estimators(n, jx, jy, e, *, mode_shape, hydro_velocity=None, mass: float = 1.0,
                    block: tuple[int, int] | None = None) -> dict:
    """All estimators of one field set (see the module docstring), with `_err` for R >= 3.

    n, jx, jy, e: (nx, ny) or (R, nx, ny) per-cell fields; mode_shape: (sx, sy) per cell;
    hydro_velocity: (ux, uy) per cell or None."""
    n, jx, jy, e = (_stack(a, k) for a, k in ((n, "n"), (jx, "jx"), (jy, "jy"), (e, "e")))
    if not (n.shape == jx.shape == jy.shape == e.shape):
        raise GrainflowInputError(f"fields of different shapes: {n.shape}, {jx.shape}, {jy.shape}, {e.shape}")
    R = n.shape[0]
    stacked = np.stack([n, jx, jy, e], axis=1)  # (R, 4, nx, ny)
    sx, sy = (np.asarray(s, float) for s in mode_shape)
    shapes: dict[str, tuple[np.ndarray, ...]] = {"mode": (sx, sy)}
    if hydro_velocity is not None:
        shapes["hydro"] = tuple(np.asarray(s, float) for s in hydro_velocity)
    for key, (a, b) in shapes.items():
        if a.shape != n.shape[1:] or b.shape != n.shape[1:]:
            raise GrainflowInputError(f"the {key} shape is {a.shape}, the fields are {n.shape[1:]}")

    def j2_over_n(s):
        return kinetic_sums(s[:, 0], s[:, 1:3])

    def u_kin_sq(s):
        num, den = j2_over_n(s)
        return num / den

    def amplitude(s, shape):
        a, b = shape
        nb = s[:, 0].mean(0)
        return float((s[:, 1].mean(0) * a + s[:, 2].mean(0) * b).sum() / (nb * (a * a + b * b)).sum())

    def correlation(s, shape):
        a, b = shape
        nb = s[:, 0].mean(0)
        num = float((s[:, 1].mean(0) * a + s[:, 2].mean(0) * b).sum())
        jj, _ = j2_over_n(s)
        ss = float((nb * (a * a + b * b)).sum())
        return num / math.sqrt(jj * ss) if jj > 0 and ss > 0 else float("nan")

    out: dict = {"realisations": R}
    u2, u2_err = jackknife(stacked, u_kin_sq)
    u = math.sqrt(max(u2, 0.0))
    out["u_kin"] = u
    # a resolved signal: sigma(u^2)/(2u); none: the noise floor sqrt(sigma(u^2))
    out["u_kin_err"] = (math.sqrt(max(u2, 0.0) + u2_err) - u) if R >= 3 else float("nan")
    out["u_kin_squared"], out["u_kin_squared_err"] = u2, u2_err
    for key, shape in shapes.items():
        name = "mode_amplitude" if key == "mode" else "hydro_field_amplitude"
        out[name], out[f"{name}_err"] = jackknife(stacked, lambda s, sh=shape: amplitude(s, sh))
        out[f"correlation_{key}"], out[f"correlation_{key}_err"] = jackknife(
            stacked, lambda s, sh=shape: correlation(s, sh))
    if "hydro" not in shapes:
        out.update(hydro_field_amplitude=None, hydro_field_amplitude_err=None,
                   correlation_hydro=None, correlation_hydro_err=None)
    block = block or default_block(n.shape[1:])
    nbar, jxb, jyb, eb = (stacked[:, k].mean(0) for k in range(4))
    cn = coarse_blocks(nbar, block)
    cells = block[0] * block[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        cux, cuy = coarse_blocks(jxb, block) / cn, coarse_blocks(jyb, block) / cn
        cT = coarse_blocks(eb, block) / cn - 0.5 * mass * (cux**2 + cuy**2)  # D = 2
    cn = cn / cells
    finite_T = cT[np.isfinite(cT)]
    out.update(
        density_contrast=float((cn.max() - cn.min()) / cn.mean()),
        density_ratio=float(cn.max() / cn.min()) if cn.min() > 0 else float("inf"),
        density_min=float(cn.min()), density_max=float(cn.max()),
        temperature_range=float(finite_T.max() - finite_T.min()) if finite_T.size else float("nan"),
        temperature_min=float(finite_T.min()) if finite_T.size else float("nan"),
        temperature_max=float(finite_T.max()) if finite_T.size else float("nan"),
        block=list(block),
    )
    return out


def theory_energy_density(n: np.ndarray, ux: np.ndarray, uy: np.ndarray, T: np.ndarray, mass: float = 1.0):
    """e = n (T + m |u|^2 / 2) (D = 2), the MD cell's kinetic-energy density per mass unit
    convention of `Simulation.fields` (T = e/n - m |u|^2/2)."""
    return n * (T + 0.5 * mass * (ux**2 + uy**2))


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


# --- ensembles of MD realisations (datasets of `Simulation.fields`), 2D and 3D ----------
#
# Every estimator below works on the per-realisation momentum density j = (time
# integral of the momentum in the cell) / (measured time x cell area), which is exact
# and defined in every cell (an empty cell has j = 0, not 0/0). Uncertainties come from
# the spread between independent realisations (jackknife for the non-linear ones).


def _realization_arrays(datasets) -> dict:
    """Stack n, j per axis (jx, jy[, jz]), kinetic-energy density of R realisations:
    arrays (R, nx, ny[, nz])."""
    datasets = list(datasets)
    if len(datasets) < 2:
        raise GrainflowInputError("ensemble statistics need at least two realisations")
    shapes = {ds["n"].shape for ds in datasets}
    if len(shapes) != 1:
        raise GrainflowInputError(f"realisations on different grids: {sorted(shapes)}")
    first = datasets[0]
    axes = tuple(first["n"].dims)
    config = dataset_config(first)
    h = float(config["cell_size"])
    keys = ["n", *(f"j{ax}" for ax in axes), "e"]
    sources = ["count_integral", *(f"p{ax}_integral" for ax in axes), "kinetic_integral"]
    out: dict = {k: [] for k in keys}
    for ds in datasets:
        scale = 1.0 / (float(ds.attrs["measured_time"]) * h ** len(axes))
        for k, src in zip(keys, sources, strict=True):
            out[k].append(ds[src].values * scale)
    arrays: dict[str, Any] = {k: np.asarray(v) for k, v in out.items()}
    arrays.update({ax: first[ax].values for ax in axes})
    arrays.update(h=h, mass=float(config["mass"]), axes=axes, lengths=tuple(config["lengths"]),
                  R=len(datasets), first=first, datasets=datasets)
    return arrays


def ensemble_fields(datasets) -> xr.Dataset:
    """Ensemble-mean fields per cell with standard errors from the spread between
    realisations: n, momentum density jx, jy[, jz], flow ux = jx/n, ..., temperature T."""
    a = _realization_arrays(datasets)
    R, m, axes = a["R"], a["mass"], a["axes"]
    D = len(axes)
    keys = ["n", *(f"j{ax}" for ax in axes), "e"]
    mean = {k: a[k].mean(axis=0) for k in keys}
    se = {k: a[k].std(axis=0, ddof=1) / math.sqrt(R) for k in keys}
    n = mean["n"]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = {ax: mean[f"j{ax}"] / n for ax in axes}
        # T = (2/D) (<KE per particle> - m u^2/2)
        T = 2 / D * (mean["e"] / n - 0.5 * m * sum(c**2 for c in u.values()))
        u_err = {ax: se[f"j{ax}"] / n for ax in axes}
    first = a["first"]
    data = {
        "n": (axes, n, {"long_name": "number density", "units": f"sigma^-{D}"}),
        "n_err": (axes, se["n"], {"long_name": "standard error (spread between realisations)"}),
    }
    for ax in axes:
        data[f"j{ax}"] = (axes, mean[f"j{ax}"], {"long_name": f"momentum density {ax} / m"})
        data[f"j{ax}_err"] = (axes, se[f"j{ax}"], {})
    for ax in axes:
        data[f"u{ax}"] = (axes, u[ax], {"long_name": f"flow velocity {ax}"})
        data[f"u{ax}_err"] = (axes, u_err[ax], {})
    data["T"] = (axes, T, {"long_name": "granular temperature"})
    data["W"] = first["W"].variable
    attrs = {k: v for k, v in first.attrs.items()
             if k.startswith("config_") or k in ("config", "grainflow_version")}
    attrs.update(realisations=R, realizations=R, lengths=list(a["lengths"]),
                 measured_time_per_realization=float(first.attrs["measured_time"]))
    return xr.Dataset(data, coords={ax: first[ax].variable for ax in axes}, attrs=attrs)


def _u_from_u2(u2: float, err: float) -> tuple[float, float]:
    """u = sqrt(max(u2, 0)) and an error sqrt(u + err)-style: sigma/(2u) for a resolved
    signal, sqrt(err) (the noise floor) for none."""
    u = math.sqrt(max(u2, 0.0))
    return u, math.sqrt(max(u2, 0.0) + err) - u


def reflection_symmetrize(*fields: np.ndarray):
    """`reflection_symmetrize(jx, jy[, jz], W)`: average a cell vector field (its last
    D axes the box axes x, y[, z]) over the reflections x -> -x, y -> -y[, z -> -z] of
    the periodic box, if the cell potential W has all of them (returns None otherwise).
    A steady flow driven by W has the symmetries of W; the part of the noise that is
    odd under them (all but 1/2^D of it) is removed. Component k is odd under the
    reflection of axis k and even under the others."""
    *components, W = fields
    D = np.ndim(W)
    if len(components) != D:
        raise GrainflowInputError(f"reflection_symmetrize needs {D} components for a {D}D potential, "
                                  f"got {len(components)}")
    tol = 1e-12 * max(1.0, float(np.abs(W).max()))
    if not all(np.allclose(W, np.flip(W, axis=k), rtol=0, atol=tol) for k in range(D)):
        return None
    out = []
    for k, c in enumerate(components):
        c = np.asarray(c, dtype=float)
        total = np.zeros_like(c)
        for mask in range(2**D):  # every combination of reflected axes
            flipped, sign = c, 1.0
            for axis in range(D):
                if mask >> axis & 1:
                    flipped = np.flip(flipped, axis=axis - D)
                    sign = -sign if axis == k else sign
            total += sign * flipped
        out.append(total / 2**D)
    return tuple(out)


def flow_estimates(datasets, *, n0: float | None = None, kmax: int = 2, theory_shape=None,
                   symmetrize: bool = True) -> dict:
    """u_kin (Eq. ukin) of the measured flow with the noise bias removed, three ways.

    - `u_kin_cells`: K = sum_c m n_c |u_c|^2 h^D / 2 over cells (the physical flow
      kinetic energy), |j|^2 replaced by |mean j|^2 - var(mean j): the square of a
      noisy mean overestimates |u|^2 by its variance. Jackknife error.
    - `u_kin_modes`: the same on the Fourier modes |alpha|, |beta|, ... <= kmax of
      v = j/n0 (Parseval), which keeps the flow's scales and drops most of the noise.
    - `u_kin_mode` (with `theory_shape` = (sx, sy[, sz]) per cell): the projection of v
      onto that shape, signed (positive = the theory's sense of circulation), times its rms.
    Raw (uncorrected) values are reported for comparison. With `symmetrize` (and a
    potential symmetric under every axis reflection) every realisation's field is first
    averaged over those reflections (`reflection_symmetrize`). 2D and 3D alike.
    """
    a = _realization_arrays(datasets)
    if a["R"] < 3:
        raise GrainflowInputError("flow estimates need at least three realisations (the noise correction "
                                  "and its jackknife error use the spread between them)")
    axes = a["axes"]
    D = len(axes)
    jkeys = [f"j{ax}" for ax in axes]
    symmetric = None
    if symmetrize:
        symmetric = reflection_symmetrize(*(a[k] for k in jkeys), a["first"]["W"].values)
        if symmetric is not None:
            a.update(zip(jkeys, symmetric, strict=True))
    R, h = a["R"], a["h"]
    volume = float(np.prod(a["lengths"]))
    N = float(a["n"].mean(axis=0).sum() * h**D)
    n0 = N / volume if n0 is None else float(n0)
    stacked = np.stack([a["n"], *(a[k] for k in jkeys)], axis=1)  # (R, 1 + D, cells...)

    def k_cells(s, corrected=True):
        j2_over_n, _ = kinetic_sums(s[:, 0], s[:, 1:], corrected=corrected)
        return j2_over_n * h**D / N  # 2K/(mN) = u_kin^2

    u2c, u2c_err = jackknife(stacked, k_cells)
    u_cells, u_cells_err = _u_from_u2(u2c, u2c_err)
    u_cells_raw = math.sqrt(max(k_cells(stacked, corrected=False), 0.0))

    shape = a["n"].shape[1:]
    v = np.stack([a[k] for k in jkeys], axis=1) / n0  # (R, D, cells...)
    box_axes = tuple(range(-D, 0))
    c = np.fft.fftn(v, axes=box_axes) / np.prod(shape)
    keep = np.ones(shape, dtype=bool)
    for k, nk in enumerate(shape):
        wave = np.abs(np.fft.fftfreq(nk, 1.0 / nk)) <= kmax
        keep &= wave.reshape([-1 if i == k else 1 for i in range(D)])
    keep[(0,) * D] = False  # the mean flow (centre-of-mass drift) is not convection
    ck = c[:, :, keep]  # (R, D, modes)

    def k_modes(s, corrected=True):
        mean = s.mean(0)
        p = np.abs(mean) ** 2
        if corrected:
            p = p - (s.real.var(0, ddof=1) + s.imag.var(0, ddof=1)) / s.shape[0]
        return float(p.sum())

    u2m, u2m_err = jackknife(ck, k_modes)
    u_modes, u_modes_err = _u_from_u2(u2m, u2m_err)
    out = {
        "realisations": R, "realizations": R, "n0": n0, "N": N, "kmax": kmax, "symmetrized": symmetric is not None,
        "u_kin_cells": u_cells, "u_kin_cells_err": u_cells_err, "u_kin_cells_raw": u_cells_raw,
        "u_kin_cells_squared": u2c, "u_kin_cells_squared_err": u2c_err,
        "u_kin_modes": u_modes, "u_kin_modes_err": u_modes_err,
        "u_kin_modes_raw": math.sqrt(max(k_modes(ck, corrected=False), 0.0)),
        "u_kin_modes_squared": u2m, "u_kin_modes_squared_err": u2m_err,
    }
    if theory_shape is not None:
        sh = np.stack([np.asarray(s, dtype=float) for s in theory_shape])  # (D, cells...)
        if sh.shape != (D, *shape):
            raise GrainflowInputError(f"theory_shape must hold {D} arrays of shape {shape}, got {sh.shape}")
        norm = float(np.sum(sh**2))
        if norm <= 0:
            raise GrainflowInputError("theory_shape is zero everywhere")
        amp = np.sum(v * sh, axis=tuple(range(1, D + 2))) / norm
        rms = math.sqrt(norm / np.prod(shape))
        amp_err = float(amp.std(ddof=1) / math.sqrt(R))
        out.update(mode_amplitude=float(amp.mean()), mode_amplitude_err=amp_err,
                   mode_amplitude_err_realisations=amp_err, mode_amplitude_error_from="realisations",
                   mode_amplitude_effective_samples=float(R), mode_amplitude_few_samples=R < FEW_SAMPLES)
        # the blocks inside each realisation too (their fields are not symmetrised: the
        # projection onto a shape with W's symmetries is the same either way)
        blocks = block_mode_amplitude(a["datasets"], theory_shape, weight="uniform", n0=n0)
        if blocks is not None:
            out.update(mode_amplitude_err=blocks["err"], mode_amplitude_error_from="blocks",
                       mode_amplitude_effective_samples=blocks["effective_samples"],
                       mode_amplitude_few_samples=blocks["few_samples"], mode_amplitude_blocks=blocks)
        out.update(u_kin_mode=float(amp.mean() * rms), u_kin_mode_err=out["mode_amplitude_err"] * rms,
                   u_kin_mode_err_realisations=amp_err * rms)
        vbar = v.mean(0)
        num = float(np.sum(vbar * sh))
        vv = float(np.sum(vbar**2))
        noise = float(np.sum(v.var(0, ddof=1)) / R)
        out["correlation"] = num / math.sqrt(vv * norm) if vv > 0 else float("nan")
        out["correlation_noise_corrected"] = num / math.sqrt((vv - noise) * norm) if vv > noise else float("nan")
    return out


# --- errors from the blocks inside each realisation ---------------------------------------
#
# A realisation measured by `md.ensemble` keeps the low Fourier modes of each of its blocks'
# fields (`block_modes_re`/`_im`: n, j, e per block). A projection of j onto a band-limited
# shape is then known per block, so its error can use the R x B blocks, not only the R
# realisations: a jackknife over 4 values is itself uncertain by ~40 %.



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

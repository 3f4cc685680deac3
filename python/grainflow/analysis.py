"""Joining simulation and theory (the only place that imports both).

`homogeneous_comparison`: the homogeneous (W = 0) driven gas simulated with
several seeds against the Delta-model kinetic theory: temperature, kurtosis a2
and collision frequency, with standard errors from the spread between seeds.
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

from .errors import GrainflowInputError
from .kinetics import DeltaModel
from .md import MDConfig, Simulation


def henderson_chi(phi: float) -> float:
    """Contact value of the hard-disk pair correlation (Henderson)."""
    return (1 - 7 * phi / 16) / (1 - phi) ** 2


def homogeneous_comparison(*, alpha: float = 0.85, delta: float = 0.1643, n_particles: int = 100,
                           lengths=(120.0, 30.0), seeds=range(4), equilibrate: float = 2e3,
                           duration: float = 5e4) -> dict:
    """MD of the homogeneous gas vs kinetic theory (issue "kinetic theory": against simulation)."""
    temps, a2s, freqs = [], [], []
    for seed in seeds:
        cfg = MDConfig(n_particles=n_particles, lengths=tuple(lengths), alpha=alpha, delta=delta, potential="none")
        sim = Simulation(cfg, int(seed))
        sim.run(equilibrate, progress=False)
        before = sim.counts()["collisions"]
        sim.start_measuring()
        sim.run(duration, progress=False)
        m = sim.velocity_moments()
        temps.append(m["temperature"])
        a2s.append(m["a2"])
        freqs.append(2 * (sim.counts()["collisions"] - before) / (n_particles * duration))
    density = n_particles / (lengths[0] * lengths[1])
    theory = DeltaModel(alpha, delta, density)
    phi = math.pi * density / 4
    k = len(temps)

    def mean_err(v):
        return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(k)) if k > 1 else float("nan")

    T, T_err = mean_err(temps)
    a2, a2_err = mean_err(a2s)
    nu, nu_err = mean_err(freqs)
    # the Boltzmann collision frequency at the measured temperature, and its Enskog correction
    nu_boltzmann = math.sqrt(2 * math.pi) * density * math.sqrt(2 * T) * (1 - a2 / 16)
    return {
        "seeds": k, "density": density, "area_fraction": phi,
        "T_md": T, "T_md_err": T_err, "T_theory": theory.steady_temperature,
        "T_theory_with_md_a2": DeltaModel(alpha, delta, density, a2=a2).steady_temperature,
        "a2_md": a2, "a2_md_err": a2_err, "a2_theory": theory.a2,
        "collision_frequency_md": nu, "collision_frequency_md_err": nu_err,
        "collision_frequency_boltzmann": nu_boltzmann,
        "collision_frequency_enskog": nu_boltzmann * henderson_chi(phi),
        "enskog_chi": henderson_chi(phi),
    }


# --- ensembles of flow measurements ---------------------------------------------------
#
# Every estimator below works on the per-realisation momentum density j = (time
# integral of the momentum in the cell) / (measured time x cell area), which is exact
# and defined in every cell (an empty cell has j = 0, not 0/0). Uncertainties come from
# the spread between independent realisations (jackknife for the non-linear ones).


def _realization_arrays(datasets) -> dict:
    """Stack n, jx, jy, kinetic-energy density of R realisations: arrays (R, nx, ny)."""
    datasets = list(datasets)
    if len(datasets) < 2:
        raise GrainflowInputError("ensemble statistics need at least two realisations")
    shapes = {ds["n"].shape for ds in datasets}
    if len(shapes) != 1:
        raise GrainflowInputError(f"realisations on different grids: {sorted(shapes)}")
    first = datasets[0]
    h = float(first.attrs["config_cell_size"])
    out = {"n": [], "jx": [], "jy": [], "e": []}
    for ds in datasets:
        scale = 1.0 / (float(ds.attrs["measured_time"]) * h * h)
        out["n"].append(ds["count_integral"].values * scale)
        out["jx"].append(ds["px_integral"].values * scale)
        out["jy"].append(ds["py_integral"].values * scale)
        out["e"].append(ds["kinetic_integral"].values * scale)
    arrays = {k: np.asarray(v) for k, v in out.items()}
    arrays.update(x=first["x"].values, y=first["y"].values, h=h, mass=float(first.attrs["config_mass"]),
                  lengths=tuple(json.loads(first.attrs["config_lengths"])) if isinstance(first.attrs["config_lengths"], str)
                  else tuple(first.attrs["config_lengths"]), R=len(datasets), first=first)
    return arrays


def _jackknife(values: np.ndarray, estimator) -> tuple[float, float]:
    """Estimate and jackknife standard error of `estimator(values)` (axis 0 = realisations)."""
    R = values.shape[0]
    full = estimator(values)
    loo = np.array([estimator(np.delete(values, r, axis=0)) for r in range(R)])
    return float(full), float(np.sqrt((R - 1) / R * np.sum((loo - loo.mean()) ** 2)))


def ensemble_fields(datasets) -> xr.Dataset:
    """Ensemble-mean fields per cell with standard errors from the spread between
    realisations: n, momentum density jx, jy, flow ux = jx/n, uy, temperature T."""
    a = _realization_arrays(datasets)
    R, m = a["R"], a["mass"]
    mean = {k: a[k].mean(axis=0) for k in ("n", "jx", "jy", "e")}
    se = {k: a[k].std(axis=0, ddof=1) / math.sqrt(R) for k in ("n", "jx", "jy", "e")}
    n = mean["n"]
    with np.errstate(invalid="ignore", divide="ignore"):
        ux, uy = mean["jx"] / n, mean["jy"] / n
        T = mean["e"] / n - 0.5 * m * (ux**2 + uy**2)  # D = 2: T = (2/D) <KE per disk> - m u^2/2
        ux_err, uy_err = se["jx"] / n, se["jy"] / n
    dims = ("x", "y")
    first = a["first"]
    data = {
        "n": (dims, n, {"long_name": "number density", "units": "sigma^-2"}),
        "n_err": (dims, se["n"], {"long_name": "standard error (spread between realisations)"}),
        "jx": (dims, mean["jx"], {"long_name": "momentum density x / m"}), "jx_err": (dims, se["jx"], {}),
        "jy": (dims, mean["jy"], {"long_name": "momentum density y / m"}), "jy_err": (dims, se["jy"], {}),
        "ux": (dims, ux, {"long_name": "flow velocity x"}), "ux_err": (dims, ux_err, {}),
        "uy": (dims, uy, {"long_name": "flow velocity y"}), "uy_err": (dims, uy_err, {}),
        "T": (dims, T, {"long_name": "granular temperature"}),
        "W": first["W"].variable,
    }
    attrs = {k: v for k, v in first.attrs.items() if k.startswith("config_") or k == "grainflow_version"}
    attrs.update(realizations=R, lengths=list(a["lengths"]),
                 measured_time_per_realization=float(first.attrs["measured_time"]))
    return xr.Dataset(data, coords={"x": first["x"].variable, "y": first["y"].variable}, attrs=attrs)


def _u_from_u2(u2: float, err: float) -> tuple[float, float]:
    """u = sqrt(max(u2, 0)) and an error sqrt(u + err)-style: sigma/(2u) for a resolved
    signal, sqrt(err) (the noise floor) for none."""
    u = math.sqrt(max(u2, 0.0))
    return u, math.sqrt(max(u2, 0.0) + err) - u


def reflection_symmetrize(jx: np.ndarray, jy: np.ndarray, W: np.ndarray):
    """Average a cell vector field (axes -2 = x, -1 = y) over the reflections x -> -x and
    y -> -y of the periodic box, if the cell potential W has both symmetries (returns
    None otherwise). A steady flow driven by W has the symmetries of W; the part of
    the noise that is odd under them (three quarters of it) is removed."""
    if not (np.allclose(W, W[::-1, :], rtol=0, atol=1e-12 * max(1.0, np.abs(W).max()))
            and np.allclose(W, W[:, ::-1], rtol=0, atol=1e-12 * max(1.0, np.abs(W).max()))):
        return None
    fx, fy = (lambda a: a[..., ::-1, :]), (lambda a: a[..., :, ::-1])
    sx = (jx - fx(jx) + fy(jx) - fx(fy(jx))) / 4  # jx is odd under x -> -x
    sy = (jy + fx(jy) - fy(jy) - fx(fy(jy))) / 4  # jy is odd under y -> -y
    return sx, sy


def flow_estimates(datasets, *, n0: float | None = None, kmax: int = 2, theory_shape=None,
                   symmetrize: bool = True) -> dict:
    """u_kin (Eq. ukin) of the measured flow with the noise bias removed, three ways.

    - `u_kin_cells`: K = sum_c m n_c |u_c|^2 h^2 / 2 over cells (the physical flow
      kinetic energy), |j|^2 replaced by |mean j|^2 - var(mean j): the square of a
      noisy mean overestimates |u|^2 by its variance. Jackknife error.
    - `u_kin_modes`: the same on the Fourier modes |alpha|, |beta| <= kmax of v = j/n0
      (Parseval), which keeps the flow's scales and drops most of the noise.
    - `u_kin_mode` (with `theory_shape` = (sx, sy) per cell): the projection of v onto
      that shape, signed (positive = the theory's sense of circulation), times its rms.
    Raw (uncorrected) values are reported for comparison. With `symmetrize` (and a
    potential symmetric under x -> -x and y -> -y) every realisation's field is first
    averaged over those reflections (`reflection_symmetrize`).
    """
    a = _realization_arrays(datasets)
    if a["R"] < 3:
        raise GrainflowInputError("flow estimates need at least three realisations (the noise correction "
                                  "and its jackknife error use the spread between them)")
    symmetric = None
    if symmetrize:
        symmetric = reflection_symmetrize(a["jx"], a["jy"], a["first"]["W"].values)
        if symmetric is not None:
            a["jx"], a["jy"] = symmetric
    R, h = a["R"], a["h"]
    Lx, Ly = a["lengths"]
    area = Lx * Ly
    N = float(a["n"].mean(axis=0).sum() * h * h)
    n0 = N / area if n0 is None else float(n0)
    stacked = np.stack([a["n"], a["jx"], a["jy"]], axis=1)  # (R, 3, nx, ny)

    def k_cells(s, corrected=True):
        n, jx, jy = s[:, 0].mean(0), s[:, 1].mean(0), s[:, 2].mean(0)
        j2 = jx**2 + jy**2
        if corrected:
            r = s.shape[0]
            j2 = j2 - (s[:, 1].var(0, ddof=1) + s[:, 2].var(0, ddof=1)) / r
        with np.errstate(invalid="ignore", divide="ignore"):
            dens = np.where(n > 0, j2 / n, 0.0)
        return float(dens.sum() * h * h / N)  # 2K/(mN) = u_kin^2

    u2c, u2c_err = _jackknife(stacked, k_cells)
    u_cells, u_cells_err = _u_from_u2(u2c, u2c_err)
    u_cells_raw = math.sqrt(max(k_cells(stacked, corrected=False), 0.0))

    nx, ny = a["n"].shape[1:]
    v = np.stack([a["jx"], a["jy"]], axis=1) / n0  # (R, 2, nx, ny)
    c = np.fft.fft2(v, axes=(-2, -1)) / (nx * ny)
    ax, ay = np.fft.fftfreq(nx, 1.0 / nx), np.fft.fftfreq(ny, 1.0 / ny)
    keep = (np.abs(ax)[:, None] <= kmax) & (np.abs(ay)[None, :] <= kmax)
    keep[0, 0] = False  # the mean flow (centre-of-mass drift) is not convection
    ck = c[:, :, keep]  # (R, 2, modes)

    def k_modes(s, corrected=True):
        mean = s.mean(0)
        p = np.abs(mean) ** 2
        if corrected:
            p = p - (s.real.var(0, ddof=1) + s.imag.var(0, ddof=1)) / s.shape[0]
        return float(p.sum())

    u2m, u2m_err = _jackknife(ck, k_modes)
    u_modes, u_modes_err = _u_from_u2(u2m, u2m_err)
    out = {
        "realizations": R, "n0": n0, "N": N, "kmax": kmax, "symmetrized": symmetric is not None,
        "u_kin_cells": u_cells, "u_kin_cells_err": u_cells_err, "u_kin_cells_raw": u_cells_raw,
        "u_kin_cells_squared": u2c, "u_kin_cells_squared_err": u2c_err,
        "u_kin_modes": u_modes, "u_kin_modes_err": u_modes_err,
        "u_kin_modes_raw": math.sqrt(max(k_modes(ck, corrected=False), 0.0)),
        "u_kin_modes_squared": u2m, "u_kin_modes_squared_err": u2m_err,
    }
    if theory_shape is not None:
        sx, sy = (np.asarray(s, dtype=float) for s in theory_shape)
        norm = float(np.sum(sx**2 + sy**2))
        if norm <= 0:
            raise GrainflowInputError("theory_shape is zero everywhere")
        amp = np.einsum("rxy,xy->r", v[:, 0], sx) / norm + np.einsum("rxy,xy->r", v[:, 1], sy) / norm
        rms = math.sqrt(norm / (nx * ny))
        out.update(mode_amplitude=float(amp.mean()), mode_amplitude_err=float(amp.std(ddof=1) / math.sqrt(R)),
                   u_kin_mode=float(amp.mean() * rms), u_kin_mode_err=float(amp.std(ddof=1) / math.sqrt(R) * rms))
        vbar = v.mean(0)
        num = float(np.sum(vbar[0] * sx + vbar[1] * sy))
        vv = float(np.sum(vbar**2))
        noise = float(np.sum(v.var(0, ddof=1)) / R)
        out["correlation"] = num / math.sqrt(vv * norm) if vv > 0 else float("nan")
        out["correlation_noise_corrected"] = num / math.sqrt((vv - noise) * norm) if vv > noise else float("nan")
    return out


def dimensionless_numbers(u_kin: float, *, model: DeltaModel, length: float, density_field=None,
                          temperature: float | None = None) -> dict:
    """The numbers the paper estimates by hand, for a flow speed u_kin in a box whose
    shorter side is `length`: Reynolds u L / nu (nu = eta0 / (m n0)), Mach u / c with
    the adiabatic sound speed of the 2D gas c = sqrt(2 T / m), Knudsen l / L (l the
    mean free path), and the density contrast (max - min) / mean of `density_field`."""
    T = model.steady_temperature if temperature is None else float(temperature)
    nu = model.eta0 / (model.mass * model.density)
    out = {"reynolds": u_kin * length / nu, "mach": u_kin / math.sqrt(2 * T / model.mass),
           "knudsen": model.mean_free_path / length, "kinematic_viscosity": nu,
           "mean_free_path": model.mean_free_path, "length": length}
    if density_field is not None:
        n = np.asarray(density_field, dtype=float)
        out["density_contrast"] = float((n.max() - n.min()) / n.mean())
    return out

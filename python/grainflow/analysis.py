"""Joining simulation and theory (the only place that imports both).

`homogeneous_comparison`: the homogeneous (W = 0) driven gas simulated with
several seeds against the Delta-model kinetic theory: temperature, kurtosis a2
and collision frequency, with standard errors from the spread between seeds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

from .errors import GrainflowInputError
from .kinetics import DeltaModel, contact_value
from .md import MDConfig, Simulation, dataset_config


def henderson_chi(phi: float) -> float:
    """Contact value of the hard-disk pair correlation (Henderson): `kinetics.contact_value` in 2D."""
    return contact_value(phi, 2)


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
                  R=len(datasets), first=first)
    return arrays


def _jackknife(values: np.ndarray, estimator) -> tuple[float, float]:
    """Estimate and jackknife standard error of `estimator(values)` (axis 0 = realisations)."""
    R = values.shape[0]
    full = estimator(values)
    loo = np.array([estimator(np.delete(values, r, axis=0)) for r in range(R)])
    return float(full), float(np.sqrt((R - 1) / R * np.sum((loo - loo.mean()) ** 2)))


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
    attrs.update(realizations=R, lengths=list(a["lengths"]),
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
        n, j = s[:, 0].mean(0), s[:, 1:].mean(0)
        j2 = np.sum(j**2, axis=0)
        if corrected:
            j2 = j2 - np.sum(s[:, 1:].var(0, ddof=1), axis=0) / s.shape[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            dens = np.where(n > 0, j2 / n, 0.0)
        return float(dens.sum() * h**D / N)  # 2K/(mN) = u_kin^2

    u2c, u2c_err = _jackknife(stacked, k_cells)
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
        sh = np.stack([np.asarray(s, dtype=float) for s in theory_shape])  # (D, cells...)
        if sh.shape != (D, *shape):
            raise GrainflowInputError(f"theory_shape must hold {D} arrays of shape {shape}, got {sh.shape}")
        norm = float(np.sum(sh**2))
        if norm <= 0:
            raise GrainflowInputError("theory_shape is zero everywhere")
        amp = np.sum(v * sh, axis=tuple(range(1, D + 2))) / norm
        rms = math.sqrt(norm / np.prod(shape))
        out.update(mode_amplitude=float(amp.mean()), mode_amplitude_err=float(amp.std(ddof=1) / math.sqrt(R)),
                   u_kin_mode=float(amp.mean() * rms), u_kin_mode_err=float(amp.std(ddof=1) / math.sqrt(R) * rms))
        vbar = v.mean(0)
        num = float(np.sum(vbar * sh))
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

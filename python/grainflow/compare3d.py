"""MD of hard spheres against the 3D perturbative theory in one periodic box.

The 3D counterpart of `compare` (which also solves the 2D nonlinear hydrodynamics):
`compare_3d((Lx, Ly, Lz), alpha=, delta=, density=, w0=, realisations=, duration=)`
runs independent MD realisations of the Delta-model gas of spheres in the three-mode
potential W = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly) + cos(2 pi z/Lz)] and measures,
with errors from the spread between realisations,

- the flow: the projection of the MD momentum density j/n0 on the theory's own O(W0^2)
  flow (Eq. upart solved by `theory.periodic.solve` with `DeltaModel(dim=3)`'s xi and
  gamma, on the MD cell grid): its amplitude is MD/theory directly (the theory's
  amplitude is 1 by construction), with the pattern correlation of the two flows;
- the density: MD against the local-density law h(n) + W = C at T_st
  (`theory.hydrostatic`), with the Carnahan-Starling Enskog pressure and, for contrast,
  the ideal gas (barometric), and against the perturbative n0 + n1;
- the temperature against T_st, and the Knudsen number of the box.

The equilibration is measured from pilots (`md.relaxation.measure_relaxation` with the theory's
flow as the flow observable) unless given. Nothing is fitted.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import __version__
from .errors import GrainflowInputError
from .estimators import flow_estimates
from .io import json_safe, prepare_output_folder, write_json, write_netcdf
from .kinetics import DeltaModel
from .md import MDConfig, run_ensemble
from .md.relaxation import PILOT_FIRST_DURATION, PILOT_LENGTH_PER_LY, measure_relaxation, rounded_up
from .theory.hydrostatic import local_density
from .validation import ensemble_run, finite, positive

AXES = ("x", "y", "z")


@dataclass
class Comparison3D:
    """One 3D box: MD against the perturbative theory (module docstring). `to_dict()` is
    the JSON record; `fields` the cell fields of MD and theory."""

    lengths: tuple
    n_particles: int
    density: float
    knudsen: float
    mean_free_path: float
    w0: float
    alpha: float
    delta: float
    seed: int
    realisations: int
    duration: float
    equilibrate_used: float
    relaxation: dict | None
    events: int
    wall_seconds: float
    xi: float
    gamma: float
    #: MD/theory of the flow amplitude along the theory's flow, and its error
    ratio_md_perturbative: float
    ratio_md_perturbative_err: float
    u_kin_perturbative: float
    md: dict
    density_profile: dict
    fields: xr.Dataset = field(repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("fields")
        d["lengths"] = list(self.lengths)
        return json_safe(d)


def _box(lengths, density, n_particles) -> tuple[tuple[float, ...], int]:
    if isinstance(lengths, str) or not hasattr(lengths, "__len__") or len(lengths) != 3:
        raise GrainflowInputError(f"lengths must be (Lx, Ly, Lz), got {lengths!r}")
    L = tuple(positive(f"l{a}", v) for a, v in zip(AXES, lengths, strict=True))
    for a, v in zip(AXES, L, strict=True):
        if abs(v - round(v)) > 1e-9 * v:
            raise GrainflowInputError(f"l{a} = {v:g} is not a whole number of MD cells (cell size 1)")
    if (density is None) == (n_particles is None):
        raise GrainflowInputError("give exactly one of density and n_particles")
    volume = L[0] * L[1] * L[2]
    if n_particles is None:
        n = int(round(positive("density", density) * volume))
    elif not isinstance(n_particles, int | np.integer) or isinstance(n_particles, bool):
        raise GrainflowInputError(f"n_particles must be an integer, got {n_particles!r}")
    else:
        n = int(n_particles)
    if n < 2:
        raise GrainflowInputError(f"{n} particles in a {L[0]:g} x {L[1]:g} x {L[2]:g} box: need at least 2")
    return L, n


def perturbative_fields_3d(model: DeltaModel, config: MDConfig) -> dict:
    """The O(W0^2) theory at the MD cell centres: n0 + n1, T0 + T1 (Eqs. rhodef,
    hydrostatic1) and the flow (Eq. upart) from `theory.periodic.solve`."""
    from .theory.periodic import solve, three_mode_potential

    L, h = config.lengths, config.cell_size
    W = three_mode_potential(L, config.w0)
    # the solver's grid is x_i = i L/n: shift W by half a cell so its points are the cell centres
    ds = solve(lambda X, Y, Z: W(X + h / 2, Y + h / 2, Z + h / 2), L, shape=config.grid.shape,
               state=model.reference_state())
    return {"n": model.density + ds["n1"].values, "T": model.steady_temperature + ds["T1"].values,
            **{f"u{a}": ds[f"u{a}"].values for a in AXES}, "u_kin": float(ds.attrs["u_kin"])}


def compare_3d(lengths, *, alpha: float = 0.85, delta: float = 0.1643, density: float | None = None,
               n_particles: int | None = None, w0: float, realisations: int, duration: float,
               equilibrate: float | None = None, seed: int = 0, executor: cf.Executor | None = None,
               workers: int | None = None, out=None, progress: bool = False,
               block: float | None = None) -> Comparison3D:
    """MD of hard spheres against the 3D perturbative theory (module docstring)."""
    t_start = time.perf_counter()
    L, N = _box(lengths, density, n_particles)
    alpha, delta, w0 = finite("alpha", alpha), finite("delta", delta), finite("w0", w0)
    if w0 <= 0:
        raise GrainflowInputError(f"w0 must be positive, got {w0:g}")
    duration = ensemble_run(realisations, duration, equilibrate, seed)
    store = prepare_output_folder(out)
    block = positive("block", block) if block is not None else duration / 20
    config = MDConfig(n_particles=N, lengths=L, alpha=alpha, delta=delta, potential="three-mode", w0=w0,
                      block=block)
    density_used = config.number_density
    model = DeltaModel(alpha, delta, density_used, dim=3)
    dense = DeltaModel(alpha, delta, density_used, dim=3, pressure="enskog")
    say = print if progress else (lambda *a, **k: None)

    # 1. theory first (seconds): a bad case fails before any MD
    pert = perturbative_fields_3d(model, config)
    shape = tuple(pert[f"u{a}"] for a in AXES)
    W = config.cell_values()
    law = {"enskog_carnahan_starling": local_density(W, dense), "ideal_barometric": local_density(W, model)}

    # 2. equilibration: measured from pilots unless given
    relaxation = None
    if equilibrate is None:
        relaxation = measure_relaxation(config, seed=int(seed), executor=executor, workers=workers, store=store,
                                        progress=progress, flow_shape=shape,
                                        first_duration=max(PILOT_FIRST_DURATION, PILOT_LENGTH_PER_LY * min(L)))
        equilibrate_used = rounded_up(relaxation.settled)
    else:
        equilibrate_used = float(equilibrate)
    say(f"  equilibrate {equilibrate_used:g}" + (f" (measured, tau = {relaxation.tau:.3g})" if relaxation else ""))

    # 3. MD
    tmp = tempfile.TemporaryDirectory(prefix="grainflow-compare3d-") if store is None else None
    try:
        md_store = (store if store is not None else Path(tmp.name if tmp is not None else ".")) / "md"
        res = run_ensemble(config, int(realisations), seed=int(seed), equilibrate=equilibrate_used,
                           duration=duration, executor=executor, store=md_store, workers=workers,
                           progress=progress, description=f"MD {L[0]:g} x {L[1]:g} x {L[2]:g} (N = {N})")
    finally:
        if tmp is not None:
            tmp.cleanup()
    est = flow_estimates(res.datasets, n0=density_used, theory_shape=shape)
    md = _md_means(res.datasets, config)
    T_md = [float(d.attrs["temperature"]) for d in res.datasets]
    md.update({k: est[k] for k in ("mode_amplitude", "mode_amplitude_err", "u_kin_mode", "u_kin_mode_err",
                                   "u_kin_cells", "u_kin_cells_err", "u_kin_modes", "u_kin_modes_err",
                                   "correlation", "correlation_noise_corrected", "symmetrized")})
    md.update(temperature=float(np.mean(T_md)), temperature_err=float(np.std(T_md, ddof=1) / math.sqrt(len(T_md))),
              temperature_theory=model.steady_temperature)
    profile = _density_profile(md.pop("n"), md.pop("n_err"), law, pert["n"])
    fields = _fields(config, res.datasets, pert, law, model)
    comparison = Comparison3D(
        lengths=L, n_particles=N, density=density_used, knudsen=model.mean_free_path / min(L),
        mean_free_path=model.mean_free_path, w0=w0, alpha=alpha, delta=delta, seed=int(seed),
        realisations=res.realisations, duration=duration, equilibrate_used=equilibrate_used,
        relaxation=relaxation.to_dict() if relaxation else None, events=res.events,
        wall_seconds=time.perf_counter() - t_start, xi=model.xi, gamma=model.gamma,
        ratio_md_perturbative=est["mode_amplitude"], ratio_md_perturbative_err=est["mode_amplitude_err"],
        u_kin_perturbative=pert["u_kin"], md=md, density_profile=profile, fields=fields)
    if store is not None:
        write_json(store / "comparison.json", comparison.to_dict())
        write_netcdf(fields, store / "fields.nc")
    return comparison


def _md_means(datasets, config: MDConfig) -> dict:
    """Ensemble-mean density per cell and its standard error (spread of realisations)."""
    volume = config.cell_size**3
    n = np.asarray([ds["count_integral"].values / (float(ds.attrs["measured_time"]) * volume) for ds in datasets])
    return {"n": n.mean(0), "n_err": n.std(0, ddof=1) / math.sqrt(len(n))}


def _density_profile(n_md: np.ndarray, n_err: np.ndarray, law: dict, n_pert: np.ndarray) -> dict:
    """MD density against each law: rms and largest relative deviation, chi^2 per cell
    with the MD errors, and the densest and emptiest cells of each."""
    out: dict[str, Any] = {"md_max": float(n_md.max()), "md_min": float(n_md.min()),
           "md_contrast": float((n_md.max() - n_md.min()) / n_md.mean())}
    n_mean = float(n_md.mean())
    for name, n_law in (*law.items(), ("perturbative", n_pert)):
        # per cell relative to the law; n0 + n1 can be <= 0 where W0/T is not small, so the
        # deviation over the mean density is reported for every law too
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(n_law > 0, (n_md - n_law) / n_law, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            chi2 = np.where(n_err > 0, ((n_md - n_law) / n_err) ** 2, np.nan)
        out[name] = {"rms_relative_deviation": float(np.sqrt(np.mean(rel**2))),
                     "rms_deviation_over_mean": float(np.sqrt(np.mean((n_md - n_law) ** 2)) / n_mean),
                     "cells_nonpositive": int(np.count_nonzero(n_law <= 0)),
                     "max_relative_deviation": float(np.abs(rel).max()),
                     "chi2_per_cell": float(np.nanmean(chi2)), "max": float(n_law.max()), "min": float(n_law.min()),
                     "well_ratio_md": float(n_md.max() / n_law.max())}
    return out


def _fields(config: MDConfig, datasets, pert: dict, law: dict, model: DeltaModel) -> xr.Dataset:
    from .estimators import ensemble_fields

    ens = ensemble_fields(datasets)
    dims = AXES
    data: dict[str, Any] = {f"md_{k}": ens[k].variable for k in ("n", "n_err", "ux", "uy", "uz", "jx", "jy", "jz",
                                                  "jx_err", "jy_err", "jz_err", "T")}
    data.update({"perturbative_n": (dims, pert["n"], {"long_name": "n0 + n1, Eq. (rhodef)"}),
                 "perturbative_T": (dims, pert["T"], {"long_name": "T0 + T1, Eq. (hydrostatic1)"}),
                 **{f"perturbative_u{a}": (dims, pert[f"u{a}"], {"long_name": "Eq. (upart)"}) for a in AXES},
                 "local_density_enskog": (dims, law["enskog_carnahan_starling"],
                                          {"long_name": "h(n) + W = C with the Carnahan-Starling Enskog pressure"}),
                 "local_density_ideal": (dims, law["ideal_barometric"], {"long_name": "n0 exp(-W/T) normalised"}),
                 "W": (dims, config.cell_values(), {"long_name": "cell potential"})})
    coords = {a: ens[a].variable for a in AXES}
    attrs = {"grainflow_version": __version__, "realisations": len(datasets), "xi": model.xi,
             "gamma": model.gamma, "eta0": model.eta0, "units": "sigma, sqrt(T_init/m)"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


__all__ = ["Comparison3D", "compare_3d", "perturbative_fields_3d"]

"""The MD ensembles behind Figs. 1, B and C: one resumable store per aspect ratio and,
per box, one record of what was measured and what the theory predicts there."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from scipy.ndimage import gaussian_filter

from ..estimators.flow import ensemble_fields, flow_estimates, reflection_symmetrize
from ..experiments.homogeneous import dimensionless_numbers
from ..io import write_netcdf
from ..md import MDConfig, run_ensemble
from ..potentials import two_mode_shape
from ..theory.kinetics import DeltaModel
from ..theory.periodic import two_mode_ukin
from .presets import ALPHA, ASPECT_RATIOS, DELTA, W0, Preset, md_config


@dataclass
class EnsembleRecord:
    """One box's ensemble: its configuration and gas, the ensemble-mean fields, the flow
    estimates (`estimators.flow_estimates`), the theory's u_kin (Eq. ukinpart), Re/Ma/Kn, the
    display flow (ux, uy: symmetrised and smoothed), cost and temperature."""

    aspect_ratio: float
    config: MDConfig
    model: DeltaModel
    fields: xr.Dataset
    estimates: dict
    theory: float
    numbers: dict
    ux: np.ndarray = field(repr=False)
    uy: np.ndarray = field(repr=False)
    events: int
    compute_seconds: float
    temperature: float
    temperature_err: float

    def to_dict(self) -> dict[str, Any]:
        """The numbers (no arrays), JSON-ready."""
        return {"aspect_ratio": self.aspect_ratio, "config": self.config.to_dict(), "theory": self.theory,
                "estimates": {k: v for k, v in self.estimates.items() if isinstance(v, int | float | bool)},
                "numbers": self.numbers, "events": self.events, "compute_seconds": self.compute_seconds,
                "temperature": self.temperature, "temperature_err": self.temperature_err}


@dataclass
class Ensembles:
    """The records of every box, in increasing aspect ratio, and the wall time they took."""

    records: list[EnsembleRecord]
    wall_seconds: float

    def at(self, aspect_ratio: float) -> EnsembleRecord:
        for r in self.records:
            if math.isclose(r.aspect_ratio, aspect_ratio):
                return r
        raise KeyError(f"no ensemble at Lx/Ly = {aspect_ratio:g}")

    @property
    def ratios(self) -> list[float]:
        return [r.aspect_ratio for r in self.records]


def run_ensembles(out: Path, preset: Preset, *, seed: int, executor=None, workers: int | None = None,
                  progress: bool = True, say=print) -> Ensembles:
    """Run (or resume) every aspect ratio's ensemble under out/md/, write each box's mean
    fields to out/md_fields_Lx.._Ly...nc and return the records."""
    records = []
    t0 = time.perf_counter()
    for r in sorted(ASPECT_RATIOS, reverse=True):  # biggest first
        cfg = md_config(r, preset)
        lx, ly = cfg.lengths
        # the duration is part of the ensemble's identity (as in Fig. K): a preset with
        # another duration gets its own store, instead of a refusal to mix in an old one
        store = out / "md" / f"ensemble_Lx{lx:g}_Ly{ly:g}_T{preset.duration:g}"
        res = run_ensemble(cfg, preset.realisations, seed=seed, equilibrate=preset.equilibrate,
                           duration=preset.duration, executor=executor, store=store, workers=workers,
                           progress=progress, description=f"MD Lx/Ly = {r:g} (N = {cfg.n_particles})")
        model = DeltaModel(ALPHA, DELTA, cfg.number_density)
        fields = ensemble_fields(res.datasets)
        x, y = fields["x"].values, fields["y"].values
        est = flow_estimates(res.datasets, n0=cfg.number_density, shape=two_mode_shape(x, y, (lx, ly)),
                             symmetrize=True)
        theory = two_mode_ukin(lx, ly, model.xi, model.gamma, model.eta0, W0)
        numbers = dimensionless_numbers(est["u_kin"], model=model, length=min(lx, ly),
                                        density_field=fields["n"].values)
        temps = [float(ds.attrs["temperature"]) for ds in res.datasets]
        ux, uy = _display_flow(fields)
        records.append(EnsembleRecord(r, cfg, model, fields, est, theory, numbers, ux, uy, res.events,
                                      res.compute_seconds, float(np.mean(temps)),
                                      float(np.std(temps, ddof=1) / math.sqrt(len(temps)))))
        mean_fields = fields.assign(ux_display=(("x", "y"), ux), uy_display=(("x", "y"), uy))
        mean_fields.attrs.update({k: v for k, v in est.items() if isinstance(v, int | float | bool)})
        write_netcdf(mean_fields, out / f"md_fields_Lx{lx:g}_Ly{ly:g}.nc")
        say(f"MD Lx/Ly = {r:g}: u_kin = {est['u_kin']:.3e} +- {est['u_kin_err']:.1e} "
            f"(theory {theory:.3e}), along the theory's mode {est['u_kin_mode']:.3e} +- "
            f"{est['u_kin_mode_err']:.1e}; {res.computed} new realisations")
    records.sort(key=lambda rec: rec.aspect_ratio)
    return Ensembles(records, time.perf_counter() - t0)


def _display_flow(fields: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """For display: the reflection-symmetrised momentum density and the density smoothed
    over 2 cells (periodic) before dividing, so that rarely visited cells do not dominate
    the picture with 0/0-like noise."""
    sym = reflection_symmetrize(fields["jx"].values, fields["jy"].values, fields["W"].values)
    jx, jy = sym if sym is not None else (fields["jx"].values, fields["jy"].values)
    n_s = gaussian_filter(fields["n"].values, 2.0, mode="wrap")
    return gaussian_filter(jx, 2.0, mode="wrap") / n_s, gaussian_filter(jy, 2.0, mode="wrap") / n_s

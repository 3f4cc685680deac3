"""`grainflow compare`: MD against the perturbative theory and the nonlinear hydrodynamics."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from ._common import (
    FINITE,
    JSON,
    NONNEGATIVE,
    POSITIVE,
    dask_executor,
    emit,
    fail,
    folder_option,
    guarded,
)


def compare(
    lx: Annotated[float, typer.Option(help="box length Lx (a whole number of MD cells)", callback=POSITIVE)] = 120.0,
    ly: Annotated[float, typer.Option(help="box height Ly", callback=POSITIVE)] = 30.0,
    lz: Annotated[Optional[float], typer.Option(
        help="box depth Lz: a 3D box of hard spheres in the three-mode potential, against the 3D "
             "perturbative theory (no nonlinear hydrodynamics in 3D)", callback=POSITIVE)] = None,
    alpha: Annotated[float, typer.Option(help="coefficient of restitution", callback=FINITE)] = 0.85,
    delta: Annotated[float, typer.Option(help="Delta-model energy injection", callback=FINITE)] = 0.1643,
    density: Annotated[Optional[float], typer.Option(help="number density: N = round(density x volume)",
                                                     callback=POSITIVE)] = None,
    n_particles: Annotated[Optional[int], typer.Option(help="N instead of --density", min=2)] = None,
    w0: Annotated[float, typer.Option(help="amplitude of the two-mode (three-mode in 3D) potential", callback=FINITE)] = 2.0,
    realisations: Annotated[int, typer.Option(help="independent MD realisations (>= 3)", min=3)] = 4,
    duration: Annotated[float, typer.Option(help="measured time per realisation", callback=POSITIVE)] = 1e4,
    equilibrate: Annotated[Optional[float], typer.Option(
        help="transient per realisation (default: measured from pilot runs)", callback=NONNEGATIVE)] = None,
    seed: Annotated[int, typer.Option(help="master seed", min=0)] = 0,
    target_error: Annotated[Optional[float], typer.Option(
        help="extend the ensemble until the MD mode amplitude's relative error is at most this")] = None,
    max_realisations: Annotated[int, typer.Option(help="cap for --target-error")] = 64,
    hydro_nx: Annotated[Optional[int], typer.Option(help="hydro grid nx (default 16 per Ly of Lx)")] = None,
    hydro_ny: Annotated[Optional[int], typer.Option(help="hydro grid ny (default 16)")] = None,
    workers: Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Dask scheduler address, e.g. tcp://host:8786")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="folder: MD store, pilot, hydro state, "
                                                "comparison.json, fields.nc (resumable)", callback=folder_option())] = None,
    as_json: JSON = False,
):
    """MD against the perturbative theory and the nonlinear hydrodynamics in one box,
    with the same estimators (u_kin, mode amplitudes, density and temperature ranges).
    With --lz: a 3D box against the 3D perturbative theory and the local-density law."""
    from ..compare import compare as run

    if workers is not None and workers < 1:
        fail(f"--workers must be at least 1, got {workers}")
    if (hydro_nx is None) != (hydro_ny is None):
        fail("give both --hydro-nx and --hydro-ny, or neither")
    if lz is not None:
        if hydro_nx is not None or target_error is not None:
            fail("--hydro-nx/--hydro-ny and --target-error are 2D options: the 3D comparison has no "
                  "nonlinear hydrodynamics and a fixed number of realisations")
        _compare_3d(lx, ly, lz, alpha=alpha, delta=delta, density=density, n_particles=n_particles, w0=w0,
                    realisations=realisations, duration=duration, equilibrate=equilibrate, seed=seed,
                    workers=workers, scheduler=scheduler, out=out, as_json=as_json)
        return

    def work():
        with dask_executor(scheduler) as executor:
            c = run((lx, ly), alpha=alpha, delta=delta, density=density, n_particles=n_particles, w0=w0,
                    realisations=realisations, duration=duration, equilibrate=equilibrate, seed=seed,
                    executor=executor, workers=workers, out=out, progress=not as_json,
                    target_error=target_error, max_realisations=max(max_realisations, realisations),
                    hydro_shape=(hydro_nx, hydro_ny) if hydro_nx is not None else None)
        return c.to_dict()

    result = guarded(work)
    if as_json:
        sys.stdout.write(json.dumps(result) + "\n")
        return
    flat = {k: v for k, v in result.items() if not isinstance(v, dict)}
    for side in ("md", "perturbative", "hydro"):
        est = result.get(side) or {}
        for key in ("u_kin", "mode_amplitude", "hydro_field_amplitude", "density_contrast", "temperature_range"):
            err = est.get(f"{key}_err")
            value = est.get(key)
            flat[f"{side}.{key}"] = ("-" if value is None else f"{value:.4g}") + (
                f" +- {err:.2g}" if isinstance(err, float) else "")
    emit(flat, False, "MD against both theories")


def _compare_3d(lx, ly, lz, *, scheduler, as_json, **kwargs):
    from ..compare3d import compare_3d

    def work():
        with dask_executor(scheduler) as executor:
            return compare_3d((lx, ly, lz), executor=executor, progress=not as_json, **kwargs).to_dict()

    result = guarded(work)
    if as_json:
        sys.stdout.write(json.dumps(result) + "\n")
        return
    flat = {k: v for k, v in result.items() if not isinstance(v, dict)}
    md = result["md"]
    flat["md/theory flow"] = f"{result['ratio_md_perturbative']:.3g} +- {result['ratio_md_perturbative_err']:.2g}"
    flat["md.u_kin_mode"] = f"{md['u_kin_mode']:.4g} +- {md['u_kin_mode_err']:.2g}"
    flat["md.temperature"] = f"{md['temperature']:.5g} +- {md['temperature_err']:.2g} (T_st {md['temperature_theory']:.5g})"
    for law in ("enskog_carnahan_starling", "ideal_barometric"):
        flat[f"density vs {law}"] = f"rms {100 * result['density_profile'][law]['rms_relative_deviation']:.1f} %"
    emit(flat, False, "3D MD against the perturbative theory")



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
    potential: Annotated[Optional[str], typer.Option(
        "--potential", help="the potential: a name (two-mode, three-mode; amplitude --w0) or a file (.npy, or "
                            ".nc with a variable W) on the grid x_i = i L/n of the box [default: the mode "
                            "potential of the dimension]")] = None,
    lx: Annotated[float, typer.Option(help="box length Lx (a whole number of MD cells)", callback=POSITIVE)] = 120.0,
    ly: Annotated[float, typer.Option(help="box height Ly", callback=POSITIVE)] = 30.0,
    lz: Annotated[Optional[float], typer.Option(
        help="box depth Lz: a 3D box of hard spheres (no nonlinear hydrodynamics in 3D)", callback=POSITIVE)] = None,
    alpha: Annotated[float, typer.Option(help="coefficient of restitution", callback=FINITE)] = 0.85,
    delta: Annotated[float, typer.Option(help="Delta-model energy injection", callback=FINITE)] = 0.1643,
    density: Annotated[Optional[float], typer.Option(help="number density: N = round(density x volume)",
                                                     callback=POSITIVE)] = None,
    n_particles: Annotated[Optional[int], typer.Option(help="N instead of --density", min=2)] = None,
    w0: Annotated[Optional[float], typer.Option(
        help="amplitude of a named potential [default 2.0]; a potential file carries its own strength",
        callback=FINITE)] = None,
    variable: Annotated[str, typer.Option(help="the NetCDF variable of a potential file")] = "W",
    potential_grid: Annotated[Optional[str], typer.Option(
        help="where a .npy file's values sit: nodes (x_i = i L/n) or cells (the MD cell centres); "
             "a NetCDF file's coordinates say it [default: nodes]")] = None,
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
    """MD against the perturbative theory (and, in 2D, the nonlinear hydrodynamics) in one
    box for any potential, with one estimator: MD's flow projected on the theory's own flow."""
    from ..experiments.convection import compare as run

    if (hydro_nx is None) != (hydro_ny is None):
        fail("give both --hydro-nx and --hydro-ny, or neither")
    lengths = (lx, ly) if lz is None else (lx, ly, lz)
    if lz is not None and hydro_nx is not None:
        fail("--hydro-nx/--hydro-ny are 2D options: grainflow's nonlinear hydrodynamics is 2D")
    named = potential is None or potential in ("two-mode", "three-mode")
    W = potential if potential is not None else ("two-mode" if lz is None else "three-mode")
    if named and w0 is None:
        w0 = 2.0
    if not named and potential is not None and not Path(potential).exists():
        fail(f"--potential {potential!r} is neither two-mode, three-mode nor an existing file")

    def work():
        with dask_executor(scheduler) as executor:
            c = run(W, lengths, w0=w0, alpha=alpha, delta=delta, density=density, n_particles=n_particles,
                    realisations=realisations, duration=duration, equilibrate=equilibrate, seed=seed,
                    executor=executor, workers=workers, out=out, progress=not as_json, target_error=target_error,
                    max_realisations=max(max_realisations, realisations), variable=variable,
                    grid=potential_grid,
                    hydro_shape=(hydro_nx, hydro_ny) if hydro_nx is not None else None)
        return c.to_dict()

    result = guarded(work)
    if as_json:
        sys.stdout.write(json.dumps(result) + "\n")
        return
    flat = {k: v for k, v in result.items() if not isinstance(v, dict)}
    flat["potential"] = result["potential"]["label"]
    for side in ("md", "perturbative", "hydro"):
        est = result.get(side) or {}
        for key in ("u_kin", "mode_amplitude", "hydro_field_amplitude", "density_contrast", "temperature_range"):
            err = est.get(f"{key}_err")
            value = est.get(key)
            flat[f"{side}.{key}"] = ("-" if value is None else f"{value:.4g}") + (
                f" +- {err:.2g}" if isinstance(err, float) else "")
    emit(flat, False, "MD against the theories")

"""`grainflow quiescent` and `grainflow kinetics`: the quiescent-state test and the Delta-model kinetic theory."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from ..errors import GrainflowInputError
from ._common import (
    FINITE,
    JSON,
    LX,
    LY,
    LZ,
    OUT,
    PLOT,
    POSITIVE,
    box_lengths,
    draw,
    emit,
    guarded,
    parse_range,
    potential_values,
    write_dataset,
)


def quiescent(
    potential_file: Annotated[Optional[Path], typer.Option(help="potential W from ..npy or .nc")] = None,
    lx: LX = None,
    ly: LY = None,
    lz: LZ = None,
    nx: Annotated[int, typer.Option(help="grid points along x (two-mode)", min=2)] = 128,
    ny: Annotated[int, typer.Option(help="grid points along y (two-mode)", min=2)] = 64,
    xi: Annotated[Optional[float], typer.Option(help="also report the O(W^2) flow source for this xi", callback=POSITIVE)] = None,
    bounded: Annotated[bool, typer.Option("--bounded",
                                          help="W is sampled on a bounded (non-periodic) grid, edges included")] = False,
    tol: Annotated[float, typer.Option(help="relative tolerance of 'constant on a level set'", callback=POSITIVE)] = 1e-3,
    as_json: JSON = False,
):
    """Can a stationary quiescent state exist in W? (Eqs. nTxphi, stat1-stat3)"""
    from ..theory.quiescent import assess

    def work():
        W, L, _ = potential_values(None, potential_file, box_lengths(lx, ly, lz), (nx, ny), 1.0)
        W = np.asarray(W, dtype=float)
        if W.ndim != len(L):
            raise GrainflowInputError(f"the potential is {W.ndim}-dimensional but {len(L)} lengths were given")
        if bounded:
            spacing = tuple(Li / (n - 1) for Li, n in zip(L, W.shape, strict=False))
        else:
            spacing = tuple(Li / n for Li, n in zip(L, W.shape, strict=False))
        return assess(W, spacing, periodic=not bounded, xi=xi, tol=tol).as_dict()

    emit(guarded(work), as_json, "quiescent-state test")



def kinetics(
    alpha: Annotated[float, typer.Option(help="coefficient of normal restitution", callback=FINITE)] = 0.85,
    delta: Annotated[float, typer.Option(help="energy kick Delta per collision", callback=FINITE)] = 0.1643,
    density: Annotated[float, typer.Option(help="number density n (sigma^-2)", callback=FINITE)] = 0.028,
    approximation: Annotated[str, typer.Option(help="sonine (first Sonine a2) or maxwellian (a2 = 0)")] = "sonine",
    a2: Annotated[Optional[float], typer.Option(help="override the kurtosis a2 (e.g. measured in MD)", callback=FINITE)] = None,
    pressure: Annotated[str, typer.Option(help="ideal (dilute) or enskog (Henderson contact value)")] = "ideal",
    alpha_scan_range: Annotated[Optional[str], typer.Option("--alpha-scan",
                                                            help="tabulate versus alpha: START:STOP:COUNT")] = None,
    response_k: Annotated[Optional[str], typer.Option(
        "--response", help="the first-order response to W = W_k cos(k x) at these wavenumbers, e.g. 0.01,0.1 "
                           "(kinetics.response: n1, T1, q per unit W_k and the free-streaming limit)")] = None,
    closure: Annotated[str, typer.Option(help="--response's closure: kinetic (BGK, exact in k) or navier-stokes")] = "kinetic",
    relaxation: Annotated[str, typer.Option(
        help="the kinetic closure's rate: kappa (nu_kappa), eta (nu_eta) or hard-sphere (speed-dependent)")] = "kappa",
    sonine: Annotated[Optional[str], typer.Option(
        help="the kinetic closure's higher Sonine coefficients, e.g. 3:-0.026,4:-0.0065 (grainflow distribution)")] = None,
    transport: Annotated[str, typer.Option(help="dilute (Boltzmann) or enskog transport coefficients")] = "dilute",
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """Reference state and transport coefficients of the Delta model (absolute units)."""
    from ..reproduce.plotting import plot_kinetics_scan
    from ..theory.kinetics import DeltaModel, alpha_scan

    def work():
        if response_k is not None:
            from ..theory.response import response

            try:
                ks = [float(v) for v in response_k.split(",")]
            except ValueError:
                raise GrainflowInputError(f"--response takes wavenumbers separated by commas, got {response_k!r}") from None
            coefficients = None
            if sonine:
                try:
                    coefficients = {int(p): float(a) for p, a in (item.split(":") for item in sonine.split(","))}
                except ValueError:
                    raise GrainflowInputError(f"--sonine takes ORDER:VALUE pairs separated by commas, e.g. "
                                              f"3:-0.026,4:-0.0065, got {sonine!r}") from None
            gas = DeltaModel(alpha, delta, density, approximation=approximation, a2=a2, pressure=pressure,
                             transport=transport)
            r = response(ks, gas, closure=closure, relaxation=relaxation, sonine=coefficients)
            return {"k": r.k.tolist(), "n1": r.n1.tolist(), "T1": r.T1.tolist(), "q": r.q.tolist(),
                    "stress_anisotropy": r.stress_anisotropy.tolist(), "closure": r.closure,
                    "n1_free_streaming": r.n1_free_streaming, "T1_free_streaming": r.T1_free_streaming,
                    "mean_free_path": gas.mean_free_path}
        if alpha_scan_range is None:
            if out is not None or plot is not None:
                raise GrainflowInputError("--out and --plot write the table of --alpha-scan: give --alpha-scan "
                                          "START:STOP:COUNT (one state is printed, not written)")
            return DeltaModel(alpha, delta, density, approximation=approximation, a2=a2,
                              pressure=pressure).as_dict()
        ds = alpha_scan(parse_range(alpha_scan_range), delta, density, approximation=approximation, a2=a2,
                        pressure=pressure)
        table = {"dim": [ds.attrs["dim"]] * ds.sizes["alpha"], "alpha": ds["alpha"].values.tolist(),
                 **{k: [bool(x) if k.startswith("is_") else float(x) for x in v.values] for k, v in ds.items()}}
        write_dataset(table, ds, out)
        draw(table, plot, lambda path: plot_kinetics_scan(ds["alpha"].values, table, path,
                                                          title=f"Delta = {delta:g}, n = {density:g}"))
        return table

    emit(guarded(work), as_json, "Delta-model kinetic theory")



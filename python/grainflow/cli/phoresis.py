"""`grainflow phoresis ...`: self-phoresis of a spherical intruder."""

from __future__ import annotations

import time
from enum import Enum
from typing import Annotated, Optional

import numpy as np
import typer

from .. import __version__
from ..errors import GrainflowInputError
from ._common import (
    ETA,
    FINITE,
    GAMMA,
    JSON,
    OUT,
    PLOT,
    POSITIVE,
    RADIUS,
    console,
    draw,
    emit,
    guarded,
    load_user_function,
    write_dataset,
)

phoresis_app = typer.Typer(rich_markup_mode=None,
                           help="Self-phoresis of a spherical intruder (Supplemental Material, Self-phoresis).",
                           no_args_is_help=True)


class Boundary(str, Enum):
    no_slip = "no-slip"
    slip = "slip"


BOUNDARY = Annotated[Boundary, typer.Option(help="the intruder's surface: no-slip (the paper's) or slip (perfect slip)")]


class PhoresisExample(str, Enum):
    janus = "janus"
    active = "active"


@phoresis_app.command("janus")
def phoresis_janus(
    xi: Annotated[float, typer.Option(help="screening length xi", callback=POSITIVE)] = 0.85,
    radius: RADIUS = 1.0,
    w0: Annotated[float, typer.Option(help="potential amplitude W0", callback=FINITE)] = 1.0,
    p: Annotated[float, typer.Option(help="dipole strength p of W = W0 e^{-r/R}(1 + p cos theta)", callback=FINITE)] = 1.0,
    gamma: GAMMA = 1.0,
    eta: ETA = 1.0,
    boundary: BOUNDARY = Boundary.no_slip,
    as_json: JSON = False,
):
    """Velocity of the Janus intruder, Eqs. (partW)-(partV)."""
    from ..theory.phoresis import janus_multipoles, velocities

    def work():
        res = velocities(janus_multipoles(radius=radius, W0=w0, p=p), radius=radius, xi=xi, gamma=gamma,
                         eta=eta, estimate_error=True, boundary=boundary.value)
        return res.as_dict()

    emit(guarded(work), as_json, "Janus intruder")


@phoresis_app.command("velocities")
def phoresis_velocities(
    potential_file: Annotated[str, typer.Option(help="FILE.py:FUNCTION defining W(r, theta, phi); executed as user code")],
    xi: Annotated[float, typer.Option(help="screening length xi", callback=POSITIVE)] = 1.0,
    radius: RADIUS = 1.0,
    gamma: GAMMA = 1.0,
    eta: ETA = 1.0,
    lmax: Annotated[Optional[int], typer.Option(help="harmonic degree (default: from the decay of the coefficients)",
                                                min=0)] = None,
    tol: Annotated[float, typer.Option(help="relative truncation tolerance", callback=POSITIVE)] = 1e-8,
    boundary: BOUNDARY = Boundary.no_slip,
    as_json: JSON = False,
):
    """V and Omega of an intruder with any potential W(r, theta, phi) given in a Python file."""
    from ..theory.phoresis import velocities

    def work():
        W = load_user_function(potential_file)  # its errors are reported as 'your potential raised: ...'
        res = velocities(W, radius=radius, xi=xi, gamma=gamma, eta=eta, lmax=lmax, tol=tol, estimate_error=True,
                         boundary=boundary.value)
        out = res.as_dict()
        out["pairs_V"] = [[list(k), [h.real, h.imag]] for k, (h, _) in res.pairs_V.items() if abs(h) > 0]
        out["pairs_Omega"] = [[list(k), [h.real, h.imag]] for k, (h, _) in res.pairs_Omega.items() if abs(h) > 0]
        return out

    emit(guarded(work), as_json, "phoretic velocities")


@phoresis_app.command("scan")
def phoresis_scan(
    example: Annotated[PhoresisExample, typer.Option(help="janus (Fig. 2) or active (Fig. E)")] = PhoresisExample.janus,
    xi_min: Annotated[float, typer.Option(help="smallest xi/R", callback=POSITIVE)] = 1e-2,
    xi_max: Annotated[float, typer.Option(help="largest xi/R", callback=POSITIVE)] = 1e2,
    points: Annotated[int, typer.Option(help="number of log-spaced xi values", min=3)] = 41,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """|V| versus xi/R with fitted asymptotes and the maximum (Figs. 2, E)."""
    from rich.progress import Progress

    from ..theory.phoresis import speed_scan

    def work():
        if not 0 < xi_min < xi_max:
            raise GrainflowInputError("need 0 < --xi-min < --xi-max")
        t0 = time.perf_counter()
        with Progress(console=console, transient=True, disable=as_json) as bar:
            task = bar.add_task(f"{example.value} scan", total=points)
            ds = speed_scan(example.value, np.geomspace(xi_min, xi_max, points), progress=lambda: bar.advance(task))
        result = {"example": example.value, "xi_over_R": ds["xi"].values.tolist(), "speed": ds["speed"].values.tolist(),
                  **{k: v for k, v in ds.attrs.items() if k != "example"}}
        result["wall_seconds"] = time.perf_counter() - t0
        ds.attrs["grainflow_version"] = __version__
        write_dataset(result, ds, out)

        def figure(path):
            from ..demo import PHORESIS_NOTE
            from ..plotting import plot_scan
            title = ("Janus intruder W = e^{-r/R}(1 + cos theta)" if example is PhoresisExample.janus
                     else "active particle, activity A0 (1 + cos theta)")
            plot_scan(ds["xi"].values, ds["speed"].values, path, xlabel=r"$\xi/R$", ylabel=r"$|V|$",
                      fit_asymptotes="slope_small_xi" in ds.attrs, title=title, surface=lambda t, p: 1 + np.cos(t),
                      data_label="harmonic expansion", note=PHORESIS_NOTE)
        draw(result, plot, figure)
        return result

    emit(guarded(work), as_json, f"{example.value} phoresis scan")



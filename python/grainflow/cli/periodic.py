"""`grainflow periodic` and `grainflow periodic scan`: the perturbative flow on a periodic box."""

from __future__ import annotations

import math
import time
from enum import Enum
from functools import partial
from typing import Annotated, Optional

import numpy as np
import typer

from ..errors import GrainflowInputError
from ._common import (
    ETA0,
    FINITE,
    GAMMA,
    JSON,
    LX,
    LY,
    LZ,
    NX,
    NY,
    OUT,
    PLOT,
    POSITIVE,
    POTENTIAL_FILE,
    W0,
    box_lengths,
    console,
    draw,
    emit,
    guarded,
    kinetic_state,
    potential_values,
    write_dataset,
)

periodic_app = typer.Typer(rich_markup_mode=None,
                           help="Perturbative flow on a periodic box (Supplemental Material, bounded domain).",
                           invoke_without_command=True)


class PotentialName(str, Enum):
    two_mode = "two-mode"


class ScanParameter(str, Enum):
    xi = "xi"
    aspect = "aspect"


@periodic_app.callback()
def periodic(
    ctx: typer.Context,
    lx: Annotated[Optional[float], typer.Option("--lx", help="box length Lx (sigma) [two-mode default: 120]",
                                                callback=POSITIVE)] = None,
    ly: Annotated[Optional[float], typer.Option("--ly", help="box length Ly (sigma) [two-mode default: 30]",
                                                callback=POSITIVE)] = None,
    lz: LZ = None,
    nx: NX = 128,
    ny: NY = 64,
    xi: Annotated[float, typer.Option(help="screening length xi, Eq. (corr)", callback=POSITIVE)] = 3.0,
    gamma: GAMMA = 1.0,
    eta0: ETA0 = 1.0,
    w0: W0 = 1.0,
    potential: Annotated[PotentialName, typer.Option(help="named potential")] = PotentialName.two_mode,
    potential_file: POTENTIAL_FILE = None,
    no_dealias: Annotated[bool, typer.Option("--no-dealias", help="form the baroclinic product on the input grid")] = False,
    alpha: Annotated[Optional[float], typer.Option(help="restitution: take xi, gamma, eta0 from the Delta model",
                                                   callback=FINITE)] = None,
    delta: Annotated[Optional[float], typer.Option(help="Delta-model kick (with --alpha, --density)", callback=FINITE)] = None,
    density: Annotated[Optional[float], typer.Option(help="number density n0 (with --alpha, --delta)", callback=FINITE)] = None,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """Solve Eqs. (heatlin)-(flowlin) on a periodic box; print u_kin and K/(m n0).

    With --alpha --delta --density the coefficients come from the kinetic
    theory of the Delta model (absolute units: sigma, sqrt(T0/m))."""
    if ctx.invoked_subcommand is not None:
        return
    from ..theory.periodic import solve, two_mode_ukin

    def work():
        lengths = box_lengths(lx, ly, lz)
        if lengths is None and potential_file is None:
            lengths = (120.0, 30.0)
        W, L, two_mode = potential_values(potential, potential_file, lengths, (nx, ny), w0)
        state = kinetic_state(alpha, delta, density)
        if state is not None:
            ds = solve(W, L, state=state, dealias=not no_dealias)
            c_xi, c_gamma, c_eta0 = state.xi, state.gamma, state.eta0
        else:
            ds = solve(W, L, xi=xi, gamma=gamma, eta0=eta0, dealias=not no_dealias)
            c_xi, c_gamma, c_eta0 = xi, gamma, eta0
        result = {"u_kin": ds.attrs["u_kin"], "K_over_m_n0": ds.attrs["K_over_m_n0"]}
        if state is not None:
            result.update(u_kin_over_sqrt_T0=ds.attrs["u_kin"] / math.sqrt(state.T0 / state.m),
                          T0=state.T0, xi=c_xi, gamma=c_gamma, eta0=c_eta0)
        if two_mode:
            result["u_kin_closed_form"] = two_mode_ukin(L[0], L[1], c_xi, c_gamma, c_eta0, w0)
            ds.attrs["u_kin_closed_form"] = result["u_kin_closed_form"]
            ds.attrs["potential"] = "two-mode"
            ds.attrs["W0"] = w0
        write_dataset(result, ds, out)
        if plot is not None and ds.attrs["dim"] != 2:
            raise GrainflowInputError("--plot draws 2D flows only")
        from ..reproduce.plotting import plot_flow
        draw(result, plot, lambda path: plot_flow(ds, path))
        return result

    emit(guarded(work), as_json, "periodic perturbative flow")


@periodic_app.command("scan")
def periodic_scan(
    param: Annotated[ScanParameter, typer.Option(help="scan xi (Fig. A right) or Lx/Ly (Fig. 1 top)")] = ScanParameter.xi,
    start: Annotated[float, typer.Option("--min", help="first value", callback=FINITE)] = 0.1,
    stop: Annotated[float, typer.Option("--max", help="last value", callback=FINITE)] = 1000.0,
    points: Annotated[int, typer.Option(help="number of values (log-spaced for xi)", min=2)] = 41,
    lx: LX = 120.0,
    ly: LY = 30.0,
    nx: NX = 32,
    ny: NY = 16,
    xi: Annotated[float, typer.Option(help="xi for the aspect-ratio scan", callback=POSITIVE)] = 3.0,
    gamma: GAMMA = 1.0,
    eta0: ETA0 = 1.0,
    w0: W0 = 1.0,
    potential_file: POTENTIAL_FILE = None,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """u_kin versus xi or versus the aspect ratio, with fitted asymptotic slopes."""
    from rich.progress import Progress

    from ..reproduce.plotting import plot_aspect_scan, plot_scan
    from ..theory.periodic import XI_SCAN_ATTRS, analysed_xi_scan, scan_aspect_ratio

    def work():
        if points < 2:
            raise GrainflowInputError(f"--points must be >= 2, got {points}")
        t0 = time.perf_counter()
        with Progress(console=console, transient=True, disable=as_json) as bar:
            task = bar.add_task(f"scan {param.value}", total=points)
            step = lambda: bar.advance(task)  # noqa: E731
            if param is ScanParameter.xi:
                if not (0 < start < stop):
                    raise GrainflowInputError("--min and --max must satisfy 0 < min < max")
                W, L, two_mode = potential_values(None, potential_file, box_lengths(lx, ly, None), (nx, ny), w0)
                xis = np.geomspace(start, stop, points)
                ds = analysed_xi_scan(W, L, xis, gamma=gamma, eta0=eta0, closed_form_W0=w0 if two_mode else None,
                                      progress=step)
                u = ds["u_kin"].values
                result = {"xi": xis.tolist(), "u_kin": u.tolist()}
                closed = ds["u_kin_closed_form"].values if "u_kin_closed_form" in ds else None
                if closed is not None:
                    result["u_kin_closed_form"] = closed.tolist()
                result.update({k: ds.attrs.get(k) for k in XI_SCAN_ATTRS})
                figure = partial(plot_scan, xis, u, xlabel=r"$\xi$", closed_form=closed,
                                 fit_asymptotes=math.log10(stop / start) >= 2,
                                 title=f"u_kin vs xi, Lx = {L[0]:g}, Ly = {L[1]:g}")
            else:
                if potential_file is not None:
                    raise GrainflowInputError("--potential-file applies to the xi scan; the aspect-ratio scan uses "
                                              "the two-mode potential")
                if not (0 < start < stop):
                    raise GrainflowInputError("--min and --max must satisfy 0 < min < max")
                ratios = np.linspace(start, stop, points)
                ds = scan_aspect_ratio(ratios, ly=ly, xi=xi, gamma=gamma, eta0=eta0, W0=w0, progress=step)
                result = {"aspect_ratio": ratios.tolist(), "u_kin": ds["u_kin"].values.tolist(),
                          "u_kin_closed_form": ds["u_kin_closed_form"].values.tolist()}
                figure = partial(plot_aspect_scan, ds)
        result["wall_seconds"] = time.perf_counter() - t0
        write_dataset(result, ds, out)
        draw(result, plot, figure)
        return result

    emit(guarded(work), as_json, f"u_kin scan over {param.value}")



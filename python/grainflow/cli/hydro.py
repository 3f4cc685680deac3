"""`grainflow hydro` and `grainflow hydro scan`: nonlinear hydrodynamics to steady state."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ._common import (
    FINITE,
    JSON,
    NX,
    NY,
    OUT,
    PLOT,
    POSITIVE,
    console,
    draw,
    emit,
    fail,
    file_option,
    guarded,
    parse_range,
    write_dataset,
)

hydro_app = typer.Typer(rich_markup_mode=None, help="Nonlinear granular hydrodynamics to steady state (Eqs. contfull-Gfull).",
                        invoke_without_command=True)


def _hydro_numbers(ds, model, ly):
    from ..experiments.homogeneous import dimensionless_numbers
    u = ds.attrs["u_kin"]
    d = dimensionless_numbers(u, model=model, length=ly, density_field=ds["n"].values)
    return {"u_kin": u, "density_contrast": d["density_contrast"], "reynolds": d["reynolds"], "mach": d["mach"],
            "knudsen": d["knudsen"], "residual": ds.attrs["final_residual"], "steps": ds.attrs["steps"],
            "converged": bool(ds.attrs["converged"]), "wall_seconds": ds.attrs["wall_seconds"]}


@hydro_app.callback()
def hydro(
    ctx: typer.Context,
    lx: Annotated[float, typer.Option("--lx", help="box length Lx (sigma)", callback=POSITIVE)] = 120.0,
    ly: Annotated[float, typer.Option("--ly", help="box length Ly (sigma)", callback=POSITIVE)] = 30.0,
    nx: NX = 64,
    ny: NY = 16,
    alpha: Annotated[float, typer.Option(help="restitution (Delta model)", callback=FINITE)] = 0.85,
    delta: Annotated[float, typer.Option(help="Delta-model kick", callback=FINITE)] = 0.1643,
    density: Annotated[float, typer.Option(help="mean number density n0", callback=POSITIVE)] = 0.028,
    w0: Annotated[float, typer.Option(help="two-mode potential amplitude W0 (Eq. Wpart)", callback=FINITE)] = 2.0,
    tol: Annotated[float, typer.Option(help="stop when the scaled max |d/dt| of every field is below this",
                                       callback=POSITIVE)] = 1e-8,
    t_max: Annotated[Optional[float], typer.Option(help="march: give up after this much time", callback=POSITIVE)] = None,
    method: Annotated[str, typer.Option(help="newton (pseudo-transient Newton-GMRES on the log form) or march "
                                              "(conservative IMEX march)")] = "newton",
    checkpoint: Annotated[Optional[Path], typer.Option(help="checkpoint (atomic; resumed if present)",
                                                       callback=file_option())] = None,
    continuation: Annotated[bool, typer.Option(help="newton: if the direct solve fails, ramp the potential in")] = True,
    time_budget: Annotated[float, typer.Option(help="give up after this many wall seconds", callback=POSITIVE)] = 300.0,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """Steady state of the full hydrodynamic equations for the two-mode potential;
    prints u_kin (and the perturbative value), density contrast, Re, Ma, residual, steps, wall time."""
    if ctx.invoked_subcommand is not None:
        return
    from ..hydro import SolverError, steady_state
    from ..reproduce.plotting import plot_flow
    from ..theory.kinetics import DeltaModel
    from ..theory.periodic import two_mode_potential, two_mode_ukin

    def work():
        model = DeltaModel(alpha, delta, density)
        try:
            ds = steady_state(two_mode_potential((lx, ly), w0), (lx, ly), model, n0=density, shape=(nx, ny),
                              tol=tol, t_max=t_max, method=method, checkpoint=checkpoint, progress=not as_json,
                              continuation=continuation, time_budget=time_budget)
            failure = None
        except SolverError as exc:
            ds, failure = exc.result, str(exc)
        result = _hydro_numbers(ds, model, ly)
        result["u_kin_perturbative"] = two_mode_ukin(lx, ly, model.xi, model.gamma, model.eta0, w0)
        ds.attrs.update(W0=w0, alpha=alpha, delta=delta, u_kin_perturbative=result["u_kin_perturbative"])
        write_dataset(result, ds, out)
        draw(result, plot, lambda path: plot_flow(ds, path, title=f"nonlinear hydrodynamics, Lx/Ly = {lx / ly:.2f}, "
                                                            f"W0 = {w0:g}, u_kin = {ds.attrs['u_kin']:.3g}"))
        if failure is not None:
            result["error"] = failure
        return result

    result = guarded(work)
    if "error" in result:  # no steady state: exit status 2; the last state went to --out if given
        kept = f" (the last state is in {result['out']})" if "out" in result else ""
        fail(f"{result['error']}{kept}")
    emit(result, as_json, "nonlinear hydrodynamics")


@hydro_app.command("scan")
def hydro_scan(
    w0: Annotated[str, typer.Option("--w0", help="START:STOP:COUNT (log-spaced)")] = "0.05:2:12",
    lx: Annotated[float, typer.Option("--lx", callback=POSITIVE)] = 120.0,
    ly: Annotated[float, typer.Option("--ly", callback=POSITIVE)] = 30.0,
    nx: NX = 64,
    ny: NY = 16,
    alpha: Annotated[float, typer.Option(callback=FINITE)] = 0.85,
    delta: Annotated[float, typer.Option(callback=FINITE)] = 0.1643,
    density: Annotated[float, typer.Option(callback=POSITIVE)] = 0.028,
    tol: Annotated[float, typer.Option(callback=POSITIVE)] = 1e-10,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """u_kin versus W0, perturbative (Eq. ukinpart) and nonlinear side by side (a continuation in W0)."""
    from rich.progress import Progress

    from ..hydro import scan_w0
    from ..reproduce.plotting import plot_scan
    from ..theory.kinetics import DeltaModel

    def work():
        values = parse_range(w0, "--w0", log=True)
        model = DeltaModel(alpha, delta, density)
        with Progress(console=console, transient=True, disable=as_json) as bar:
            task = bar.add_task("hydro scan", total=len(values))
            scan = scan_w0((lx, ly), model, values, shape=(nx, ny), tol=tol, progress=lambda: bar.advance(task))
        nonlinear, perturbative = scan["u_kin_nonlinear"].values, scan["u_kin_perturbative"].values
        result = {"W0": values.tolist(), "u_kin_nonlinear": nonlinear.tolist(), "u_kin_perturbative": perturbative.tolist(),
                  "ratio": (nonlinear / perturbative).tolist(), "converged": [bool(c) for c in scan["converged"].values]}
        write_dataset(result, scan, out)
        draw(result, plot, lambda path: plot_scan(
            values, nonlinear, path, xlabel=r"$W_0$", closed_form=perturbative, fit_asymptotes=False,
            data_label="nonlinear hydrodynamics", title=f"Lx/Ly = {lx / ly:.2f}: perturbative (line) vs nonlinear (points)"))
        return result

    emit(guarded(work), as_json, "hydro scan")



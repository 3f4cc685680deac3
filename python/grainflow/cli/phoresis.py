"""`grainflow phoresis ...`: self-phoresis of a spherical intruder."""

from __future__ import annotations

import time
from enum import Enum
from pathlib import Path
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
    NONNEGATIVE,
    OUT,
    PLOT,
    POSITIVE,
    RADIUS,
    console,
    dask_executor,
    draw,
    emit,
    folder_option,
    guarded,
    input_file,
    load_user_function,
    write_dataset,
)

phoresis_app = typer.Typer(rich_markup_mode=None,
                           help="Self-phoresis of a spherical intruder (Supplemental Material, Self-phoresis).",
                           no_args_is_help=True)


class Boundary(str, Enum):
    no_slip = "no-slip"
    slip = "slip"
    diffuse = "diffuse"


BOUNDARY = Annotated[Boundary, typer.Option(help="the intruder's surface: no-slip (the paper's; MD: bounce-back), slip "
                                            "(perfect slip; MD: specular) or diffuse (MD: thermal re-emission at the "
                                            "far gas temperature; the theory: no slip)")]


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
    breakpoints: Annotated[Optional[str], typer.Option(
        help="radii where W has a kink, comma-separated (panel edges of the radial quadrature), e.g. 2.5,4")] = None,
    quadrature_tol: Annotated[float, typer.Option(help="largest relative change of V, Omega on a refined radial "
                                                       "grid before the command refuses", callback=POSITIVE)] = 1e-3,
    as_json: JSON = False,
):
    """V and Omega of an intruder with any potential W(r, theta, phi) given in a Python file."""
    from ..theory.phoresis import velocities

    kinks = []
    for item in (breakpoints or "").split(","):
        if item.strip():
            try:
                kinks.append(float(item))
            except ValueError:
                raise typer.BadParameter(f"not a number: {item!r}", param_hint="--breakpoints") from None

    def work():
        W = load_user_function(potential_file)  # its errors are reported as 'your potential raised: ...'
        res = velocities(W, radius=radius, xi=xi, gamma=gamma, eta=eta, lmax=lmax, tol=tol, estimate_error=True,
                         boundary=boundary.value, breakpoints=kinks, quadrature_tol=quadrature_tol)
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
            from ..reproduce.demo import PHORESIS_NOTE
            from ..reproduce.plotting import plot_scan
            title = ("Janus intruder W = e^{-r/R}(1 + cos theta)" if example is PhoresisExample.janus
                     else "active particle, activity A0 (1 + cos theta)")
            plot_scan(ds["xi"].values, ds["speed"].values, path, xlabel=r"$\xi/R$", ylabel=r"$|V|$",
                      fit_asymptotes="slope_small_xi" in ds.attrs, title=title, surface=lambda t, p: 1 + np.cos(t),
                      data_label="harmonic expansion", note=PHORESIS_NOTE)
        draw(result, plot, figure)
        return result

    emit(guarded(work), as_json, f"{example.value} phoresis scan")




class Gas(str, Enum):
    enskog = "enskog"
    enskog_pressure = "enskog-pressure"
    ideal = "ideal"


GAS = Annotated[Gas, typer.Option(help="the theory's gas: enskog (Enskog pressure and transport at the packing), "
                                       "enskog-pressure (dilute transport) or ideal (the paper's dilute gas)")]
POTENTIAL = Annotated[str, typer.Option(help="janus (W0 e^{-r/R}(1 + p cos theta)), isotropic (W0 e^{-r/R}), "
                                             "dipole (W0 e^{-r/R} cos theta), none, or FILE.py:FUNCTION defining "
                                             "W(r, theta, phi)")]


# the options `phoresis predict` and `phoresis md` share (alpha = 1, delta = 0: the equilibrium control)
INTRUDER_W0 = Annotated[float, typer.Option("--w0", help="amplitude W0 of janus / isotropic / dipole (units of T_init)",
                                            callback=FINITE)]
INTRUDER_P = Annotated[float, typer.Option(help="dipole strength p of the Janus potential", callback=FINITE)]
INTRUDER_RADIUS = Annotated[float, typer.Option(help="intruder radius R: closest approach of a grain centre (sigma)",
                                                callback=POSITIVE)]
INTRUDER_BOX = Annotated[float, typer.Option(help="side L of the cubic periodic box (sigma)", callback=POSITIVE)]
GAS_ALPHA = Annotated[float, typer.Option(help="coefficient of restitution (1 with --delta 0: elastic, the "
                                               "equilibrium control)", callback=FINITE)]
GAS_DELTA = Annotated[float, typer.Option(help="Delta-model energy injection", callback=FINITE)]
GAS_DENSITY = Annotated[float, typer.Option(help="number density over the free volume", callback=POSITIVE)]


def _intruder_potential(potential: str, w0: float, p: float, radius: float):
    """(W, description) of a --potential choice."""
    from .. import potentials

    if potential == "janus":
        return potentials.janus(w0, p, radius), f"janus W0 = {w0:g}, p = {p:g}"
    if potential == "isotropic":
        return potentials.isotropic(w0, radius), f"isotropic W0 = {w0:g}"
    if potential == "dipole":
        return potentials.dipole(w0, radius), f"dipole W1 = {w0:g}"
    if potential == "none":
        return potentials.no_potential(), "none"
    if ":" in potential:
        return load_user_function(potential), potential
    raise GrainflowInputError(f"--potential must be janus, isotropic, dipole, none or FILE.py:FUNCTION, got "
                              f"{potential!r}")


@phoresis_app.command("predict")
def phoresis_predict(
    potential: POTENTIAL = "janus",
    w0: INTRUDER_W0 = 4.0,
    p: INTRUDER_P = 1.0,
    radius: INTRUDER_RADIUS = 6.0,
    box: INTRUDER_BOX = 24.0,
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.2,
    boundary: BOUNDARY = Boundary.no_slip,
    gas: GAS = Gas.enskog,
    periodic: Annotated[bool, typer.Option("--periodic/--unbounded",
                                           help="the periodic box's prediction or the unbounded one")] = True,
    as_json: JSON = False,
):
    """The theory for exactly the system `phoresis md` simulates: the same tapered W, N grains,
    the gas at its packing (Enskog) and the periodic box (phoresis_md.predict)."""
    from ..experiments import phoresis as pmd

    def work():
        W, _name = _intruder_potential(potential, w0, p, radius)
        return pmd.predict(W, radius=radius, box=box, alpha=alpha, delta=delta, density=density,
                           boundary=boundary.value, gas=gas.value, periodic=periodic).to_dict()

    emit(guarded(work), as_json, "self-phoresis: the prediction for the MD box")


@phoresis_app.command("first-order")
def phoresis_first_order(
    potential: POTENTIAL = "dipole",
    w0: INTRUDER_W0 = 3.0,
    p: INTRUDER_P = 1.0,
    radius: INTRUDER_RADIUS = 6.0,
    box: INTRUDER_BOX = 24.0,
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.2,
    boundary: BOUNDARY = Boundary.no_slip,
    gas: GAS = Gas.enskog,
    periodic: Annotated[bool, typer.Option("--periodic/--unbounded",
                                           help="the periodic box's heat potential or the unbounded one")] = True,
    as_json: JSON = False,
):
    """The first-order (in W) velocity of the held intruder: heat-flux creep at its wall, u_s = -(1/5)
    q_t/p with the Navier-Stokes q of the first-order gas (theory.phoresis.first_order_velocity), for
    the system `phoresis md` simulates."""
    from ..theory.phoresis import first_order_velocity

    def work():
        W, _name = _intruder_potential(potential, w0, p, radius)
        return first_order_velocity(W, radius=radius, box=box, alpha=alpha, delta=delta, density=density,
                                    boundary=boundary.value, gas=gas.value, periodic=periodic).to_dict()

    emit(guarded(work), as_json, "self-phoresis at first order: heat-flux creep")


@phoresis_app.command("md")
def phoresis_md(
    potential: POTENTIAL = "janus",
    w0: INTRUDER_W0 = 4.0,
    p: INTRUDER_P = 1.0,
    radius: INTRUDER_RADIUS = 6.0,
    box: INTRUDER_BOX = 24.0,
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.2,
    boundary: BOUNDARY = Boundary.no_slip,
    gas: GAS = Gas.enskog,
    realisations: Annotated[int, typer.Option(help="independent realisations", min=1)] = 4,
    duration: Annotated[float, typer.Option(help="measured time per realisation", callback=POSITIVE)] = 1e4,
    equilibrate: Annotated[Optional[float], typer.Option(
        help="transient per realisation (default: 5 N m/zeta + 20 sound crossings)", callback=NONNEGATIVE)] = None,
    seed: Annotated[int, typer.Option(help="master seed", min=0)] = 0,
    workers: Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Dask scheduler address, e.g. tcp://host:8786")] = None,
    cell_size: Annotated[float, typer.Option(help="side of the cells W is sampled on (sigma; >= 1: the neighbour "
                                             "grid): the MD's W is a staircase of this step", callback=POSITIVE)] = 1.0,
    out: Annotated[Optional[Path], typer.Option("--out", help="folder: measurement.json, fields.nc and the "
                                                "realisations (resumable)", callback=folder_option())] = None,
    wall_layer: Annotated[bool, typer.Option(help="measure the gas layer around the intruder (stresses, heat flux, "
                                             "the wall's impulses, the force balance)")] = True,
    as_json: JSON = False,
):
    """Measure self-phoresis in MD: a held intruder sourcing W in the driven gas; the free
    intruder's velocity V = -<gas velocity> against the theory (Eqs. Vspher, partV)."""
    from ..experiments import phoresis as pmd

    def work():
        W, name = _intruder_potential(potential, w0, p, radius)
        with dask_executor(scheduler) as executor:
            m = pmd.measure(W, radius=radius, box=box, alpha=alpha, delta=delta, density=density,
                            boundary=boundary.value, gas=gas.value, realisations=realisations, duration=duration,
                            equilibrate=equilibrate, seed=seed, executor=executor, workers=workers,
                            cell_size=cell_size, store=None if out is None else out / "md", progress=not as_json,
                            description=name, wall_layer=wall_layer)
        result = m.to_dict()
        if out is not None:
            from ..io import write_json, write_netcdf
            write_json(out / "measurement.json", result)
            write_netcdf(m.fields, out / "fields.nc")
            write_netcdf(m.profiles, out / "profiles.nc")
            if m.wall_layer is not None:
                write_netcdf(m.wall_layer.fields, out / "wall_layer_fields.nc")
                write_netcdf(m.wall_layer.surfaces, out / "wall_layer_surfaces.nc")
            result["out"] = str(out)
        return result

    result = guarded(work)
    if as_json:
        emit(result, True, "")
        return
    flat = {k: v for k, v in result.items() if not isinstance(v, list)}
    for key in ("velocity", "velocity_theory", "force", "torque"):
        err = result.get(f"{key}_err")
        flat[key] = "(" + ", ".join(f"{v:.3g}" + (f" +- {e:.2g}" if e is not None else "")
                                    for v, e in zip(result[key], err or [None] * 3, strict=True)) + ")"
    emit(flat, False, "self-phoresis in MD")


@phoresis_app.command("wall-layer")
def phoresis_wall_layer(
    folder: Annotated[Path, typer.Argument(help="a `phoresis md --out` folder (its md/ realisations)")],
    within: Annotated[float, typer.Option(help="test (a): the shells within this distance of the wall (sigma)",
                                          callback=POSITIVE)] = 2.0,
    plot: PLOT = None,
    as_json: JSON = False,
):
    """The gas layer around the intruder of a finished MD measurement: the force balance over the
    control spheres (F = -oint P.n dS + int_{r > r_c} n grad W dV at every r_c) and the sign of the
    heat flux against the temperature gradient at the wall (issue 36, test (a))."""
    from ..experiments.phoresis import wall_layer_of_store

    def work():
        layer, sign = wall_layer_of_store(folder, within=within)
        out = {"wall_layer": layer.to_dict(), "heat_flux_sign": sign, "table": layer.balance_table()}
        if plot is not None:
            from ..io import read_json
            from ..reproduce.plotting import plot_wall_layer

            record = folder / "measurement.json"
            first = read_json(record).get("first_order") if record.is_file() else None
            out["plot"] = str(plot_wall_layer(layer, plot, first_order=first,
                                              title=f"The wall layer of {folder} (MD; dashed: the first-order "
                                                    "Navier-Stokes theory)"))
        return out

    result = guarded(work)
    if as_json:
        emit(result, True, "")
        return
    typer.echo(result["table"])
    for shell in result["heat_flux_sign"]["shells"]:
        typer.echo(f"r = {shell['r']:.3f}: sum q_theta dT/dtheta = {shell['projection']:+.3e} +- "
                   f"{shell['projection_err']:.1e} (Fourier: < 0); effective kappa {shell['effective_kappa']:+.3g} +- "
                   f"{shell['effective_kappa_err']:.2g}")
    for shell in result["wall_layer"]["slip"]:
        where = f"r = {shell['r']:.3f}" if shell["r"] != "outer" else \
            f"r = {shell['r_min']:g} .. {shell['r_max']:g} (quoted)"
        typer.echo(f"{where}: V_z from the measured slip {shell['velocity_slip']:+.2e} +- "
                   f"{shell['velocity_slip_err']:.1e}, from MD's heat flux (q_t / 5p) {shell['velocity_heat_flux']:+.2e} "
                   f"+- {shell['velocity_heat_flux_err']:.1e}")


@phoresis_app.command("creep")
def phoresis_creep(
    folder: Annotated[Path, typer.Argument(help="a `phoresis md --out` folder (measurement.json, profiles.nc)")],
    shell: Annotated[int, typer.Option(help="the profile shell whose temperature drives the creep (0: the one at "
                                       "the wall)", min=0)] = 0,
    as_json: JSON = False,
):
    """The first-order candidate: the thermal-creep velocity (theory.phoresis.creep_velocity) of
    the measured surface temperature of a finished MD measurement, beside the measured V_z."""
    from ..experiments import phoresis as pmd
    from ..io import read_json

    def work():
        if not folder.is_dir():
            raise GrainflowInputError(f"FOLDER {str(folder)!r} is not a folder")
        for name in ("measurement.json", "profiles.nc"):
            input_file(folder / name)
        m = read_json(folder / "measurement.json", keys=("eta", "density", "temperature", "velocity",
                                                          "velocity_err", "velocity_theory", "potential", "boundary"))
        import xarray as xr
        with xr.open_dataset(folder / "profiles.nc") as profiles:
            creep = pmd.creep_from_profiles(profiles.load(), eta=m["eta"], density=m["density"],
                                            temperature=m["temperature"], shell=shell)
        return {**creep, "velocity_md_z": m["velocity"][2], "velocity_md_z_err": m["velocity_err"][2],
                "velocity_theory_z": m["velocity_theory"][2], "potential": m["potential"], "boundary": m["boundary"]}

    emit(guarded(work), as_json, "self-phoresis: thermal creep of the measured surface temperature")


@phoresis_app.command("gas-response")
def phoresis_gas_response(
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.2,
    box: INTRUDER_BOX = 24.0,
    modes: Annotated[str, typer.Option(help="Fourier modes m of W(z) = w0 sum cos(2 pi m z/L), comma-separated")]
    = "1,2,3",
    w0: Annotated[float, typer.Option("--w0", help="amplitude of each mode (units of T_init)", callback=POSITIVE)] = 0.15,
    realisations: Annotated[int, typer.Option(help="independent realisations", min=1)] = 4,
    duration: Annotated[float, typer.Option(help="measured time per realisation", callback=POSITIVE)] = 2e4,
    equilibrate: Annotated[float, typer.Option(help="transient per realisation", callback=NONNEGATIVE)] = 1000.0,
    seed: Annotated[int, typer.Option(help="master seed", min=0)] = 0,
    workers: Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)] = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="folder: response.json and the realisations "
                                                "(resumable)", callback=folder_option())] = None,
    as_json: JSON = False,
):
    """The gas's own xi, gamma and density shift, measured in MD from a weak W(z) of several
    modes (grainflow.gas_response), beside the kinetic theory's (Enskog, Enskog pressure, ideal)."""
    from ..experiments.response import measure_gas_response

    try:
        mode_list = [int(m) for m in modes.split(",") if m.strip()]
    except ValueError:
        raise typer.BadParameter(f"not integers: {modes!r}", param_hint="--modes") from None

    def work():
        r = measure_gas_response(alpha=alpha, delta=delta, density=density, box=box, modes=mode_list, w0=w0,
                                 realisations=realisations, duration=duration, equilibrate=equilibrate, seed=seed,
                                 workers=workers, store=None if out is None else out / "md", progress=not as_json)
        result = r.to_dict()
        if out is not None:
            from ..io import write_json
            write_json(out / "response.json", result)
        return result

    emit(guarded(work), as_json, "the gas's linear response")

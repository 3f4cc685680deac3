"""`grainflow optimal convection`: the band-limited W that drives the strongest O(W^2) flow."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import GrainflowInputError
from ._common import (
    ETA0,
    FINITE,
    GAMMA,
    JSON,
    LZ,
    OUT,
    PLOT,
    POSITIVE,
    draw,
    emit,
    guarded,
    kinetic_state,
    write_dataset,
)

optimal_app = typer.Typer(rich_markup_mode=None, no_args_is_help=True,
                          help="Optimal potentials: the W of given strength that drives the most flow (O(W^2), "
                               "or the nonlinear hydrodynamics: `optimal hydro`).")

# the options the nonlinear and MD optima share (the paper's gas and Fig. K's boxes)
BOX_LX = Annotated[float, typer.Option("--lx", help="box length Lx (sigma)", callback=POSITIVE)]
BOX_LY = Annotated[float, typer.Option("--ly", help="box length Ly (sigma)", callback=POSITIVE)]
MODES = Annotated[int, typer.Option(help="Fourier modes |m_x|, |m_y| <= modes of W", min=1)]
GAS_ALPHA = Annotated[float, typer.Option(help="restitution (Delta model)", callback=FINITE)]
GAS_DELTA = Annotated[float, typer.Option(help="Delta-model kick", callback=FINITE)]
GAS_DENSITY = Annotated[float, typer.Option(help="mean number density n0", callback=POSITIVE)]
HYDRO_NX = Annotated[int, typer.Option(help="hydrodynamic grid points along x", min=8)]
HYDRO_NY = Annotated[int, typer.Option(help="hydrodynamic grid points along y", min=8)]


class Norm(str, Enum):
    l2 = "l2"
    max = "max"


class Target(str, Enum):
    u_kin = "u_kin"
    two_mode = "two-mode"


@optimal_app.command("convection")
def convection(
    lx: Annotated[float, typer.Option("--lx", help="box length Lx (sigma)", callback=POSITIVE)] = 60.0,
    ly: Annotated[float, typer.Option("--ly", help="box length Ly (sigma)", callback=POSITIVE)] = 30.0,
    lz: LZ = None,
    modes: Annotated[int, typer.Option(help="Fourier modes |m_x|, |m_y| (, |m_z|) <= modes of W", min=1)] = 2,
    norm: Annotated[Norm, typer.Option(help="l2: rms W = 1; max: max |W| = 1")] = Norm.l2,
    target: Annotated[Target, typer.Option(help="maximise u_kin, or the amplitude along the two-mode flow")] = Target.u_kin,
    xi: Annotated[float, typer.Option(help="screening length xi, Eq. (corr)", callback=POSITIVE)] = 3.0,
    gamma: GAMMA = 1.0,
    eta0: ETA0 = 1.0,
    alpha: Annotated[Optional[float], typer.Option(help="restitution: xi, gamma, eta0 from the Delta model",
                                                   callback=FINITE)] = None,
    delta: Annotated[Optional[float], typer.Option(help="Delta-model kick (with --alpha, --density)", callback=FINITE)] = None,
    density: Annotated[Optional[float], typer.Option(help="number density n0 (with --alpha, --delta)",
                                                     callback=FINITE)] = None,
    starts: Annotated[int, typer.Option(help="starting points of the u_kin ascent", min=1)] = 4,
    seed: Annotated[int, typer.Option(help="seed of the random starting points", min=0)] = 0,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """The W of unit norm maximising u_kin (an ascent) or the amplitude along the two-mode
    flow (the top eigenpair of the quadratic form); its gain over the two-mode W."""
    from ..theory.optimal import optimal_convection

    def work():
        lengths = (lx, ly) if lz is None else (lx, ly, lz)
        state = kinetic_state(alpha, delta, density, len(lengths))
        coefficients: dict = {"state": state} if state is not None else {"xi": xi, "gamma": gamma, "eta0": eta0}
        result = optimal_convection(lengths, modes=modes, norm=norm.value, target=target.value, starts=starts,
                                    seed=seed, **coefficients)
        out_dict = result.to_dict()
        write_dataset(out_dict, result.dataset(), out)
        if plot is not None and len(lengths) != 2:
            raise GrainflowInputError("--plot draws 2D potentials")
        from ..reproduce.plotting import plot_optimal
        draw(out_dict, plot, lambda path: plot_optimal(result, path))
        return out_dict

    emit(guarded(work), as_json, "optimal potential")


@optimal_app.command("hydro")
def hydro(
    lx: BOX_LX = 960.0,
    ly: BOX_LY = 240.0,
    rms: Annotated[float, typer.Option(help="rms of W (units of T_init)", callback=POSITIVE)] = 0.5,
    modes: MODES = 2,
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.028,
    nx: HYDRO_NX = 64,
    ny: HYDRO_NY = 16,
    maxiter: Annotated[int, typer.Option(help="L-BFGS iterations per start", min=1)] = 40,
    mean_flow: Annotated[bool, typer.Option("--mean-flow/--no-mean-flow",
                                            help="maximise u_kin with the net current (what MD's u_kin measures) "
                                                 "or the flow relative to it")] = True,
    validity: Annotated[bool, typer.Option("--validity", help="also the rms up to which the O(W^2) optimum's "
                                                              "nonlinear flow stays within 90 % of its O(W^2) "
                                                              "flow")] = False,
    build_up: Annotated[bool, typer.Option("--build-up", help="also the time the optimum's and the two-mode W's "
                                                              "flows take to build up from rest (the march, "
                                                              "32 x 8)")] = False,
    plot: PLOT = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """The W of given rms whose nonlinear steady flow (grainflow.hydro) is strongest: an
    ascent with the exact gradient from the O(W^2) optimum and the two-mode W; its gain over
    the two-mode W's nonlinear flow, beside the O(W^2) optimum's gain."""
    from rich.console import Console

    from ..theory.kinetics import DeltaModel
    from ..theory.optimal import fourier_basis, reference_potential
    from ..theory.optimal.hydro import build_up_time, optimal_convection_hydro, perturbative_validity

    def work():
        gas = DeltaModel(alpha, delta, density)
        console = Console(stderr=True)
        shown = (lambda i, u: console.print(f"solve {i}: objective {u:.4g}") if i % 10 == 0 else None) \
            if not as_json else None
        result = optimal_convection_hydro((lx, ly), gas, rms=rms, modes=modes, shape=(nx, ny), maxiter=maxiter,
                                          mean_flow=mean_flow, progress=shown)
        out_dict = result.to_dict()
        if validity:
            v = perturbative_validity((lx, ly), gas, modes=modes, shape=(nx, ny))
            out_dict["perturbative_validity_rms"] = v["rms"]
            out_dict["perturbative_validity"] = {"level": v["level"],
                                                 "ratios": {f"{k:.6g}": r for k, r in sorted(v["ratios"].items())}}
        if build_up:
            coarse = (32, 8)
            optimum_W = fourier_basis(result.lengths, modes, shape=coarse).field(result.coefficients)
            two_mode_W = rms * reference_potential(result.lengths, "l2", coarse)
            out_dict["build_up"] = {name: {k: b[k] for k in ("time", "fraction", "u_kin_steady", "wall_seconds")}
                                    for name, W in (("optimum", optimum_W), ("two-mode", two_mode_W))
                                    for b in [build_up_time(W, result.lengths, gas, shape=coarse)]}
        write_dataset(out_dict, result.dataset(), out)
        from ..reproduce.plotting import plot_optimal_hydro
        draw(out_dict, plot, lambda path: plot_optimal_hydro(result, path))
        return out_dict

    emit(guarded(work), as_json, "optimal potential (nonlinear hydrodynamics)")


@optimal_app.command("hydro-gains")
def hydro_gains_command(
    lx: BOX_LX = 960.0,
    ly: BOX_LY = 240.0,
    rms: Annotated[str, typer.Option(help="rms values of W, comma-separated")] = "0.05,0.1,0.25,0.5,1,2",
    modes: MODES = 2,
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.028,
    nx: HYDRO_NX = 64,
    ny: HYDRO_NY = 16,
    maxiter: Annotated[int, typer.Option(help="L-BFGS iterations per start", min=1)] = 12,
    out: OUT = None,
    as_json: JSON = False,
):
    """Against rms: the gain over the two-mode W of the hydrodynamic optimum and of the O(W^2)
    optimum on the nonlinear hydrodynamics, beside the O(W^2) gain (theory.optimal.hydro_gains)."""
    from ..theory.kinetics import DeltaModel
    from ..theory.optimal.hydro import hydro_gains

    def work():
        try:
            values = [float(v) for v in rms.split(",")]
        except ValueError:
            raise GrainflowInputError(f"--rms must be comma-separated numbers, got {rms!r}") from None
        ds = hydro_gains((lx, ly), DeltaModel(alpha, delta, density), rms=values, modes=modes, shape=(nx, ny),
                         maxiter=maxiter)
        result = {"rms": values, **{k: ds[k].values.tolist() for k in ds.data_vars if ds[k].ndim == 1},
                  "mean_flow_hydro_optimum": ds["mean_flow_hydro_optimum"].values.tolist()}
        write_dataset(result, ds, out)
        return result

    emit(guarded(work), as_json, "optimal W against rms (nonlinear hydrodynamics)")


@optimal_app.command("md")
def md_loop(
    out: Annotated[Path, typer.Option("--out", help="folder: every evaluation (resumable), optimal_md.json")],
    lx: BOX_LX = 480.0,
    ly: BOX_LY = 120.0,
    rms: Annotated[float, typer.Option(help="rms of W (units of T_init)", callback=POSITIVE)] = 0.5,
    modes: MODES = 2,
    alpha: GAS_ALPHA = 0.85,
    delta: GAS_DELTA = 0.1643,
    density: GAS_DENSITY = 0.028,
    generations: Annotated[int, typer.Option(help="CMA-ES generations", min=0)] = 6,
    popsize: Annotated[Optional[int], typer.Option(help="CMA-ES population (default 4 + 3 ln dim)", min=2)] = None,
    sigma0: Annotated[float, typer.Option(help="CMA-ES initial step on the unit sphere of coefficients",
                                          callback=POSITIVE)] = 0.25,
    realisations: Annotated[int, typer.Option(help="MD realisations per evaluation", min=3)] = 4,
    duration: Annotated[float, typer.Option(help="measured time per realisation", callback=POSITIVE)] = 2e4,
    equilibrate: Annotated[float, typer.Option(help="the least equilibration per realisation",
                                               callback=POSITIVE)] = 2000.0,
    build_up_factor: Annotated[float, typer.Option(help="equilibrate this many build-up times (the hydrodynamic "
                                                        "march's)", callback=POSITIVE)] = 3.0,
    max_equilibrate: Annotated[float, typer.Option(help="the most equilibration per realisation",
                                                   callback=POSITIVE)] = 1e5,
    seed: Annotated[int, typer.Option(help="master seed", min=0)] = 0,
    verify: Annotated[bool, typer.Option("--verify/--no-verify", help="re-measure the winner and the two-mode W "
                                                                      "on fresh seeds")] = True,
    verify_realisations: Annotated[Optional[int], typer.Option(help="fresh-seed realisations (default 2 x "
                                                                    "--realisations)", min=3)] = None,
    verify_duration: Annotated[Optional[float], typer.Option(help="fresh-seed time per realisation (default "
                                                                  "--duration)", callback=POSITIVE)] = None,
    second_box: Annotated[Optional[str], typer.Option(help="LX,LY: also verify the winner in this box")] = None,
    workers: Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)] = None,
    ship: Annotated[Optional[Path], typer.Option(help="write the verified winner there as W_<Lx>x<Ly>.npy (cell "
                                                     "centres) and .json (the protocol that verified it)")] = None,
    plot: PLOT = None,
    as_json: JSON = False,
):
    """MD in the loop: CMA-ES over W of given rms on the MD flow itself (each evaluation a
    compare run after the candidate's measured build-up), from the hydrodynamic optimum and
    the two-mode W; the winner re-measured on fresh seeds (experiments.optimal_md)."""
    from rich.console import Console

    from ..experiments.optimal_md import optimal_md, ship_winner

    def work():
        box2 = None
        if second_box is not None:
            try:
                box2 = tuple(float(v) for v in second_box.split(","))
            except ValueError:
                box2 = ()
            if len(box2) != 2:
                raise GrainflowInputError(f"--second-box must be LX,LY, got {second_box!r}")
        console = Console(stderr=True)
        r = optimal_md((lx, ly), rms=rms, modes=modes, alpha=alpha, delta=delta, density=density,
                       generations=generations, popsize=popsize, sigma0=sigma0, realisations=realisations,
                       duration=duration, equilibrate=equilibrate, build_up_factor=build_up_factor,
                       max_equilibrate=max_equilibrate, seed=seed, out=out, workers=workers,
                       verify=verify, verify_realisations=verify_realisations,
                       verify_duration=verify_duration, second_box=box2,
                       progress=None if as_json else console.print)
        result = {**r.to_dict(), "out": str(out)}
        if ship is not None:
            npy, js = ship_winner(r, ship)
            result["shipped"] = [str(npy), str(js)]
        if plot is not None and r.verification:
            from ..reproduce.plotting import plot_optimal_md
            draw(result, plot, lambda path: plot_optimal_md(out, path))
        return result

    emit(guarded(work), as_json, "optimal W, MD in the loop")


@optimal_app.command("intruder")
def intruder(
    xi: Annotated[float, typer.Option(help="screening length xi (units of R when --radius 1)", callback=POSITIVE)] = 0.85,
    radius: Annotated[float, typer.Option(help="intruder radius R", callback=POSITIVE)] = 1.0,
    lmax: Annotated[int, typer.Option(help="harmonics l <= lmax of W (every m)", min=1)] = 2,
    radial_basis: Annotated[str, typer.Option(help="decay lengths s_k of the radial basis exp(-(r-R)/(s_k R)), "
                                                    "comma-separated (units of R)")] = "0.5,1,2",
    boundary: Annotated[str, typer.Option(help="no-slip or slip")] = "no-slip",
    gamma: GAMMA = 1.0,
    eta: Annotated[float, typer.Option(help="shear viscosity eta of the bath", callback=POSITIVE)] = 1.0,
    as_json: JSON = False,
):
    """The W of unit l2 norm (over r > R) with the fastest intruder, and its gain over the
    Janus W of the same norm (the generalised eigenproblems of V_z's quadratic form, one per m)."""
    from ..theory.optimal import optimal_intruder

    def work():
        try:
            scales = [float(v) for v in radial_basis.split(",")]
        except ValueError:
            raise GrainflowInputError(f"--radial-basis must be comma-separated numbers, got {radial_basis!r}") from None
        return optimal_intruder(radius=radius, xi=xi, lmax=lmax, radial_basis=scales, boundary=boundary,
                                gamma=gamma, eta=eta).to_dict()

    emit(guarded(work), as_json, "optimal intruder")


@optimal_app.command("active")
def active(
    xi: Annotated[float, typer.Option(help="screening length xi (units of R when --radius 1)", callback=POSITIVE)] = 0.85,
    radius: Annotated[float, typer.Option(help="particle radius R", callback=POSITIVE)] = 1.0,
    lmax: Annotated[int, typer.Option(help="harmonics l <= lmax of the surface activity", min=1)] = 3,
    as_json: JSON = False,
):
    """The axisymmetric surface activity of unit l2 norm with the fastest active particle
    (Fig. E's model), and its gain over Fig. E's A0 (1 + cos theta) of the same norm."""
    from ..theory.optimal import optimal_active_particle

    emit(guarded(lambda: optimal_active_particle(xi=xi, radius=radius, lmax=lmax).to_dict()), as_json,
         "optimal active particle")

"""`grainflow optimal convection`: the band-limited W that drives the strongest O(W^2) flow."""

from __future__ import annotations

from enum import Enum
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
                          help="Optimal potentials: the W of given strength that drives the most flow (O(W^2)).")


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

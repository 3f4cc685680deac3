"""The gas's own response to W in MD: `grainflow response` (one mode W = w0 cos(2 pi M x/Lx) at +w0
and -w0, experiments.response), `grainflow fluxes` (its heat flux and kinetic stress,
experiments.fluxes) and `grainflow distribution` (the homogeneous gas's velocity distribution,
experiments.homogeneous), each beside the theory."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from ._common import FINITE, JSON, NONNEGATIVE, POSITIVE, dask_executor, emit, fail, folder_option, guarded

# the options the commands of the gas's response share
DIM = Annotated[int, typer.Option(help="2 (disks) or 3 (spheres): the number of --box lengths")]
DENSITY = Annotated[float, typer.Option(help="number density: N = round(density x volume)", callback=POSITIVE)]
MODE_BOX = Annotated[float, typer.Option(
    help="the box: --box LX LY [LZ] (LX along the mode; whole numbers of MD cells)", callback=POSITIVE)]
MODE = Annotated[int, typer.Option(help="the mode M: k = 2 pi M / LX", min=1)]
W0 = Annotated[float, typer.Option(help="the amplitude of W = w0 cos(k x) (run at +w0 and -w0)", callback=FINITE)]
ALPHA = Annotated[float, typer.Option(help="coefficient of restitution", callback=FINITE)]
DELTA = Annotated[float, typer.Option(help="Delta-model energy injection", callback=FINITE)]
REALISATIONS = Annotated[int, typer.Option(help="independent realisations per sign (>= 3)", min=3)]
WORKERS = Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)]



def response(
    ctx: typer.Context,
    dim: DIM = 2,
    density: DENSITY = 0.028,
    box: MODE_BOX = 2654.0,
    mode: MODE = 1,
    w0: W0 = 0.2,
    alpha: ALPHA = 0.85,
    delta: DELTA = 0.1643,
    realisations: REALISATIONS = 4,
    duration: Annotated[float, typer.Option(help="measured time per realisation", callback=POSITIVE)] = 2e4,
    equilibrate: Annotated[Optional[float], typer.Option(
        help="transient per realisation [default: max(1000, 3/(nu k^2)), 3 times the mode's slowest "
             "hydrodynamic time]", callback=NONNEGATIVE)] = None,
    seed: Annotated[int, typer.Option(help="master seed (the same for both signs)", min=0)] = 0,
    workers: WORKERS = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Dask scheduler address, e.g. tcp://host:8786")] = None,
    store: Annotated[Optional[Path], typer.Option(help="folder: the resumable MD stores plus/ and minus/",
                                                  callback=folder_option())] = None,
    with_fluxes: Annotated[bool, typer.Option("--fluxes", help="also the heat flux q_k (streaming and collisional) "
                                              "and the normal stresses (grainflow fluxes, same ensembles' seeds)")] = False,
    as_json: JSON = False,
):
    """The gas's response to one mode of W at +w0 and -w0: n1_k/W_k and T1_k/W_k (the odd
    part), the checks (the even part at k), the second-order response at 2k, and the
    Navier-Stokes and kinetic theories beside them; with --fluxes the heat flux and stresses."""
    from ..experiments.response import measure_response

    lengths = _lengths(ctx, box, dim)

    def work():
        with dask_executor(scheduler) as executor:
            return measure_response(lengths, density=density, mode=mode, w0=w0, alpha=alpha, delta=delta,
                                    realisations=realisations, duration=duration, equilibrate=equilibrate,
                                    seed=seed, executor=executor, workers=workers, store=store,
                                    progress=not as_json, fluxes=with_fluxes).to_dict()

    result = guarded(work)
    if as_json:
        sys.stdout.write(json.dumps(result) + "\n")
        return
    flat = {k: v for k, v in result.items() if not isinstance(v, dict | list)}
    for gas, t in result["theory"].items():
        if "n_response" in t:
            flat[f"theory {gas}"] = (f"n {t['n_response']:.5g}, T {t['T_response']:.4g}; kinetic n "
                                     f"{t.get('n_response_kinetic', float('nan')):.5g}, T "
                                     f"{t.get('T_response_kinetic', float('nan')):.4g}")
    if result.get("fluxes"):
        f = result["fluxes"]
        for key in ("q_response", "q_collisional", "stress_anisotropy", "stress_anisotropy_collisional"):
            flat[key], flat[f"{key}_err"] = f[key], f[f"{key}_err"]
    emit(flat, False, "the gas's response to one mode")


def distribution(
    ctx: typer.Context,
    dim: DIM = 2,
    density: DENSITY = 0.028,
    box: Annotated[float, typer.Option(help="the periodic box: --box LX LY [LZ]", callback=POSITIVE)] = 267.0,
    alpha: ALPHA = 0.85,
    delta: DELTA = 0.1643,
    seeds: Annotated[int, typer.Option(help="independent realisations, seeds 0..SEEDS-1 (>= 2)", min=2)] = 4,
    duration: Annotated[float, typer.Option(help="sampled time per seed", callback=POSITIVE)] = 2e4,
    equilibrate: Annotated[float, typer.Option(help="transient per seed", callback=NONNEGATIVE)] = 2000.0,
    interval: Annotated[float, typer.Option(help="time between velocity snapshots", callback=POSITIVE)] = 5.0,
    as_json: JSON = False,
):
    """The homogeneous driven gas's velocity distribution in MD: its Sonine coefficients a2, a3,
    a4 and the free-streaming response of the measured F (n1/W, T1/W: the velocity filtration's
    collisionless limit) beside the first-Sonine theory; feed the a_p to `kinetics --response
    --sonine`."""
    from ..experiments.homogeneous import velocity_distribution

    lengths = _lengths(ctx, box, dim)
    result = guarded(lambda: velocity_distribution(lengths, density=density, alpha=alpha, delta=delta,
                                                   seeds=range(seeds), equilibrate=equilibrate, duration=duration,
                                                   interval=interval))
    if as_json:
        sys.stdout.write(json.dumps(result) + "\n")
        return
    emit({k: v for k, v in result.items() if not isinstance(v, dict | list)}, False,
         "the homogeneous gas's velocity distribution")


def _lengths(ctx: typer.Context, box: float, dim: int) -> tuple[float, ...]:
    """--box LX and the extra box lengths typer leaves in ctx.args, checked against --dim."""
    rest = list(ctx.args)
    try:
        lengths = (box, *(float(a) for a in rest))
    except ValueError:
        fail(f"--box takes {dim} lengths LX LY{' LZ' if dim == 3 else ''}, got extra arguments {rest}")
    if dim not in (2, 3):
        fail(f"--dim must be 2 or 3, got {dim}")
    if len(lengths) != dim:
        fail(f"--box takes {dim} lengths for --dim {dim}, got {len(lengths)}: {list(lengths)}")
    return lengths


def fluxes(
    ctx: typer.Context,
    dim: DIM = 2,
    density: DENSITY = 0.028,
    box: MODE_BOX = 2654.0,
    mode: MODE = 10,
    w0: W0 = 0.2,
    alpha: ALPHA = 0.85,
    delta: DELTA = 0.1643,
    realisations: REALISATIONS = 4,
    duration: Annotated[float, typer.Option(help="sampled time per realisation", callback=POSITIVE)] = 2e4,
    interval: Annotated[float, typer.Option(help="time between samples of the grains' states",
                                            callback=POSITIVE)] = 2.0,
    equilibrate: Annotated[Optional[float], typer.Option(
        help="transient per realisation [default: max(1000, 3/(nu k^2))]", callback=NONNEGATIVE)] = None,
    seed: Annotated[int, typer.Option(help="master seed (realisation r: seed + r, both signs)", min=0)] = 0,
    workers: WORKERS = None,
    store: Annotated[Optional[Path], typer.Option(help="folder: one file per sign and realisation (resumable)",
                                                  callback=folder_option())] = None,
    as_json: JSON = False,
):
    """The streaming heat flux q_k and the kinetic normal-stress difference of the gas's response to one
    mode of W (sampled states, at +w0 and -w0), beside the Navier-Stokes and the kinetic theory."""
    from ..experiments.fluxes import measure_fluxes

    lengths = _lengths(ctx, box, dim)
    result = guarded(lambda: measure_fluxes(lengths, density=density, mode=mode, w0=w0, alpha=alpha, delta=delta,
                                            realisations=realisations, duration=duration, interval=interval,
                                            equilibrate=equilibrate, seed=seed, workers=workers,
                                            store=store).to_dict())
    if as_json:
        sys.stdout.write(json.dumps(result) + "\n")
        return
    flat = {k: v for k, v in result.items() if not isinstance(v, dict | list)}
    for gas, t in result["theory"].items():
        flat[f"theory {gas}"] = (f"q NS {t['q']:.3g}, q kinetic (streaming) {t['q_kinetic_streaming']:.3g}, "
                                 f"P_xx - P_perp kinetic {t['stress_anisotropy_kinetic']:.3g}")
    emit(flat, False, "the heat flux and stress of the response to one mode")

"""The held intruder's system, shared by `predict` and `measure`: W tapered to zero inside the
box, W on the MD cells, the checked geometry (radius, box, N, free volume), and the gases
of the kinetic theory (`GASES`; the elastic control).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...errors import GrainflowInputError
from ...validation import finite, positive


def taper_to_zero(W: Callable, *, inner: float, outer: float) -> Callable:
    """W times a smooth (C^1) cut-off: 1 for r <= inner, cos^2 down to 0 at r = outer, 0 beyond."""
    if not 0 < inner < outer:
        raise GrainflowInputError(f"the taper needs 0 < inner < outer, got {inner:g}, {outer:g}")

    def tapered(r, theta, phi):
        r = np.asarray(r, dtype=float)
        s = np.clip((r - inner) / (outer - inner), 0.0, 1.0)
        cut = np.where(s >= 1.0, 0.0, np.cos(0.5 * np.pi * s) ** 2)  # exactly 0 from `outer` on
        return np.asarray(W(r, theta, phi), dtype=float) * cut
    # the cut-off's second derivative jumps at both ends: radial quadratures break there
    tapered.breakpoints = (float(inner), float(outer)) + tuple(getattr(W, "breakpoints", ()) or ())  # type: ignore[attr-defined]
    return tapered


def cell_potential(W: Callable, *, lengths, centre, radius: float, cell_size: float = 1.0) -> np.ndarray:
    """W(r, theta, phi) about `centre` at the MD cell centres (theta from +z), with r
    clamped to `radius` in cells that reach inside the intruder."""
    from ...md.cells import CellGrid

    grid = CellGrid(*lengths, cell_size=cell_size)
    X = np.meshgrid(*grid.centres(), indexing="ij")
    d = [X[k] - centre[k] for k in range(3)]
    r = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        theta = np.arccos(np.clip(np.where(r > 0, d[2] / r, 1.0), -1.0, 1.0))
    phi = np.arctan2(d[1], d[0])
    try:
        values = np.asarray(W(np.maximum(r, radius), theta, phi), dtype=float)
    except Exception as exc:  # the user's function
        raise GrainflowInputError(f"your potential raised: {exc!r}") from None
    values = np.broadcast_to(values, r.shape).copy()
    if not np.all(np.isfinite(values)):
        raise GrainflowInputError("the potential is not finite at every cell centre")
    return values


GASES: dict[str, dict[str, str]] = {
    "enskog": {"pressure": "enskog", "transport": "enskog"},
    "enskog-pressure": {"pressure": "enskog", "transport": "dilute"},
    "ideal": {"pressure": "ideal", "transport": "dilute"},
}


def _system(W, radius, box, density, cell_size, taper):
    """The checked geometry shared by `predict` and `measure`: (R, lengths, N, free volume,
    taper inner, outer, the tapered W)."""
    R = positive("radius", radius)
    if np.ndim(box) == 0:
        lengths = (positive("box", box),) * 3
    else:
        values = list(np.asarray(box, dtype=object).ravel())
        if len(values) != 3:
            raise GrainflowInputError(f"box must be L (a cube) or (Lx, Ly, Lz), got {box!r}")
        lengths = tuple(positive(f"box[{k}]", v) for k, v in enumerate(values))
    cell_size = positive("cell_size", cell_size)
    density = positive("density", density)
    if not callable(W):
        raise GrainflowInputError(f"W must be a callable W(r, theta, phi), got {type(W).__name__}")
    if 2 * R + 1.0 >= min(lengths):
        raise GrainflowInputError(f"radius: an intruder of radius {R:g} does not fit the box {lengths} "
                                  "(need 2 R + diameter < the smallest side)")
    free = math.prod(lengths) - 4.0 / 3.0 * math.pi * R**3
    n_particles = int(round(density * free))
    if n_particles < 2:
        raise GrainflowInputError(f"density {density:g} leaves {n_particles} particles in the free volume {free:.4g}")
    outer = 0.5 * min(lengths) - cell_size
    if taper is None:
        inner = 0.5 * (R + outer)
    else:
        if np.ndim(taper) != 1 or len(taper) != 2:
            raise GrainflowInputError(f"taper must be (inner, outer), got {taper!r}")
        inner, outer = (finite(f"taper[{k}]", v) for k, v in enumerate(taper))
    if not R < inner < outer <= 0.5 * min(lengths):
        raise GrainflowInputError(f"taper: ({inner:g}, {outer:g}) must lie between the intruder (R = {R:g}) "
                                  f"and the box faces ({0.5 * min(lengths):g})")
    return R, lengths, n_particles, free, inner, outer, taper_to_zero(W, inner=inner, outer=outer)


def is_equilibrium(alpha, delta) -> bool:
    """alpha = 1 and delta = 0: elastic grains without injection, a gas in equilibrium."""
    return float(alpha) == 1.0 and float(delta) == 0.0


def elastic_gas(density: float, gas: str, temperature: float = 1.0) -> tuple[float, float]:
    """(shear viscosity, mean free path) of elastic hard spheres (m = sigma = 1) at `temperature`:
    Chapman-Enskog eta = (5/16) sqrt(T/pi), mean free path 1/(sqrt 2 pi n chi); with gas
    "enskog" the Enskog factor of eta (`DeltaModel.enskog_factors`) and chi, else chi = 1."""
    from ...theory.kinetics import enskog_factors

    f = enskog_factors(density, 3) if gas == "enskog" else {"eta": 1.0, "collision_rate": 1.0}
    return (f["eta"] * 5.0 / 16.0 * math.sqrt(temperature / math.pi),
            1.0 / (math.sqrt(2) * math.pi * density * f["collision_rate"]))



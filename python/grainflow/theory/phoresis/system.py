"""The held intruder's system, shared by the theory for MD's periodic box and MD itself: W tapered
smoothly to zero inside the box (a W that is not periodic would otherwise jump across the faces),
the checked geometry (radius, box, number of grains, free volume) and the kinetic theory's gases.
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


GASES: dict[str, dict[str, str]] = {
    "enskog": {"pressure": "enskog", "transport": "enskog"},
    "enskog-pressure": {"pressure": "enskog", "transport": "dilute"},
    "ideal": {"pressure": "ideal", "transport": "dilute"},
}


def intruder_system(W, radius, box, density, cell_size, taper):
    """The checked geometry of a held intruder in MD's periodic box, shared by the theory for that
    box and MD: (R, lengths, N, free volume, taper inner, outer, the tapered W). N is the grains the
    density puts in the free volume (the box less the intruder); by default W is tapered from halfway
    between R and `outer` = L/2 - cell_size to zero at `outer` (`taper_to_zero`)."""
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


__all__ = ["GASES", "intruder_system", "taper_to_zero"]

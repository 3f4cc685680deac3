"""The held intruder on MD's cells, shared by `predict` and `measure`: W on the MD cells and
the elastic control's gas. The tapered W, the checked geometry (radius, box, N, free volume) and
the kinetic theory's gases are the theory's (`theory.phoresis.system`), shared with it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...errors import GrainflowInputError
from ...theory.phoresis.system import GASES, intruder_system, taper_to_zero

__all__ = ["GASES", "cell_potential", "elastic_gas", "intruder_system", "is_equilibrium", "taper_to_zero"]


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



"""The named potentials, in one neutral place used by the theory, the MD and the figures.

    two-mode    W = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)], Eq. (Wpart) (2D)
    three-mode  W = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly) + cos(2 pi z/Lz)] (3D)
    none        W = 0

Coordinates from the box corner (docs/conventions.md). `two_mode_shape` is the spatial
shape of the two-mode potential's O(W0^2) flow, Eq. (upart), the projection direction of the
flow estimators.

An intruder's potentials, W(r, theta, phi) about its centre (theta from +z), picklable for
worker processes, shared by the phoresis theory and the held intruder in MD:

    janus       W = W0 e^{-r/R} (1 + p cos theta), Eq. (partW)
    isotropic   W = W0 e^{-r/R} (the Janus profile without its dipole: a null test)
    dipole      W = W1 e^{-r/R} cos theta (no O(W^2) velocity at all: a decisive test)
    no_potential  W = 0
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial

import numpy as np

from .errors import GrainflowInputError
from .validation import finite, lengths_for, positive

#: the named potentials of `MDConfig(potential=...)` and the dimension each needs (None: any)
NAMED_POTENTIALS: dict[str, int | None] = {"two-mode": 2, "three-mode": 3, "none": None}


def two_mode_potential(lengths: Sequence[float], W0: float = 1.0) -> Callable:
    """W(x, y) = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)], Eq. (Wpart) (box corner at 0)."""
    Lx, Ly = lengths_for("lengths", lengths, 2)
    W0 = finite("W0", W0)

    def W(x, y):
        return -W0 * (np.cos(2.0 * np.pi * x / Lx) + np.cos(2.0 * np.pi * y / Ly))

    return W


def three_mode_potential(lengths: Sequence[float], W0: float = 1.0) -> Callable:
    """W(x, y, z) = -W0 [cos(2 pi x/Lx) + cos(2 pi y/Ly) + cos(2 pi z/Lz)], the 3D
    counterpart of Eq. (Wpart) (box corner at 0)."""
    Lx, Ly, Lz = lengths_for("lengths", lengths, 3)
    W0 = finite("W0", W0)

    def W(x, y, z):
        return -W0 * (np.cos(2.0 * np.pi * x / Lx) + np.cos(2.0 * np.pi * y / Ly) + np.cos(2.0 * np.pi * z / Lz))

    return W


def named_potential(name: str, lengths: Sequence[float], W0: float) -> Callable:
    """The callable W of a named potential ("two-mode", "three-mode") for a box."""
    if name == "two-mode":
        return two_mode_potential(lengths, W0)
    if name == "three-mode":
        return three_mode_potential(lengths, W0)
    raise GrainflowInputError(f"name must be 'two-mode' or 'three-mode' (a named potential), got {name!r}")


def two_mode_shape(x: np.ndarray, y: np.ndarray, lengths) -> tuple[np.ndarray, np.ndarray]:
    """The spatial shape of Eq. (upart) at cell centres x (nx,), y (ny,):
    (Lx sin(kx x) cos(ky y), -Ly cos(kx x) sin(ky y)), kx = 2 pi/Lx, ky = 2 pi/Ly."""
    Lx, Ly = (float(v) for v in lengths)
    X, Y = np.meshgrid(np.asarray(x, float), np.asarray(y, float), indexing="ij")
    ax, ay = 2 * np.pi * X / Lx, 2 * np.pi * Y / Ly
    return Lx * np.sin(ax) * np.cos(ay), -Ly * np.cos(ax) * np.sin(ay)


# --- an intruder's potentials, W(r, theta, phi) ----------------------------------------------

def _janus(r, theta, phi, *, radius, W0, p):
    return W0 * np.exp(-r / radius) * (1 + p * np.cos(theta))


def janus(w0: float = 1.0, p: float = 1.0, radius: float = 1.0) -> Callable:
    """W = W0 e^{-r/R} (1 + p cos theta), Eq. (partW) (its multipoles: Eq. (partw),
    `theory.phoresis.janus_multipoles`)."""
    return partial(_janus, radius=positive("radius", radius), W0=finite("w0", w0), p=finite("p", p))


def isotropic(w0: float = 1.0, radius: float = 1.0) -> Callable:
    """W = W0 e^{-r/R}, the Janus profile without its dipole: no preferred direction, so
    no phoretic velocity (a null test)."""
    return janus(w0, 0.0, radius)


def _dipole(r, theta, phi, *, w1, radius):
    return w1 * np.exp(-np.asarray(r, dtype=float) / radius) * np.cos(theta)


def dipole(w1: float = 1.0, radius: float = 1.0) -> Callable:
    """W = W1 e^{-r/R} cos theta: a pure dipole, no monopole. The O(W^2) theory gives it no
    velocity at all (Eq. selectionPar pairs l with l +- 1, and it has only l = 1), and
    z -> -z maps W1 to -W1, so any V_z it has is odd in W1 (a decisive test of the theory)."""
    return partial(_dipole, w1=finite("w1", w1), radius=positive("radius", radius))


def _zero(r, theta, phi):
    return 0.0 * np.asarray(r)


def no_potential() -> Callable:
    """W = 0: a held sphere in the driven gas, no phoresis (a null test)."""
    return _zero


__all__ = ["NAMED_POTENTIALS", "dipole", "isotropic", "janus", "named_potential", "no_potential",
           "three_mode_potential", "two_mode_potential", "two_mode_shape"]

"""The optimal potentials: the inverse questions of the theory.

    convection  the band-limited W of given strength that drives the most O(W^2) flow on a
                periodic box (2D and 3D): the quadratic form through the solver's adjoint
    intruder    the W(r, theta, phi) with the fastest intruder; the surface activity with the
                fastest active particle
"""

from __future__ import annotations

from .convection import (
    CHECK_TOLERANCE,
    MAX_NORM_POWERS,
    MODES_LIMIT,
    NORMS,
    Basis,
    OptimalPotential,
    convection_gains,
    fourier_basis,
    optimal_convection,
    pairing_matrix,
    reference_potential,
)
from .intruder import (
    INTRUDER_LMAX_LIMIT,
    RADIAL_SCALES,
    OptimalActivity,
    OptimalIntruder,
    optimal_active_particle,
    optimal_intruder,
)

__all__ = ["Basis", "CHECK_TOLERANCE", "INTRUDER_LMAX_LIMIT", "MAX_NORM_POWERS", "MODES_LIMIT", "NORMS",
           "OptimalActivity", "OptimalIntruder", "OptimalPotential", "RADIAL_SCALES", "convection_gains",
           "fourier_basis", "optimal_active_particle", "optimal_convection", "optimal_intruder", "pairing_matrix",
           "reference_potential"]

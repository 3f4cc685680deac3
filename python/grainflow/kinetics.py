"""The Delta model's kinetic theory, disks and spheres: the import path `grainflow.kinetics`.
Its home is `grainflow.theory.kinetics`, and `grainflow.theory.response` for the gas's response to W
(Navier-Stokes and kinetic); this module re-exports their public names."""

from .theory.kinetics import (
    CLOSE_PACKING,
    COLLISION_INTEGRALS,
    PHI_CLOSE_PACKING,
    SQ2PI,
    SQPI2,
    CallableGasModel,
    CollisionIntegrals,
    DeltaModel,
    HomogeneousState,
    SteadyState,
    alpha_scan,
    contact_value,
    enskog_factors,
    enskog_pressure,
    mu4_star,
    mu4_star_3d,
    nu_eta_star,
    nu_eta_star_3d,
    nu_kappa_star,
    nu_kappa_star_3d,
    packing_fraction,
    sonine_moment_factor,
    zeta_star,
    zeta_star_3d,
)
from .theory.response import (
    ElasticGas,
    Response,
    contact_form_factor,
    on_cells,
    response,
    sonine_coefficient,
    sonine_polynomial,
    thermal_response,
)

__all__ = ["ElasticGas", "contact_form_factor", "on_cells", "sonine_coefficient", "sonine_polynomial", "thermal_response",
           "CLOSE_PACKING", "COLLISION_INTEGRALS", "PHI_CLOSE_PACKING", "Response", "SQ2PI", "SQPI2", "CallableGasModel",
           "CollisionIntegrals", "DeltaModel", "HomogeneousState", "SteadyState", "alpha_scan", "contact_value",
           "enskog_factors", "enskog_pressure", "mu4_star", "mu4_star_3d", "nu_eta_star", "nu_eta_star_3d",
           "nu_kappa_star", "nu_kappa_star_3d", "packing_fraction", "response", "sonine_moment_factor", "zeta_star",
           "zeta_star_3d"]

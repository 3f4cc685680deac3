"""First order in W: thermal creep at the intruder's surface, the candidate mechanism of the
motion MD shows at first order (a slip velocity driven by the surface temperature gradient).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...boundaries import boundary as boundary_of
from ...errors import GrainflowInputError
from ...validation import finite, positive
from .angular import sphere_quadrature

# --- first order in W: thermal creep at the surface ---------------------------------------



@dataclass(frozen=True)
class CreepVelocity:
    """The intruder's velocity from thermal creep at its surface (`creep_velocity`).

    `velocity` (3-vector); `temperature_dipole` a: the l = 1 part of the surface temperature
    perturbation, T1(R, n) = a . n; `slip_dipole` B: the surface slip u_s = B - (B . n) n;
    `coefficient` c_T and `boundary`; `kinematic_viscosity` eta/rho."""

    velocity: np.ndarray
    temperature_dipole: np.ndarray
    slip_dipole: np.ndarray
    coefficient: float
    boundary: str
    kinematic_viscosity: float

    def to_dict(self) -> dict:
        return {"velocity": self.velocity.tolist(), "temperature_dipole": self.temperature_dipole.tolist(),
                "slip_dipole": self.slip_dipole.tolist(), "coefficient": self.coefficient, "boundary": self.boundary,
                "kinematic_viscosity": self.kinematic_viscosity}


def surface_dipole(surface_field, *, degree: int = 16, name: str = "surface_field") -> np.ndarray:
    """a = (3/4 pi) int f(n) n dOmega: the l = 1 part of a field f(theta, phi) on the unit
    sphere, f = a . n + (other l). `surface_field` is a callable f(theta, phi) (numpy
    broadcasting) or already a 3-vector a; `degree`: the sphere quadrature's (exact for f of
    degree <= degree - 1)."""
    if callable(surface_field):
        T, P, weights = sphere_quadrature(int(degree))
        values = np.asarray(surface_field(T, P), dtype=float)
        if values.shape != T.shape:
            values = np.broadcast_to(values, T.shape) if values.ndim == 0 else values
        if values.shape != T.shape or not np.all(np.isfinite(values)):
            raise GrainflowInputError(f"{name}(theta, phi) must return finite values of the shape of theta "
                                      f"{T.shape}, got {np.shape(values)}")
        normal = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)])
        return 3.0 / (4.0 * np.pi) * np.einsum("kij,ij,ij->k", normal, values, weights)
    try:
        a = np.asarray(surface_field, dtype=float)
    except (TypeError, ValueError):
        a = np.full(0, np.nan)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise GrainflowInputError(f"{name} must be a callable f(theta, phi) or a finite 3-vector, got "
                                  f"shape {a.shape}")
    return a


def creep_velocity(surface_temperature, *, radius: float, eta: float, mass_density: float, temperature: float,
                   boundary: str = "no-slip", coefficient: float | None = None) -> CreepVelocity:
    """The velocity of a force-free sphere from thermal creep along its surface: the candidate
    first-order (in W) mechanism that the O(W^2) bulk theory does not contain.

    Derivation. At first order in W the bulk gas does not flow (grad n x grad W = O(W^2)), but
    the surface temperature T1(R, n) is first order. Within a mean free path of a wall that
    takes tangential momentum (diffuse or bounce-back) a tangential temperature gradient makes
    the gas creep towards the hotter part with the slip velocity (Maxwell 1879)

        u_s = c_T (eta / (rho T)) grad_s T1,                            c_T = 3/4,

    grad_s the surface gradient. For a sphere with a thin slip layer the reciprocal theorem
    with the translating sphere's Stokes flow (Anderson 1989) gives V = -<u_s>, the surface
    average, for any surface distribution of slip; only the l = 1 part of T1 survives the
    average (<grad_s Y_lm> = 0 for l != 1). With T1 = a . n on the surface,
    grad_s T1 = (a - (a . n) n)/R, whose average is (2/3) a / R, so

        V = -(2/3) c_T eta a / (rho T R):

    the sphere moves towards its cold side (thermophoresis, hot to cold). On a specular wall
    c_T = 0. The far-field flow of the periodic box is not included (its correction is the
    drag ratio's order, ~15 % at the MD box of `phoresis_md`).

    `surface_temperature`: T1 on the surface as a callable T1(theta, phi) or its l = 1 vector a
    (`surface_dipole`); `mass_density` rho = m n; `temperature` T; `coefficient` overrides the
    boundary's c_T (`boundaries.BOUNDARIES`)."""
    R = positive("radius", radius)
    eta = positive("eta", eta)
    rho = positive("mass_density", mass_density)
    T = positive("temperature", temperature)
    wall = boundary_of(boundary)
    c = wall.creep_coefficient if coefficient is None else finite("coefficient", coefficient)
    a = surface_dipole(surface_temperature, name="surface_temperature")
    nu = eta / rho
    slip = c * nu * a / (T * R)        # u_s = slip - (slip . n) n
    velocity = -(2.0 / 3.0) * slip     # V = -<u_s>
    return CreepVelocity(velocity=velocity, temperature_dipole=a, slip_dipole=slip, coefficient=float(c),
                         boundary=wall.name,
                         kinematic_viscosity=nu)

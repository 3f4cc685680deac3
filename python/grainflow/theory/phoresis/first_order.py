"""First order in W: the velocity of a held sphere from heat-flux creep at its wall (issue 36).

Why first order at all. The paper's bulk flow is O(W^2): at first order the gas does not flow
(grad n1 x grad W = 0). But a wall that takes tangential momentum (bounce-back, diffuse) slides
the gas along itself wherever the gas next to it carries a tangential heat flux, and the sliding
(slip) moves the sphere at first order. This is Maxwell's thermal creep written in the variable
the wall actually sees: the heat-flux part of the velocity distribution.

Derivation. Within a mean free path of the wall the gas's distribution is, to first order in the
gradients, f = f_M(n, T, u) [1 + (m/(5 p T)) (m c^2/T - 5) c . q + (stress part)], the Grad form,
whose heat-flux part is fixed by q alone, whatever made q. Maxwell's half-range balance (Maxwell
1879; in Grad's variables Struchtrup, Macroscopic Transport Equations for Rarefied Gas Flows
(Springer 2005), Sect. 5.3) sets the tangential slip of the gas at a wall that re-emits diffusely
(or returns every grain as it came, bounce-back: the incoming half-range flux of tangential
momentum vanishes under the same condition)

    u_s = -(2 - chi)/chi sqrt(pi T/(2m)) sigma_tn / p  -  (1/5) q_t / p,                 (slip)

chi = 1. At the wall's scale R >> lambda the first term is O(lambda/R) smaller than the second
(sigma_tn ~ eta u/R), so u_s = -c_q q_t / p with c_q = 1/5. With Fourier's law, q = -kappa grad T,
and the Chapman-Enskog kappa = 15 eta/(4 m) this is thermal creep, u_s = (3/4) (eta/(rho T))
grad_t T (`creep.creep_velocity`). The driven granular gas's q is not Fourier's: q = -kappa grad T
- mu grad n (Eq. heatfull), and MD's gas, which W filters (a non-Maxwellian gas climbing a
potential), carries 1.5 - 3 times the Navier-Stokes q (issue 35). The creep follows q, not grad T.
A specular wall takes no tangential momentum: c_q = 0.

The heat flux at first order. With the hydrostatic balance p_n n1 + p_T T1 = -n0 W + const and
rho = n1 + n0 kappa0 W/(p_n kappa0 - p_T mu0) (Eq. rhodef)

    q1 = -kappa0 grad T1 - mu0 grad n1 = ((p_n kappa0 - p_T mu0)/p_T) grad rho,          (q1)

with d rho/dr = 0 on the sphere (no heat into an elastic wall), so q1 is tangential there.

The velocity. For a sphere with a thin slip layer the reciprocal theorem with the translating
sphere's Stokes flow (Anderson 1989) gives V = -<u_s>, the surface average, for any slip, and the
surface identity oint grad_s f dS = (2/R) oint f n dS turns the average of grad_s rho into the l = 1
moment of rho on the sphere:

    V = (c_q/p) <q_t> = (c_q/p) ((p_n kappa0 - p_T mu0)/p_T) (2/R) <rho n>_{r=R}.       (V1)

For a dense (Enskog) gas the distribution carries the kinetic part of q only: q is scaled by the
kinetic share of the Enskog conductivity, (1 + (3/5) 4 phi chi)/chi over the total factor
(Chapman & Cowling, Sect. 16.5), and p is the kinetic pressure n0 T0. In the periodic box MD
simulates rho is the box's (images and the wall correction, `periodic_box.box_rho`). The box's
Stokes images do not change (V1): the force that holds the sphere against its slip is the slip
weighted by the held array's wall traction, which is uniform on the sphere to the order the images'
l = 1 part dominates it, zeta_box <u_s>, and the free sphere's V is that over the same zeta_box.
(The O(W^2) theory's body force is weighted by the box's mobility field through the whole gas
instead, and does change.) The drag ratio is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...boundaries import boundary as boundary_of
from ...io import json_safe
from ...validation import boolean, choice, in_range, nonnegative
from .angular import sphere_quadrature
from .system import GASES, intruder_system

#: Maxwell's half-range slip coefficient of the heat flux, u_s = -c_q q_t / p (Eq. slip), per
#: engine surface rule: the walls that take tangential momentum, and the specular one that does not
HEAT_FLUX_SLIP = {"bounce_back": 0.2, "diffuse": 0.2, "specular": 0.0}


@dataclass
class FirstOrderVelocity:
    """V at first order in W (module docstring, Eq. V1): `velocity` (x, y, z) in `predict`'s units,
    the slip coefficient c_q, the surface-averaged tangential heat flux <q_t>, the pressure p it is
    divided by, the l = 1 moment <rho n> of the heat potential on the sphere, the kinetic share of q,
    the periodic box's drag ratio (1 unbounded), and the gas."""

    velocity: list
    velocity_unbounded: list
    slip_coefficient: float
    surface_heat_flux: list
    pressure: float
    rho_dipole: list
    kinetic_share: float
    drag_ratio: float
    heat_modulus_over_p_T: float
    boundary: str
    gas: str
    periodic: bool
    radius: float
    box: list
    density: float
    taper: list
    mechanism: str = "heat-flux creep (Maxwell slip of the heat-flux part of f)"

    def to_dict(self) -> dict[str, Any]:
        return json_safe(dict(self.__dict__))


def kinetic_heat_share(density: float, gas: str) -> float:
    """The kinetic share of the heat flux: 1 for the dilute transport, for gas "enskog" the
    Enskog conductivity's kinetic part (1 + (3/5) 4 phi chi)/chi over its total factor."""
    from ..kinetics import contact_value, enskog_factors, packing_fraction

    if GASES[gas]["transport"] != "enskog":
        return 1.0
    phi = packing_fraction(density, 1.0, 3)
    chi = float(contact_value(phi, 3))
    return (1.0 + 0.6 * 4.0 * phi * chi) / chi / enskog_factors(density, 3)["kappa"]


def first_order_velocity(W: Callable, *, radius: float, box, alpha: float, delta: float, density: float,
                         boundary: str, gas: str = "enskog", periodic: bool = True,
                         taper: tuple[float, float] | None = None, cell_size: float = 1.0,
                         angular: int = 24) -> FirstOrderVelocity:
    """The first-order (in W) velocity of a held sphere of radius R sourcing W(r, theta, phi) in
    the driven gas, by heat-flux creep at its wall (module docstring, Eqs. q1, V1), for the same
    system as `experiments.phoresis.predict` (the tapered W, the density over the free volume, the
    periodic box or, periodic=False, unbounded space). boundary: "no-slip" (MD's bounce-back),
    "slip" (specular: no first-order creep) or "diffuse". `angular`: the degree of the surface
    quadrature of <rho n>."""
    from ..kinetics import DeltaModel
    from .heat import heat_potential
    from .periodic_box import array_flow, box_rho

    wall = boundary_of(boundary)
    gas = choice("gas", gas, tuple(GASES))
    periodic = boolean("periodic", periodic)
    alpha = in_range("alpha", alpha, 0.0, 1.0, low_open=True, why=" (a restitution coefficient)")
    delta = nonnegative("delta", delta)
    R, lengths, n_particles, free, inner, outer, Wt = intruder_system(W, radius, box, density, cell_size, taper)
    n = n_particles / free
    model = DeltaModel(alpha, delta, n, dim=3, **GASES[gas])
    state = model.reference_state()
    c_q = HEAT_FLUX_SLIP[wall.engine_rule]
    share = kinetic_heat_share(n, gas)
    p = state.n0 * state.T0  # the kinetic pressure: the distribution's own
    H = state.heat_modulus / state.p_T
    heat = heat_potential(Wt, radius=R, xi=state.xi, gamma=state.gamma, r_max=outer)
    T, P, w = sphere_quadrature(int(angular))
    normal = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    weights = w.reshape(-1) / (4 * math.pi)
    centre = np.asarray(lengths, dtype=float) / 2
    points = centre + R * normal

    def rho_on_sphere(values):
        if heat.hat:  # the stored field is rho + gamma W (`heat.HeatPotential`)
            values = values - heat.gamma * np.asarray(Wt(np.full(len(T.reshape(-1)), R), T.reshape(-1),
                                                         P.reshape(-1)), dtype=float)
        return (weights[:, None] * values[:, None] * normal).sum(0)

    rho_n_unbounded = rho_on_sphere(heat.at(points, centre))
    q_unbounded = share * H * (2.0 / R) * rho_n_unbounded
    V_unbounded = c_q * q_unbounded / p
    rho_n, drag_ratio = rho_n_unbounded, 1.0
    if periodic:
        rho_n = rho_on_sphere(box_rho(heat, points, np.asarray(lengths, dtype=float), correction=True))
        drag_ratio = float(array_flow(lengths, R, boundary=wall.hydrodynamic, eta=model.eta0).drag_ratio)
    q_t = share * H * (2.0 / R) * rho_n
    V = c_q * q_t / p
    return FirstOrderVelocity(
        velocity=V.tolist(), velocity_unbounded=V_unbounded.tolist(), slip_coefficient=c_q,
        surface_heat_flux=q_t.tolist(), pressure=p, rho_dipole=rho_n.tolist(), kinetic_share=share,
        drag_ratio=drag_ratio, heat_modulus_over_p_T=H, boundary=wall.name, gas=gas, periodic=periodic, radius=R,
        box=list(lengths), density=n, taper=[inner, outer])


__all__ = ["FirstOrderVelocity", "HEAT_FLUX_SLIP", "first_order_velocity", "kinetic_heat_share"]

"""Self-phoresis of a spherical intruder that sources the potential W
(Supplemental Material, section "Self-phoresis").

The intruder (radius R, no-slip surface, unbounded 3D granular bath) feels
the reaction of the force it exerts on the grains; the bath's heat potential
rho solves (Eq. rhobvp)

    xi^2 lap rho - rho = gamma W,   d rho/dn = 0 on the sphere,   rho -> 0 at infinity,

and the flow it drives (Eq. flowlin) makes the intruder translate and rotate:

    V     = (1/(6 pi eta R))   int_{r>R} A(r) e_r x (grad W x grad rho) d^3r      # Eq. (Vspher)
    Omega = (1/(8 pi eta R^3)) int_{r>R} Phi(r)     (grad W x grad rho) d^3r      # Eq. (Omgeneral)

with A(r) = (3R/4)[1 - 2r/(3R) - (R/r)^2/3], Phi(r) = (3R^2/2)[(r/R)^2/3 + 2R/(3r) - 1].

The rotation prefactor. The paper's Eq. (MOmspher) prints 1/(2 pi eta R^3).
The Lorentz reciprocal theorem with the flow of a sphere rotating at Omega',
u' = Omega' x r R^3/r^3 and torque -8 pi eta R^3 Omega', gives
Omega = (1/(8 pi eta R^3)) int (R^3/r^3 - 1) r x f d^3r, and since
(R^3/r^3 - 1) Omega' x r = -curl(Phi Omega') with the paper's Phi, this is the
kernel Phi/(8 pi eta R^3): the paper's value is 4 times too large. grainflow
uses 1/(8 pi eta R^3); `tests/theory/test_phoresis.py` checks it against a direct
volume integral of the reciprocal-theorem form that shares no code with the
harmonic expansion. (The translation kernel, 1/(6 pi eta R), checks out.)

Spherical harmonics (Eq. expansionlm): complex, orthonormal, Condon-Shortley
phase (scipy.special.sph_harm_y), w_lm(r) = int W Y*_lm dOmega, theta from
+z. Eq. (Vspher3) V = sum h^par G^par with h^par of Eq. (hV) (the term with
dw/dr integrated by parts, so only W itself is needed) and G^par of Eq. (Gpar);
Eq. (Omspher3) Omega = sum h^tau G^tau, Eqs. (hOm), (Gtau) with the corrected
prefactor. rho_lm comes from the Green function of Eq. (rhobvp2) built from
exponentially scaled modified spherical Bessel functions (Eq. rholm), stable
for xi/R from 1e-3 to 1e3. G^par and G^tau are evaluated in closed form from
the ladder coefficients of the angular momentum and Gaunt integrals (Wigner 3j).


Modules: angular (Wigner 3j, Gaunt, G vectors, Multipoles), heat (the radial problem and the
heat potential rho), velocity (the kernels and V, Omega), examples (Janus, active particle,
speed scans), creep (first order: thermal creep), first_order (first order: heat-flux creep, the
first-order velocity of a held sphere), system (the held intruder's tapered W, geometry and gases,
shared with MD), periodic_box (the periodic box MD simulates).

"""

from __future__ import annotations

from ...boundaries import BOUNDARIES
from ...errors import QuadratureError, TruncationWarning
from .angular import (
    G_par,
    G_tau,
    Multipoles,
    allowed_par,
    allowed_tau,
    gaunt,
    lm_index,
    sphere_quadrature,
    wigner_3j,
)
from .creep import (
    CreepVelocity,
    creep_velocity,
    surface_dipole,
)
from .examples import (
    KNOWN_LAWS,
    SCAN_EXAMPLES,
    active_particle_velocity,
    janus_multipoles,
    janus_velocity,
    speed_scan,
)
from .first_order import (
    HEAT_FLUX_SLIP,
    FirstOrderVelocity,
    first_order_velocity,
    kinetic_heat_share,
)
from .heat import (
    QUADRATURE_TOL,
    XI_OVER_R_MIN,
    HeatPotential,
    RadialGrid,
    heat_potential,
    solve_rho,
)
from .velocity import (
    LMAX_LIMIT,
    PhoreticResult,
    kernel_A,
    kernel_A_slip,
    kernel_Phi_prime,
    velocities,
)

__all__ = ["BOUNDARIES", "CreepVelocity", "FirstOrderVelocity", "HEAT_FLUX_SLIP", "first_order_velocity",
           "kinetic_heat_share", "G_par", "G_tau", "HeatPotential", "KNOWN_LAWS", "LMAX_LIMIT",
           "Multipoles", "PhoreticResult", "QUADRATURE_TOL", "QuadratureError", "RadialGrid", "SCAN_EXAMPLES",
           "TruncationWarning", "XI_OVER_R_MIN", "active_particle_velocity",
           "allowed_par", "allowed_tau", "creep_velocity", "gaunt", "heat_potential", "janus_multipoles",
           "janus_velocity", "kernel_A", "kernel_A_slip", "kernel_Phi_prime", "lm_index",
           "solve_rho", "speed_scan", "sphere_quadrature", "surface_dipole", "velocities", "wigner_3j"]

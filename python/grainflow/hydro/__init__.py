"""Nonlinear granular hydrodynamics to steady state on a 2D periodic box
(Supplemental Material, Eqs. contfull - Gfull), beyond the O(W^2) perturbation theory.

    ds = steady_state(W, (Lx, Ly), DeltaModel(0.85, 0.1643, 0.028), n0=0.028, shape=(128, 32))

Fields: density n, momentum density j = m n u (conservative, so that total momentum
changes only by the external force, exactly), temperature T. D = 2.

    dn/dt = -div j                                                      Eq. (contfull)
    dj/dt = -div(j u + p I - Sigma) - n grad W                           Eq. (velfull)
    (D/2) n (dT/dt + u.grad T) = -(D/2) n G - p div u + Sigma : grad u - div q   Eq. (tempfull)
    Sigma = eta (grad u + grad u^T - (2/D) I div u),  q = -kappa grad T - mu grad n

Discretisation: Fourier pseudo-spectral; every nonlinear term is evaluated on the
3/2-padded grid and truncated (3/2 rule). Time stepping: IMEX Euler (the one-stage
IMEX Runge-Kutta pair): the stiff diffusion div(eta grad u) and div(kappa grad T),
with their coefficients frozen at the start of the step, implicitly (preconditioned
conjugate gradients: the operators are symmetric positive definite); everything else
explicitly, with a CFL-limited step. The implicit and explicit copies of the diffusion
cancel at a fixed point, so the converged state solves the steady equations exactly
(the step size only sets how fast it gets there). The march stops when the largest
rate of change of any field, in units n0, sqrt(T0/m), T0 per unit time, is below tol.

Transport model: `DeltaModel` (first-Sonine coefficients evaluated at the local n, T,
`DeltaTransport`), or any object with vectorised callables p, G, eta, kappa, mu of
(n, T) and a `mass` (e.g. `kinetics.CallableGasModel`).

Modules: `transport` (p, G, eta, kappa, mu at the local state), `spectral` (FFT derivatives
and the 3/2-padded grid), `conservative` (the conservative form and its IMEX step),
`newton` (the log form and pseudo-transient Newton-GMRES), `march` (the IMEX march to
steady state), `continuation` (in the potential's amplitude, and along a W0 scan),
`record` (what a solve has done: time, history, checkpoints, budget, the output Dataset),
`steady` (`steady_state`: checks the arguments, builds the start, dispatches).
"""

from __future__ import annotations

from .conservative import ConservativeForm, State, initial_state
from .errors import SolverError
from .scan import scan_w0
from .spectral import Spectral
from .steady import steady_state
from .transport import CallableTransport, D, DeltaTransport, transport_model

__all__ = ["CallableTransport", "ConservativeForm", "D", "DeltaTransport", "SolverError", "Spectral", "State",
           "initial_state", "scan_w0", "steady_state", "transport_model"]

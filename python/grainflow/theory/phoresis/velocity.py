"""The phoretic velocities V and Omega of an intruder (Eqs. Vspher3, Omspher3): the
reciprocal-theorem kernels A, Phi (no-slip and slip), the radial integrals h^par, h^tau
(Eqs. hV, hOm) assembled with the angular vectors, converged in lmax and quadrature.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...boundaries import BOUNDARIES
from ...errors import GrainflowInputError, GrainflowWarning, QuadratureError
from ...validation import boolean, finite, integer, positive
from .angular import G_par, G_tau, allowed_par, allowed_tau
from .heat import QUADRATURE_TOL, XI_OVER_R_MIN, RadialGrid, _as_multipoles, _kinks_of, _radial_extent, solve_rho

# --- kernels of the reciprocal theorem --------------------------------------------

def kernel_A(r, R):
    """A(r) of the translation kernel, Eq. (MVspher)."""
    r = np.asarray(r, dtype=float)
    return 0.75 * R * (1.0 - 2.0 * r / (3.0 * R) - (R / r) ** 2 / 3.0)


def kernel_A_slip(r, R):
    """A(r) of the translation kernel of a perfect-slip sphere: A = (R - r)/2.

    Derivation (the no-slip A follows the same way). For a sphere translating at U the
    flow is u = M(x) U; with a(r) = -A(r)/r the field curl(a(r) x x U) equals
    -(2a + r a') U + r a' e_r (e_r.U), so u - U = curl(...) asks r a' = c2 and
    -(2a + r a') = c1 - 1 for u = (c1 I + c2 e_r e_r) U. The perfect-slip sphere (a
    bubble) drives a pure Stokeslet, c1 = c2 = R/(2r), with drag 4 pi eta R: a = 1/2 - R/(2r),
    A = (R - r)/2, which vanishes at r = R as the no-slip A does. (No slip: c1 = 3R/(4r) +
    R^3/(4r^3), c2 = 3R/(4r) - 3R^3/(4r^3) give the paper's A.)"""
    r = np.asarray(r, dtype=float)
    return 0.5 * (R - r)


#: boundary condition -> (drag factor zeta/(eta R), r A(r), d(r A)/dr) of the translation kernel
_TRANSLATION_KERNELS: dict[str, tuple[Callable, Callable]] = {  # keyed by boundaries.BOUNDARIES
    "no-slip": (lambda r, R: r * kernel_A(r, R),
                lambda r, R: 0.75 * R * (1.0 - 4.0 * r / (3.0 * R) + (R / r) ** 2 / 3.0)),
    "slip": (lambda r, R: r * kernel_A_slip(r, R), lambda r, R: 0.5 * R - r),
}


def kernel_Phi_prime(r, R):
    """dPhi/dr of the rotation kernel, Eq. (MOmspher): Phi' = r - R^3/r^2."""
    r = np.asarray(r, dtype=float)
    return r - R**3 / r**2


# --- the phoretic velocities ----------------------------------------------------------

@dataclass
class PhoreticResult:
    """Translational velocity V and angular velocity Omega (real 3-vectors) with the
    contributing pairs (l, m; l', m') -> (h, G) and error estimates."""

    V: np.ndarray
    Omega: np.ndarray
    pairs_V: dict = field(repr=False)
    pairs_Omega: dict = field(repr=False)
    truncation: float
    imaginary_residual: float
    lmax: int
    r_max: float
    quadrature_error: float | None = None

    @property
    def speed(self) -> float:
        return float(np.linalg.norm(self.V))

    def as_dict(self) -> dict:
        omega_known = bool(np.all(np.isfinite(self.Omega)))
        return {"V": self.V.tolist(), "Omega": self.Omega.tolist() if omega_known else None, "speed": self.speed,
                "angular_speed": float(np.linalg.norm(self.Omega)) if omega_known else None, "lmax": self.lmax,
                "truncation": self.truncation, "imaginary_residual": self.imaginary_residual,
                "quadrature_error": self.quadrature_error, "r_max": self.r_max}


LMAX_LIMIT = 40


def velocities(W, *, radius: float, xi: float, gamma: float, eta: float, lmax: int | None = None,
               tol: float = 1e-8, r_max: float | None = None, estimate_error: bool = True,
               boundary: str = "no-slip", breakpoints=None,
               quadrature_tol: float | None = QUADRATURE_TOL) -> PhoreticResult:
    """Phoretic translation V and rotation Omega of a spherical intruder.

    Eqs. (rholm), (Vspher3), (hV), (Gpar), (Omspher3), (hOm), (Gtau); rotation with
    the corrected prefactor 1/(8 pi eta R^3) (see the module docstring).

    boundary: "no-slip" (the paper's sphere; drag 6 pi eta R) or "slip" (a perfect-slip
    sphere: the same reciprocal theorem with its Stokeslet flow, drag 4 pi eta R and
    kernel `kernel_A_slip`). A perfect-slip sphere has no rotational resistance (rotating
    it moves no fluid, so no fluid torque acts on it either): Omega is then undetermined
    by hydrodynamics and returned as NaN.

    W: callable W(r, theta, phi) (analysed on radial shells, lmax from the decay of the
    coefficients unless given), a mapping {(l, m): w_lm(r)} or `Multipoles`.
    `breakpoints`: radii where W (or a derivative) has a kink; they become panel edges
    of the radial grid (`RadialGrid`), as does a `breakpoints` attribute of W itself.

    `estimate_error` (default on) repeats the radial quadrature on a grid refined by 2 and
    reports the relative change as `quadrature_error`; above `quadrature_tol` (default
    1e-3; None to only report it) a `QuadratureError` is raised, naming the error and what
    to do about it. The change is relative to the largest of |V|, |Omega| and 1e-8 of the
    largest single pair's contribution (a velocity that vanishes by symmetry is not
    "unresolved" because its rounding noise differs between the grids)."""
    R = positive("radius", radius)
    if not isinstance(boundary, str) or boundary not in _TRANSLATION_KERNELS:
        raise GrainflowInputError(f"boundary must be one of {', '.join(BOUNDARIES)}, got {boundary!r}")
    xi, eta = positive("xi", xi), positive("eta", eta)
    gamma = finite("gamma", gamma)
    tol = positive("tol", tol)
    estimate_error = boolean("estimate_error", estimate_error)
    if lmax is not None:
        # the Gaunt pair sums cost ~ lmax^4.3: 45 s at lmax = 32 here, hours beyond ~64
        lmax = integer("lmax", lmax, minimum=1, maximum=LMAX_LIMIT,
                       why=f" (the pair sums grow as lmax^4: ~{45 * (max(int(lmax), 1) / 32) ** 4.3:.3g} s "
                           "at this lmax)" if isinstance(lmax, int) and not isinstance(lmax, bool) else "")
    if quadrature_tol is not None:
        quadrature_tol = positive("quadrature_tol", quadrature_tol)
    if r_max is not None:  # before W's analysis, which takes a while
        r_max = positive("r_max", r_max)
    if xi / R < XI_OVER_R_MIN:
        raise GrainflowInputError(
            f"xi/R = {xi / R:.3g} is below {XI_OVER_R_MIN:g}: the radial quadrature does not resolve the "
            f"boundary layer of width xi there (relative error 2e-3 at xi/R = 1e-5, 0.2 at 1e-6). For xi << R "
            f"the velocity follows V ~ xi^3 (Janus: |V| R^2 eta / (gamma W0^2) -> 0.0902 (xi/R)^3): compute "
            f"at xi/R = 1e-4 and scale")
    kinks = _kinks_of(W, breakpoints)
    mp = _as_multipoles(W, R, lmax, tol)
    rmax = _radial_extent(mp, R, tol) if r_max is None else r_max
    grid = RadialGrid(R, rmax, xi, breakpoints=kinks)
    rho, drho, w = solve_rho(mp, radius=R, xi=xi, gamma=gamma, grid=grid)
    result = _assemble(mp.lm, w, rho, drho, grid, R, eta, mp.truncation, rmax, boundary)
    if estimate_error:
        fine = RadialGrid(R, rmax, xi, refine=0.5, breakpoints=kinks)
        rho2, drho2, w2 = solve_rho(mp, radius=R, xi=xi, gamma=gamma, grid=fine, sub_order=12)
        other = _assemble(mp.lm, w2, rho2, drho2, fine, R, eta, mp.truncation, rmax, boundary)
        result.quadrature_error = _relative_change(result, other)
        if quadrature_tol is not None and result.quadrature_error > quadrature_tol:
            raise QuadratureError(
                f"the radial quadrature changes V, Omega by {result.quadrature_error:.2g} (relative) when its "
                f"grid is refined by 2, above quadrature_tol = {quadrature_tol:g}: W has a kink or a scale the "
                f"grid misses; pass its radii as breakpoints=[...] (kinks found so far: {list(kinks)})",
                result.quadrature_error)
    return result


def _relative_change(a: PhoreticResult, b: PhoreticResult) -> float:
    """max |a - b| over V and Omega, relative to b's size (see `velocities`)."""
    both = np.concatenate([a.V - b.V, np.nan_to_num(a.Omega - b.Omega)])
    pair_sizes = [abs(h) * float(np.abs(G).max()) for h, G in list(b.pairs_V.values()) + list(b.pairs_Omega.values())]
    scale = max(float(np.abs(b.V).max()), float(np.abs(np.nan_to_num(b.Omega)).max()),
                1e-8 * max(pair_sizes, default=0.0), 1e-300)
    if not pair_sizes:  # no pair is allowed: V = Omega = 0 exactly on both grids
        return 0.0
    return float(np.abs(both).max() / scale)


def _assemble(lm, w, rho, drho, grid, R, eta, truncation, rmax, boundary="no-slip") -> PhoreticResult:
    """V = sum h^par G^par (Eqs. Vspher3, hV) and Omega = sum h^tau G^tau (Eqs. Omspher3, hOm);
    for a slip sphere the translation kernel and drag of `kernel_A_slip` and no Omega."""
    r, wr = grid.nodes, grid.weights
    drag = BOUNDARIES[boundary].drag_over_eta_r
    rA_of, drA_of = _TRANSLATION_KERNELS[boundary]
    rA, drA = rA_of(r, R), drA_of(r, R)  # r A(r) and d(r A)/dr
    rPhi = r * kernel_Phi_prime(r, R)
    index = {key: i for i, key in enumerate(lm)}
    V = np.zeros(3, dtype=complex)
    Om = np.zeros(3, dtype=complex)
    pairs_V, pairs_O = {}, {}
    for (l, m), i in index.items():
        for (lp, mp_), j in index.items():
            if allowed_par(l, m, lp, mp_):
                # Eq. (hV), the dw/dr term integrated by parts (r A vanishes at R)
                integrand = rA * drho[i] * w[j] + w[i] * (drA * rho[j] + rA * drho[j])
                h = -(lp + 1) / (drag * eta * R) * np.sum(wr * integrand)
                G = G_par(l, m, lp, mp_)
                V += h * G
                pairs_V[(l, m, lp, mp_)] = (complex(h), G)
            if allowed_tau(l, m, lp, mp_):
                h = (lp + 1) / (8 * np.pi * eta * R**3) * np.sum(wr * rPhi * w[i] * rho[j])  # Eq. (hOm), corrected
                G = G_tau(l, m, lp, mp_)
                Om += h * G
                pairs_O[(l, m, lp, mp_)] = (complex(h), G)
    scale = max(np.abs(V).max(), np.abs(Om).max(), 1e-300)
    imag = float(max(np.abs(V.imag).max(), np.abs(Om.imag).max()) / scale)
    if boundary == "slip":  # no rotational resistance: Omega is not set by the flow
        Om = np.full(3, np.nan, dtype=complex)
        pairs_O = {}
    if imag > 1e-6:
        warnings.warn(f"the velocities have a relative imaginary part {imag:.1e}: is W real "
                      "(w_l,-m = (-1)^m conj(w_lm))?", GrainflowWarning, stacklevel=3)
    return PhoreticResult(V.real, Om.real, pairs_V, pairs_O, truncation, imag, max(l for l, _ in lm), rmax)



"""The fastest intruder and the fastest active particle: the W(r, theta, phi) of unit l2 norm
over the fluid (and the surface activity of unit norm, Fig. E's model) that maximise V_z,
by the quadratic form of the forward solver (`theory.phoresis.velocities`) in a basis.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import GrainflowInputError
from ...validation import choice, integer, positive
from .convection import CHECK_TOLERANCE

# --- the intruder: which W(r, theta, phi) swims fastest -----------------------------------
#
# The phoretic velocity (Eqs. Vspher3, hV) is bilinear in W through rho[W] (Eq. rholm), so
# V_z is a quadratic form in the coefficients of W = sum_{l,m,k} c_lmk f_k(r) Y^real_lm with the
# radial basis f_k(r) = exp(-(r - R)/(s_k R)) (decaying exponentials; the Janus profile
# e^{-r/R} is s = 1) and the real harmonics Y_l0, sqrt(2) Re Y_lm (m > 0). The space of l <= lmax
# is closed under rotations, so the largest |V| over it is the largest V_z. V_z couples (l, m)
# only with (l +- 1, m) (Eq. Gpar), so its form is block-diagonal in m: one block per m =
# 0 .. lmax - 1 (the sin-type harmonics give the same blocks, rotated about z). Each block is
# built by polarisation of the forward solver (`phoresis.velocities` on one fixed radial
# grid, so that the quadrature, and hence the bilinearity, is the same for every W):
# Q_ii = V_z(f_i), Q_ij = [V_z(f_i + f_j) - V_z(f_i) - V_z(f_j)]/2. The norm is the l2 norm
# over the fluid, int_{r>R} W^2 d^3r = c^T N c, with the Gram matrix N of the radial basis
# (closed form). The largest |V_z| over W of unit norm is the largest |eigenvalue| of
# Q c = lambda N c over the blocks.

#: the default radial scales s_k of the intruder's basis (units of R)
RADIAL_SCALES = (0.5, 1.0, 2.0)
INTRUDER_LMAX_LIMIT = 6


@dataclass
class OptimalIntruder:
    """The W of unit l2 norm (over r > R) with the fastest intruder."""

    radius: float
    xi: float
    lmax: int
    radial_scales: tuple[float, ...]
    boundary: str
    m: int                                        # the azimuthal order of the optimum
    coefficients: np.ndarray = field(repr=False)   # (lmax + 1, scales): c_lk of Y^real_lm (0 for l < m)
    V: np.ndarray = field(repr=False)
    Omega: np.ndarray = field(repr=False)
    speed: float
    speed_janus: float                            # the Janus W e^{-r/R}(1 + cos theta) of the same norm
    gain: float
    speed_by_m: list = field(default_factory=list)  # the best speed within each m block
    eigenvalues: np.ndarray | None = field(default=None, repr=False)
    check_relative_error: float = float("nan")
    quadrature_error: float | None = None
    seconds: float = 0.0
    theta: np.ndarray | None = field(default=None, repr=False)
    surface_W: np.ndarray | None = field(default=None, repr=False)  # W(R, theta, phi = 0) of the optimum

    def surface(self, theta, phi):
        """W(R, theta, phi) of the optimum."""
        from scipy.special import sph_harm_y
        total = 0.0
        for l in range(self.m, self.lmax + 1):
            Y = sph_harm_y(l, self.m, theta, phi)
            part = Y.real if self.m == 0 else math.sqrt(2) * Y.real
            total = total + self.coefficients[l].sum() * part
        return np.asarray(total)

    def to_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "xi": self.xi, "xi_over_R": self.xi / self.radius, "lmax": self.lmax,
                "radial_scales": list(self.radial_scales), "boundary": self.boundary, "m": self.m,
                "coefficients": self.coefficients.tolist(), "V": self.V.tolist(),
                "Omega": [float(v) if math.isfinite(v) else None for v in self.Omega],
                "speed": self.speed, "speed_janus": self.speed_janus, "gain": self.gain,
                "speed_by_m": self.speed_by_m,
                "check_relative_error": self.check_relative_error, "quadrature_error": self.quadrature_error,
                "seconds": self.seconds, "norm": "l2 over r > R",
                "basis": "exp(-(r - R)/(s_k R)) Y^real_lm(theta, phi), l <= lmax, one m block"}


def _radial_gram(scales: np.ndarray, R: float) -> np.ndarray:
    """int_R^inf f_k f_k' r^2 dr for f_k = exp(-(r - R)/(s_k R)): 2/a^3 + 2R/a^2 + R^2/a, a = (1/s_k + 1/s_k')/R."""
    a = (1.0 / scales[:, None] + 1.0 / scales[None, :]) / R
    return 2 / a**3 + 2 * R / a**2 + R**2 / a


def optimal_intruder(*, radius: float = 1.0, xi: float, lmax: int = 2, radial_basis=RADIAL_SCALES,
                     boundary: str = "no-slip", norm: str = "l2", gamma: float = 1.0, eta: float = 1.0,
                     ) -> OptimalIntruder:
    """The W (radial basis `radial_basis`: the decay lengths s_k, units of R, of the exponentials
    exp(-(r - R)/(s_k R)), x real harmonics l <= `lmax`, block comment above)
    of unit l2 norm over the fluid that makes the intruder swim fastest, its speed, and its
    gain over the Janus W of the same norm. Eqs. (rholm), (Vspher3), (hV)."""
    import scipy.linalg

    from ..phoresis import BOUNDARIES, Multipoles, velocities

    t0 = time.perf_counter()
    R = positive("radius", radius)
    xi = positive("xi", xi)
    lmax = integer("lmax", lmax, minimum=1, maximum=INTRUDER_LMAX_LIMIT,
                   why=f" (V couples l with l +- 1: lmax >= 1; at most {INTRUDER_LMAX_LIMIT} here)")
    boundary = choice("boundary", boundary, BOUNDARIES)
    if norm != "l2":
        raise GrainflowInputError(f"norm: only 'l2' (over r > R) is implemented for the intruder, got {norm!r}")
    if isinstance(radial_basis, str) or not hasattr(radial_basis, "__len__") or len(radial_basis) == 0:
        raise GrainflowInputError(f"radial_basis must be a non-empty list of decay lengths (units of R) of the "
                                  f"exponentials exp(-(r - R)/(s R)), got {radial_basis!r}")
    scales = np.asarray([positive(f"radial_basis[{k}]", s) for k, s in enumerate(radial_basis)])
    if scales.max() > 20 or len(set(scales.tolist())) != len(scales):
        raise GrainflowInputError(f"radial_basis must be distinct decay lengths in (0, 20] R (a W that does not "
                                  f"decay within the radial grid is not represented), got {list(radial_basis)}")
    K = len(scales)
    r_max = R * (1.0 + 40.0 * float(scales.max()))  # one radial grid for every W: exact bilinearity
    gram = _radial_gram(scales, R)

    def field_of(c: np.ndarray, m: int) -> Multipoles:
        """W = sum_l (sum_k c_lk f_k) Y^real_lm, c over l = m .. lmax."""
        mapping: dict[tuple[int, int], Any] = {}
        for i, l in enumerate(range(m, lmax + 1)):
            row = c[i * K:(i + 1) * K]

            def radial(r, row=row):
                return sum(ck * np.exp(-(r - R) / (s * R)) for ck, s in zip(row, scales, strict=True))
            if m == 0:
                mapping[(l, 0)] = radial
            else:  # sqrt(2) Re Y_lm = (Y_lm + (-1)^m Y_l,-m) / sqrt(2)
                sign = (-1) ** m

                def plus(r, f=radial):
                    return f(r) / math.sqrt(2)

                def minus(r, f=radial, sign=sign):
                    return sign * f(r) / math.sqrt(2)
                mapping[(l, m)], mapping[(l, -m)] = plus, minus
        return Multipoles.from_mapping(mapping)

    def vz(c: np.ndarray, m: int, estimate: bool = False):
        return velocities(field_of(c, m), radius=R, xi=xi, gamma=gamma, eta=eta, boundary=boundary, r_max=r_max,
                          estimate_error=estimate, quadrature_tol=None)

    best = None
    speed_by_m = []
    for m in range(lmax):  # a block needs l = m and m + 1
        ls = [l for l in range(m, lmax + 1) for _ in range(K)]
        n = len(ls)
        e = np.eye(n)
        single = np.array([vz(e[i], m).V[2] for i in range(n)])
        Q = np.diag(single)
        for i in range(n):
            for j in range(i + 1, n):
                if abs(ls[i] - ls[j]) == 1:  # V_z couples l with l +- 1 only (Eq. Gpar)
                    Q[i, j] = Q[j, i] = 0.5 * (vz(e[i] + e[j], m).V[2] - single[i] - single[j])
        N = np.kron(np.eye(lmax + 1 - m), gram)
        lam, vecs = scipy.linalg.eigh(Q, N)
        k = int(np.argmax(np.abs(lam)))
        speed_by_m.append({"m": m, "speed": float(abs(lam[k]))})
        if best is None or abs(lam[k]) > abs(best[1][best[2]]):
            best = (m, lam, k, vecs[:, k] / math.sqrt(float(vecs[:, k] @ N @ vecs[:, k])))
    assert best is not None
    m, lam, k, c = best
    forward = vz(c, m, estimate=True)
    check = abs(forward.V[2] - lam[k]) / max(abs(lam).max(), 1e-300)
    if check > CHECK_TOLERANCE:
        raise GrainflowInputError(f"internal check failed: the quadratic form and the forward solver differ by "
                                  f"{check:.2e} (relative)")
    # the Janus W = e^{-r/R}(1 + cos theta) = e^{-1} f_{s=1}(r) [sqrt(4 pi) Y00 + sqrt(4 pi / 3) Y10]
    janus = Multipoles.from_mapping({(0, 0): lambda r: math.sqrt(4 * math.pi) * np.exp(-r / R),
                                     (1, 0): lambda r: math.sqrt(4 * math.pi / 3) * np.exp(-r / R)})
    v_janus = velocities(janus, radius=R, xi=xi, gamma=gamma, eta=eta, boundary=boundary, r_max=r_max,
                         estimate_error=False, quadrature_tol=None).V[2]
    norm_janus2 = math.exp(-2) * (4 * math.pi + 4 * math.pi / 3) * float(_radial_gram(np.array([1.0]), R)[0, 0])
    speed_janus = abs(v_janus) / norm_janus2
    coefficients = np.zeros((lmax + 1, K))
    coefficients[m:] = c.reshape(lmax + 1 - m, K)
    speed = float(np.linalg.norm(forward.V))
    result = OptimalIntruder(R, xi, lmax, tuple(float(v) for v in scales), boundary, m, coefficients, forward.V,
                             forward.Omega, speed, float(speed_janus), speed / float(speed_janus), speed_by_m, lam,
                             float(check), forward.quadrature_error, time.perf_counter() - t0)
    result.theta = np.linspace(0, np.pi, 181)
    result.surface_W = result.surface(result.theta, 0.0)
    return result


@dataclass
class OptimalActivity:
    """The axisymmetric surface activity A(theta) = sum_l a_l Y_l0 of unit surface l2 norm
    (sum_l a_l^2 = int A^2 dOmega = 1) with the fastest active particle (Fig. E's model)."""

    radius: float
    xi: float
    lmax: int
    coefficients: np.ndarray = field(repr=False)   # a_l, l = 0 .. lmax
    V: np.ndarray = field(repr=False)
    speed: float
    speed_fig_e: float     # Fig. E's A0 (1 + cos theta) of the same norm
    gain: float
    check_relative_error: float
    seconds: float

    def surface(self, theta, phi=0.0):
        from scipy.special import sph_harm_y
        return np.asarray(sum(a * sph_harm_y(l, 0, theta, phi).real for l, a in enumerate(self.coefficients)))

    def to_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "xi": self.xi, "xi_over_R": self.xi / self.radius, "lmax": self.lmax,
                "coefficients": self.coefficients.tolist(), "V": self.V.tolist(), "speed": self.speed,
                "speed_fig_e": self.speed_fig_e, "gain": self.gain,
                "check_relative_error": self.check_relative_error, "seconds": self.seconds,
                "norm": "surface l2: sum_l a_l^2 = int A^2 dOmega = 1"}


def optimal_active_particle(*, xi: float, lmax: int = 3, radius: float = 1.0, Gamma: float = 1.0, c0: float = 1.0,
                            kT: float = 1.0, eta: float = 1.0) -> OptimalActivity:
    """The axisymmetric surface activity of unit l2 norm with the fastest active particle
    (`phoresis.active_particle_velocity`, Eqs. partA, hVact, mulm, mubvp, cbvp). V_z is a
    quadratic form in the a_l (bilinear through delta mu and delta c), built by polarisation
    of the forward solver; the optimum is its eigenvector of largest |eigenvalue| (the norm
    is the identity here). Compared with Fig. E's A0 (1 + cos theta) of the same norm."""
    from ..phoresis import active_particle_velocity

    t0 = time.perf_counter()
    xi = positive("xi", xi)
    radius = positive("radius", radius)
    lmax = integer("lmax", lmax, minimum=1, maximum=INTRUDER_LMAX_LIMIT,
                   why=f" (V couples l with l +- 1: lmax >= 1; at most {INTRUDER_LMAX_LIMIT} here)")
    kw = dict(radius=radius, Gamma=Gamma, c0=c0, kT=kT, eta=eta)

    def vz(a):
        return active_particle_velocity(xi, activity={l: float(v) for l, v in enumerate(a)}, **kw)

    n = lmax + 1
    e = np.eye(n)
    single = np.array([vz(e[i]).V[2] for i in range(n)])
    Q = np.diag(single)
    for i in range(n - 1):  # only l, l + 1 couple
        Q[i, i + 1] = Q[i + 1, i] = 0.5 * (vz(e[i] + e[i + 1]).V[2] - single[i] - single[i + 1])
    lam, vecs = np.linalg.eigh(Q)
    k = int(np.argmax(np.abs(lam)))
    a = vecs[:, k]
    forward = vz(a)
    check = abs(forward.V[2] - lam[k]) / max(float(np.abs(lam).max()), 1e-300)
    if check > CHECK_TOLERANCE:
        raise GrainflowInputError(f"internal check failed: the quadratic form and the forward solver differ by "
                                  f"{check:.2e} (relative)")
    ref = active_particle_velocity(xi, **kw)  # A0 = 1, p = 1: a00 = sqrt(4 pi), a10 = sqrt(4 pi / 3)
    speed_ref = float(np.linalg.norm(ref.V)) / (4 * math.pi + 4 * math.pi / 3)
    speed = float(np.linalg.norm(forward.V))
    return OptimalActivity(radius, xi, lmax, a, forward.V, speed, speed_ref, speed / speed_ref, float(check),
                           time.perf_counter() - t0)

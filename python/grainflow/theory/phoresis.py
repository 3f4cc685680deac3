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
uses 1/(8 pi eta R^3); `tests/test_phoresis.py` checks it against a direct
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
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.special import ive, kve, sph_harm_y

from ..errors import GrainflowError, GrainflowInputError, GrainflowWarning
from ..validation import boolean, finite, integer, positive


class QuadratureError(GrainflowError):
    """The radial quadrature does not resolve W to the requested tolerance (`.error`)."""

    def __init__(self, message: str, error: float):
        super().__init__(message)
        self.error = error


class TruncationWarning(GrainflowWarning):
    """The spherical-harmonic truncation misses more than the requested tolerance."""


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
_TRANSLATION_KERNELS: dict[str, tuple[float, Callable, Callable]] = {
    "no-slip": (6 * math.pi, lambda r, R: r * kernel_A(r, R),
                lambda r, R: 0.75 * R * (1.0 - 4.0 * r / (3.0 * R) + (R / r) ** 2 / 3.0)),
    "slip": (4 * math.pi, lambda r, R: r * kernel_A_slip(r, R), lambda r, R: 0.5 * R - r),
}
BOUNDARIES = tuple(_TRANSLATION_KERNELS)


def kernel_Phi_prime(r, R):
    """dPhi/dr of the rotation kernel, Eq. (MOmspher): Phi' = r - R^3/r^2."""
    r = np.asarray(r, dtype=float)
    return r - R**3 / r**2


# --- angular algebra: Wigner 3j, Gaunt, ladder operators ----------------------------

def lm_index(lmax: int) -> list[tuple[int, int]]:
    return [(l, m) for l in range(lmax + 1) for m in range(-l, l + 1)]


@lru_cache(maxsize=None)
def wigner_3j(j1: int, j2: int, j3: int, m1: int, m2: int, m3: int) -> float:
    """Wigner 3j symbol (integer arguments) by Racah's formula."""
    if m1 + m2 + m3 != 0 or not abs(j1 - j2) <= j3 <= j1 + j2:
        return 0.0
    if abs(m1) > j1 or abs(m2) > j2 or abs(m3) > j3:
        return 0.0
    f = math.factorial
    tri = f(j1 + j2 - j3) * f(j1 - j2 + j3) * f(-j1 + j2 + j3) / f(j1 + j2 + j3 + 1)
    pref = math.sqrt(tri * f(j1 + m1) * f(j1 - m1) * f(j2 + m2) * f(j2 - m2) * f(j3 + m3) * f(j3 - m3))
    total = 0.0
    for k in range(max(0, j2 - j3 - m1, j1 - j3 + m2), min(j1 + j2 - j3, j1 - m1, j2 + m2) + 1):
        total += (-1) ** k / (f(k) * f(j1 + j2 - j3 - k) * f(j1 - m1 - k) * f(j2 + m2 - k)
                              * f(j3 - j2 + m1 + k) * f(j3 - j1 - m2 + k))
    return (-1) ** (j1 - j2 - m3) * pref * total


@lru_cache(maxsize=None)
def gaunt(l1: int, m1: int, l2: int, m2: int, l3: int, m3: int) -> float:
    """int Y_l1m1 Y_l2m2 Y_l3m3 dOmega (no conjugates)."""
    return (math.sqrt((2 * l1 + 1) * (2 * l2 + 1) * (2 * l3 + 1) / (4 * math.pi))
            * wigner_3j(l1, l2, l3, 0, 0, 0) * wigner_3j(l1, l2, l3, m1, m2, m3))


def _ladder(l: int, m: int) -> list[tuple[np.ndarray, int]]:
    """L Y_lm = sum_k c_k Y_{l, m_k}: list of (complex 3-vector c_k, m_k)."""
    out = [(np.array([0, 0, m], dtype=complex), m)]
    up = math.sqrt(l * (l + 1) - m * (m + 1))
    down = math.sqrt(l * (l + 1) - m * (m - 1))
    if up:   # L+ Y_lm = up Y_{l,m+1}; L_x = (L+ + L-)/2, L_y = (L+ - L-)/(2i)
        out.append((np.array([up / 2, up / 2j, 0]), m + 1))
    if down:
        out.append((np.array([down / 2, -down / 2j, 0]), m - 1))
    return out


# e_r = sum_mu E[mu] Y_1mu, Cartesian components (x, y, z)
_ER = {-1: math.sqrt(2 * math.pi / 3) * np.array([1, 1j, 0]),
       0: math.sqrt(4 * math.pi / 3) * np.array([0, 0, 1], dtype=complex),
       1: math.sqrt(2 * math.pi / 3) * np.array([-1, 1j, 0])}


def _int_YY(l1, m1, l2, m2) -> float:
    """int Y_l1m1 Y_l2m2 dOmega = (-1)^m1 delta_l1l2 delta_m1,-m2."""
    return float((-1) ** m1) if (l1 == l2 and m1 == -m2) else 0.0


@lru_cache(maxsize=None)
def G_par(l: int, m: int, lp: int, mp: int) -> np.ndarray:
    """G^par_{lm;l'm'} = -1/(l'+1) int Y_lm grad_par Y_l'm' dOmega, Eq. (Gpar), closed form.

    grad_par Y = -e_r x (i L Y): ladder coefficients of L and Gaunt integrals of e_r."""
    acc = np.zeros(3, dtype=complex)
    for c, m2 in _ladder(lp, mp):
        for mu, e in _ER.items():
            g = gaunt(l, m, 1, mu, lp, m2)
            if g:
                acc += g * np.cross(e, c)   # int Y_lm (e_r x c Y_l'm2)
    return (1j / (lp + 1)) * acc           # -1/(l'+1) * (-i) * acc


@lru_cache(maxsize=None)
def G_tau(l: int, m: int, lp: int, mp: int) -> np.ndarray:
    """G^tau_{lm;l'm'} = -1/(l'+1) int Y_lm e_r x grad_par Y_l'm' dOmega, Eq. (Gtau), closed form.

    e_r x grad_par Y = r x grad Y = i L Y (ladder coefficients)."""
    acc = np.zeros(3, dtype=complex)
    for c, m2 in _ladder(lp, mp):
        acc += _int_YY(l, m, lp, m2) * c
    return (-1j / (lp + 1)) * acc


def allowed_par(l, m, lp, mp) -> bool:
    """Selection rule Eq. (selectionPar): l - l' = +-1 and m + m' in {0, +-1}."""
    return abs(l - lp) == 1 and abs(m + mp) <= 1


def allowed_tau(l, m, lp, mp) -> bool:
    """Selection rule Eq. (selectionTau): l = l', m != m', m + m' in {0, +-1}."""
    return l == lp and m != mp and abs(m + mp) <= 1


# --- spherical-harmonic analysis ----------------------------------------------------

def sphere_quadrature(L: int):
    """Gauss-Legendre in cos(theta) (L+1 nodes) x uniform phi (2L+1 points):
    exact for the product of two band-limited functions of degree <= L."""
    mu, wmu = np.polynomial.legendre.leggauss(L + 1)
    nphi = 2 * L + 1
    phi = 2 * np.pi * np.arange(nphi) / nphi
    theta = np.arccos(mu)
    T, P = np.meshgrid(theta, phi, indexing="ij")
    weights = np.outer(wmu, np.full(nphi, 2 * np.pi / nphi))
    return T, P, weights


def _Y_table(lm, T, P) -> np.ndarray:
    return np.stack([sph_harm_y(l, m, T, P) for l, m in lm])  # (n_lm, ntheta, nphi)


@dataclass
class Multipoles:
    """w_lm(r) of a potential (complex, orthonormal, Condon-Shortley):
    `evaluate(r)` returns an array (n_lm, len(r)) in the order of `lm`."""

    lm: list[tuple[int, int]]
    evaluate: Callable[[np.ndarray], np.ndarray]
    truncation: float = 0.0
    source: str = "mapping"

    @property
    def lmax(self) -> int:
        return max(l for l, _ in self.lm)

    @classmethod
    def from_mapping(cls, coefficients: Mapping) -> "Multipoles":
        if not coefficients:
            raise GrainflowInputError("the multipole mapping is empty")
        for key in coefficients:
            if not (isinstance(key, tuple) and len(key) == 2 and abs(key[1]) <= key[0]):
                raise GrainflowInputError(f"multipole keys must be (l, m) with |m| <= l, got {key!r}")
        lm = sorted(coefficients, key=lambda k: (k[0], k[1]))
        funcs = [coefficients[k] for k in lm]

        def evaluate(r):
            r = np.asarray(r, dtype=float)
            return np.stack([np.broadcast_to(np.asarray(f(r), dtype=complex), r.shape) for f in funcs])

        return cls(list(lm), evaluate)

    @classmethod
    def from_function(cls, W: Callable, *, radius: float, lmax: int | None = None, tol: float = 1e-8,
                      probe_lmax: int = 24) -> "Multipoles":
        """Spherical-harmonic analysis of a callable W(r, theta, phi) on radial shells."""
        L = probe_lmax if lmax is None else int(lmax)
        if L < 1:
            raise GrainflowInputError(f"lmax must be >= 1, got {lmax}")
        # analyse beyond the kept degrees (for the truncation estimate and to keep aliasing small)
        Lq = probe_lmax + 4 if lmax is None else max(2 * L, L + 8)
        T, P, wq = sphere_quadrature(Lq)
        lm_all = lm_index(Lq)
        Yc = np.conj(_Y_table(lm_all, T, P)) * wq  # (n_lm, nt, np)

        def analyse(r):
            r = np.asarray(r, dtype=float)
            try:
                vals = np.asarray(W(r[:, None, None], T[None], P[None]), dtype=float)
            except Exception as exc:  # a user's function: say whose error it is
                raise GrainflowInputError(f"your potential raised: {type(exc).__name__}: {exc}") from exc
            vals = np.broadcast_to(vals, (r.size,) + T.shape)
            if not np.all(np.isfinite(vals)):
                raise GrainflowInputError("W returned non-finite values")
            return Yc.reshape(Yc.shape[0], -1) @ vals.reshape(r.size, -1).T

        # choose lmax from the decay of the power per degree on a few shells
        probe_r = radius * np.array([1.0, 1.1, 1.5, 2.0, 3.0])
        coef = analyse(probe_r)
        deg = np.array([l for l, _ in lm_all])
        power = np.array([np.sum(np.abs(coef[deg == l]) ** 2) for l in range(Lq + 1)])
        total = power.sum()
        if total == 0:
            raise GrainflowInputError("W vanishes on the shells around the intruder")
        if lmax is None:
            L = min(L, Lq)
            tail = np.sqrt(np.cumsum(power[::-1])[::-1] / total)  # tail[l] = rel. norm of degrees >= l
            keep = [l for l in range(1, Lq + 1) if tail[l] <= tol]
            L = (keep[0] - 1) if keep else probe_lmax
            L = max(L, 1)
            if not keep:
                warnings.warn(f"W is not resolved by degree {probe_lmax}: relative tail {tail[probe_lmax]:.1e} "
                              f"> tol {tol:g}; pass a larger lmax", TruncationWarning, stacklevel=3)
        truncation = float(np.sqrt(power[L + 1:].sum() / total))
        if lmax is not None and truncation > tol:
            warnings.warn(f"lmax = {L} leaves a relative truncation {truncation:.1e} > tol = {tol:g}",
                          TruncationWarning, stacklevel=3)
        # components at the rounding level of the quadrature (1e-13 of the largest on the probe
        # shells) are dropped: a pure dipole must stay one, with no spurious l = 0, 2 pairs
        amp = np.abs(coef).max(1)
        keep_idx = [i for i, (l, m) in enumerate(lm_all) if l <= L and amp[i] > 1e-13 * amp.max()]
        lm = [lm_all[i] for i in keep_idx]
        Yc = Yc[keep_idx]  # analyse only the kept degrees from now on

        def evaluate(r):
            return analyse(np.atleast_1d(r))

        return cls(lm, evaluate, truncation, "function")


# --- radial problem: Green function of Eq. (rhobvp2) --------------------------------

def _scaled_bessel(l: int, x: np.ndarray):
    """(i_l e^-x, i_l' e^-x, k_l e^x, k_l' e^x) with scipy's k_l = sqrt(pi/2x) K_{l+1/2}."""
    s = np.sqrt(np.pi / (2 * x))
    i0, i1 = s * ive(l + 0.5, x), s * ive(l + 1.5, x)
    k0, k1 = s * kve(l + 0.5, x), s * kve(l + 1.5, x)
    return i0, i1 + l / x * i0, k0, -k1 + l / x * k0


@lru_cache(maxsize=None)
def _leggauss(n: int):
    return np.polynomial.legendre.leggauss(n)


def _gl_panels(edges: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = _leggauss(n)
    a, b = edges[:-1, None], edges[1:, None]
    return ((b - a) / 2 * x + (a + b) / 2).ravel(), ((b - a) / 2 * w).ravel()


@dataclass
class RadialGrid:
    """Composite Gauss-Legendre grid on [R, r_max]: geometric panels from the surface
    (first width min(xi, R)/16, resolving the Neumann boundary layer) growing to the
    bulk width R/2, on which a degree-9 interpolant of an O(R)-scale profile is
    accurate to ~1e-13. `relative_width` > 0 lets panels grow as that fraction of
    r - R (at most xi/2), for profiles that decay as powers of r.

    `breakpoints`: radii where W or one of its derivatives is not smooth (a taper's ends,
    a piecewise profile's joints). Every one of them inside (R, r_max) is a panel edge, so
    no interpolant (nor its derivatives, which the rho_hat form takes twice) spans a kink;
    a kink inside a panel costs the interpolant its accuracy (measured: the 50 % error of
    the tapered Janus W with its kink at 8.5 inside the panel [8.38, 11])."""

    R: float
    r_max: float
    xi: float
    order: int = 10
    refine: float = 1.0
    relative_width: float = 0.0
    breakpoints: tuple = ()
    nodes: np.ndarray = field(init=False)
    weights: np.ndarray = field(init=False)
    edges: np.ndarray = field(init=False)

    def __post_init__(self):
        h0 = min(self.xi, self.R) / 16 * self.refine
        bulk = self.R / 2 * self.refine
        kinks = sorted(float(b) for b in self.breakpoints if self.R < b < self.r_max)
        edges = [self.R]
        width = h0
        while edges[-1] < self.r_max:
            nxt = min(edges[-1] + width, self.r_max)
            inside = [b for b in kinks if edges[-1] < b < nxt]
            edges.append(inside[0] if inside else nxt)
            # power-law profiles (relative_width > 0) allow panels growing with r
            cap = max(bulk, self.relative_width * (edges[-1] - self.R))
            if self.relative_width:
                cap = min(cap, self.xi / 2)
            width = min(2 * width, max(cap, bulk))
        self.edges = np.array(edges)
        self.nodes, self.weights = _gl_panels(self.edges, self.order)

    @property
    def kinks(self) -> np.ndarray:
        """The breakpoints that are interior panel edges."""
        return np.array([b for b in self.breakpoints if self.R < b < self.r_max], dtype=float)

    def interpolation_matrix(self, r: np.ndarray, derivative: int = 0) -> csr_matrix:
        """Sparse matrix mapping values at `nodes` to the d-th derivative, at r, of the
        panel-wise interpolating polynomial (Legendre basis on each panel)."""
        r = np.asarray(r, dtype=float)
        n = self.order
        x, _ = _leggauss(n)
        panel = np.clip(np.searchsorted(self.edges, r, side="right") - 1, 0, len(self.edges) - 2)
        a, b = self.edges[panel], self.edges[panel + 1]
        t = (2 * r - a - b) / (b - a)
        coeffs = np.eye(n)
        for _ in range(derivative):
            coeffs = np.vstack([np.polynomial.legendre.legder(c, 1).tolist() + [0.0] for c in coeffs.T]).T
        basis = np.polynomial.legendre.legvander(t, n - 1) @ coeffs @ _legendre_vinv(n)
        basis *= ((2.0 / (b - a)) ** derivative)[:, None]
        cols = panel[:, None] * n + np.arange(n)[None, :]
        rows = np.repeat(np.arange(r.size), n)
        return csr_matrix((basis.ravel(), (rows, cols.ravel())), shape=(r.size, self.nodes.size))


@lru_cache(maxsize=None)
def _legendre_vinv(n: int) -> np.ndarray:
    x, _ = _leggauss(n)
    return np.linalg.inv(np.polynomial.legendre.legvander(x, n - 1))


#: solve_rho returns rho_hat (Eq. rhohatbvp) for xi < _HAT_BELOW R (a test moves it to
#: compare the two forms at the same xi)
_HAT_BELOW = 1.0


def solve_rho(mp: Multipoles, *, radius: float, xi: float, gamma: float, grid: RadialGrid,
              sub_order: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heat potential on the grid nodes by the Green function of Eq. (rhobvp2) (Eq. rholm).

    Returns (rho_lm, d rho_lm/dr, w_lm) at the nodes. For xi < R the function returned is
    rho_hat = rho + gamma w (Eq. rhohatbvp), which drives the same flow (grad W x grad
    rho = grad W x grad rho_hat) but is computed without the cancellation rho = -gamma w
    + O(xi^2); for xi >= R it is rho itself.

    rho(r) = -(2 gamma/(pi xi^3)) int_R^inf u<(r<) k_l(r>) r'^2 w(r') dr',
    u< = i_l - (i_l'(R)/k_l'(R)) k_l; with x = r/xi it is evaluated as
    -(2 gamma/(pi xi^3)) [k~(x) P~(x) + u~(x) Q~(x)] where k~ = k_l e^x, u~ = u< e^-x and
    P~(x) = int_R^r e^-(x - x') u~(x') r'^2 w dr',  Q~(x) = int_r^inf e^-(x' - x) k~(x') r'^2 w dr'
    are accumulated node to node with decaying weights only: no overflow for any xi/R.
    rho_hat uses the source r'^2 lap_l w and the surface term R^2 G(r, R) w'(R) instead
    (Green's identity with the Neumann Green function)."""
    R, nodes = radius, grid.nodes
    use_hat = xi < _HAT_BELOW * R
    w_nodes = mp.evaluate(nodes)                           # (n_lm, n_r)
    # sub-intervals between consecutive nodes (and R, r_max); on each, the forward weight
    # e^-(x_end - x') and the backward weight e^-(x' - x_start) vary on the scale xi, so each
    # gets its own pieces graded geometrically (first width xi/4) from the end it favours.
    # the sub-intervals run between consecutive nodes and panel edges: none spans a kink
    breaks = np.unique(np.concatenate([[R], nodes, grid.edges, [grid.r_max]]))
    node_pos = np.searchsorted(breaks, nodes)
    n_int = breaks.size - 1
    quad = {}
    a, b = breaks[:-1], breaks[1:]
    length = b - a
    # offsets d_j = (xi/4)(2^j - 1) < length, then the interval end: graded pieces per interval
    count = np.floor(np.log2(4 * length / xi + 1)).astype(int) + 1
    count = np.where(xi / 4 * (2.0 ** (count - 1) - 1) >= length, count - 1, count)
    count = np.maximum(count, 1)
    interval = np.repeat(np.arange(n_int), count)
    j = np.arange(interval.size) - np.repeat(np.cumsum(count) - count, count)
    lo = xi / 4 * (2.0 ** j - 1)
    hi = np.where(j + 1 < count[interval], xi / 4 * (2.0 ** (j + 1) - 1), length[interval])
    x, wgl = _leggauss(sub_order)
    for direction in ("fwd", "bwd"):
        if direction == "fwd":   # pieces measured back from the interval end
            p0, p1 = b[interval] - hi, b[interval] - lo
        else:                    # pieces measured forward from the interval start
            p0, p1 = a[interval] + lo, a[interval] + hi
        q = ((p1 - p0)[:, None] / 2 * x + (p1 + p0)[:, None] / 2).ravel()
        qw = ((p1 - p0)[:, None] / 2 * wgl).ravel()
        quad[direction] = (q, qw, np.repeat(interval, sub_order))
    degrees = np.array([l for l, _ in mp.lm])
    x_b, xR = breaks / xi, R / xi
    kinks = grid.kinks
    if use_hat:
        dw_R = (grid.interpolation_matrix(np.array([R]), 1) @ w_nodes.T).T[:, 0]
        # w'(r_b+) - w'(r_b-) at each kink, from the panels on either side
        right = (grid.interpolation_matrix(kinks, 1) @ w_nodes.T).T
        left = (grid.interpolation_matrix(kinks * (1 - 1e-13), 1) @ w_nodes.T).T
        dw_jump = right - left                                 # (n_lm, n_kinks)
    # per direction: interpolation to the quadrature points and the source r'^2 w or r'^2 lap_l w
    prepared = {}
    for direction, (q, qw, owner) in quad.items():
        interp = grid.interpolation_matrix(q)
        w_q = (interp @ w_nodes.T).T
        if use_hat:
            dw_q = (grid.interpolation_matrix(q, 1) @ w_nodes.T).T
            d2w_q = (grid.interpolation_matrix(q, 2) @ w_nodes.T).T
        else:
            dw_q = d2w_q = None
        prepared[direction] = (q, qw, owner, interp, w_q, dw_q, d2w_q)
    rho = np.zeros_like(w_nodes)
    drho = np.zeros_like(w_nodes)
    pref = -2.0 * gamma / (np.pi * xi) if use_hat else -2.0 * gamma / (np.pi * xi**3)
    decay = np.exp(-np.diff(x_b))                              # e^-(x_{k+1} - x_k) per sub-interval
    for l in np.unique(degrees):
        sel = np.nonzero(degrees == l)[0]
        iR, diR, kR, dkR = _scaled_bessel(l, np.array([xR]))
        c_hat = (diR / dkR)[0]                                 # i_l'(R)/k_l'(R) = c_hat e^{2 xR}
        i_n, di_n, k_n, dk_n = _scaled_bessel(l, nodes / xi)
        damp_n = np.exp(-2 * (nodes / xi - xR))
        u_n, du_n = i_n - c_hat * damp_n * k_n, di_n - c_hat * damp_n * dk_n
        sums = {}
        for direction, (q, qw, owner, interp, w_q, dw_q, d2w_q) in prepared.items():
            x_q = q / xi
            if use_hat:
                src = (q**2) * (d2w_q[sel] + 2 / q * dw_q[sel] - l * (l + 1) / q**2 * w_q[sel])
            else:
                src = (q**2) * w_q[sel]
            # the scaled Bessel functions are smooth on r >= R: interpolate them like w
            if direction == "fwd":
                kern = (interp @ i_n - c_hat * np.exp(-2 * (x_q - xR)) * (interp @ k_n)) \
                    * np.exp(-(x_b[1:][owner] - x_q))
            else:
                kern = (interp @ k_n) * np.exp(-(x_q - x_b[:-1][owner]))
            f = src * (qw * kern)[None, :]
            sums[direction] = np.stack([np.bincount(owner, weights=row.real, minlength=n_int)
                                        + 1j * np.bincount(owner, weights=row.imag, minlength=n_int) for row in f])
        P = np.zeros((len(sel), n_int + 1), dtype=complex)     # at the breaks
        Q = np.zeros((len(sel), n_int + 1), dtype=complex)
        F, B = sums["fwd"], sums["bwd"]
        for k in range(n_int):
            P[:, k + 1] = decay[k] * P[:, k] + F[:, k]
        for k in range(n_int - 1, -1, -1):
            Q[:, k] = decay[k] * Q[:, k + 1] + B[:, k]
        Pn, Qn = P[:, node_pos], Q[:, node_pos]                # at the nodes
        rho[sel] = pref * (k_n * Pn + u_n * Qn)
        drho[sel] = pref / xi * (dk_n * Pn + du_n * Qn)
        if use_hat:
            # + gamma R^2 G(r, R) w'(R), G = -(2/(pi xi)) u<(R) k_l(r), scaled
            surf = np.exp(-(nodes / xi - xR))
            u_R = iR[0] - c_hat * kR[0]
            rho[sel] += pref * R**2 * u_R * (surf * k_n)[None, :] * dw_R[sel, None]
            drho[sel] += pref * R**2 * u_R * (surf * dk_n / xi)[None, :] * dw_R[sel, None]
            # a kink of w at r_b (w' jumps by [w']) puts r_b^2 [w'] delta(r - r_b) into the
            # source r^2 lap_l w: its Green function term, split at r_b like the integrals
            for r_b, jump in zip(kinks, dw_jump[sel].T, strict=True):
                if not np.any(jump):
                    continue
                x_bk = r_b / xi
                ib, dib, kb, dkb = _scaled_bessel(l, np.array([x_bk]))
                u_b = ib[0] - c_hat * np.exp(-2 * (x_bk - xR)) * kb[0]
                above = nodes > r_b
                near = np.exp(-np.abs(nodes / xi - x_bk))
                g = np.where(above, u_b * k_n, kb[0] * u_n) * near
                dg = np.where(above, u_b * dk_n, kb[0] * du_n) * near / xi
                rho[sel] += pref * r_b**2 * jump[:, None] * g[None, :]
                drho[sel] += pref * r_b**2 * jump[:, None] * dg[None, :]
    return rho, drho, w_nodes


@dataclass
class HeatPotential:
    """rho_lm(r) of Eq. (rhobvp) on a radial grid, evaluated anywhere outside the sphere.

    `values` is rho_hat = rho + gamma w when `hat` (xi < R, see `solve_rho`), else rho;
    both drive the same flow. Beyond r_max (where W vanishes) rho_lm is continued as the
    decaying solution rho_lm(r_max) k_l(r/xi)/k_l(r_max/xi), rho and rho_hat alike."""

    lm: list
    grid: RadialGrid
    values: np.ndarray
    xi: float
    gamma: float
    hat: bool

    def radial(self, r) -> np.ndarray:
        """rho_lm at radii r: array (n_lm, len(r))."""
        r = np.atleast_1d(np.asarray(r, dtype=float))
        rmax = self.grid.r_max
        inside = r <= rmax
        out = np.zeros((len(self.lm), r.size), dtype=complex)
        if inside.any():
            out[:, inside] = (self.grid.interpolation_matrix(r[inside]) @ self.values.T).T
        if (~inside).any():
            at_end = (self.grid.interpolation_matrix(np.array([rmax])) @ self.values.T).T[:, 0]
            ro = r[~inside]
            for i, (l, _m) in enumerate(self.lm):
                k_end = _scaled_bessel(l, np.array([rmax / self.xi]))[2][0]
                k_out = _scaled_bessel(l, ro / self.xi)[2]
                out[i, ~inside] = at_end[i] * k_out / k_end * np.exp(-(ro - rmax) / self.xi)
        return out

    def at(self, points: np.ndarray, centre) -> np.ndarray:
        """The real field at 3D points (n, 3) about `centre` (theta from +z)."""
        d = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
        r = np.sqrt((d**2).sum(1))
        theta = np.arccos(np.clip(d[:, 2] / r, -1, 1))
        phi = np.arctan2(d[:, 1], d[:, 0])
        radial = self.radial(r)
        total = np.zeros(r.size, dtype=complex)
        for i, (l, m) in enumerate(self.lm):
            total += radial[i] * sph_harm_y(l, m, theta, phi)
        return total.real


def heat_potential(W, *, radius: float, xi: float, gamma: float, r_max: float | None = None,
                   lmax: int | None = None, tol: float = 1e-8, breakpoints=None) -> HeatPotential:
    """The heat potential of Eq. (rhobvp) around the intruder as a `HeatPotential` (the same
    grid and Green function as `velocities`)."""
    R, xi = positive("radius", radius), positive("xi", xi)
    gamma = finite("gamma", gamma)
    kinks = _kinks_of(W, breakpoints)
    mp = _as_multipoles(W, R, lmax, tol)
    rmax = _radial_extent(mp, R, tol) if r_max is None else positive("r_max", r_max)
    grid = RadialGrid(R, rmax, xi, breakpoints=kinks)
    rho, _drho, _w = solve_rho(mp, radius=R, xi=xi, gamma=gamma, grid=grid)
    return HeatPotential(list(mp.lm), grid, rho, xi, gamma, xi < _HAT_BELOW * R)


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


def _radial_extent(mp: Multipoles, R: float, tol: float) -> float:
    """r_max where |w_lm| has fallen below tol (relative); error if W does not decay."""
    r = R * np.geomspace(1.0, 1e4, 57)
    amp = np.abs(mp.evaluate(r)).max(0)
    peak = amp.max()
    if not np.isfinite(peak) or peak == 0:
        raise GrainflowInputError("W is zero or not finite around the intruder")
    # the integrands carry up to r^3 (kernels, volume element): require decay beyond that
    weighted = amp * (r / R) ** 3
    small = np.nonzero(weighted < 1e-3 * tol * weighted.max())[0]
    small = small[small > np.argmax(weighted)]
    if small.size == 0:
        raise GrainflowInputError(
            "W does not decay fast enough away from the intruder (|W| r^3 does not vanish by r = 1e4 R): "
            "the phoretic integrals do not converge")
    return float(r[small[0]])


def _as_multipoles(W, radius, lmax, tol) -> Multipoles:
    if isinstance(W, Multipoles):
        return W
    if isinstance(W, Mapping):
        return Multipoles.from_mapping(W)
    if callable(W):
        return Multipoles.from_function(W, radius=radius, lmax=lmax, tol=tol)
    raise GrainflowInputError("W must be a callable W(r, theta, phi), a {(l, m): w_lm(r)} mapping or Multipoles")


#: smallest xi/R the radial quadrature resolves (measured: relative change on a grid
#: refined by 2 is 3e-7 at 1e-4, 2e-3 at 1e-5 and 0.23 at 1e-6)
XI_OVER_R_MIN = 1e-5


#: default relative tolerance of the radial quadrature (`velocities(quadrature_tol=...)`)
QUADRATURE_TOL = 1e-3


def _kinks_of(W, breakpoints) -> tuple[float, ...]:
    """The radii where W is not smooth: those given, and a `breakpoints` attribute of W
    (set by `phoresis_md.taper_to_zero`)."""
    given = () if breakpoints is None else tuple(breakpoints)
    own = tuple(getattr(W, "breakpoints", ()) or ())
    out = []
    for k, b in enumerate(given + own):
        out.append(positive(f"breakpoints[{k}]", b))
    return tuple(sorted(set(out)))


#: the largest lmax `velocities` accepts (~2 min here; cost ~ lmax^4.3)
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
    if xi / R < XI_OVER_R_MIN:
        raise GrainflowInputError(
            f"xi/R = {xi / R:.3g} is below {XI_OVER_R_MIN:g}: the radial quadrature does not resolve the "
            f"boundary layer of width xi there (relative error 2e-3 at xi/R = 1e-5, 0.2 at 1e-6). For xi << R "
            f"the velocity follows V ~ xi^3 (Janus: |V| R^2 eta / (gamma W0^2) -> 0.0902 (xi/R)^3): compute "
            f"at xi/R = 1e-4 and scale")
    kinks = _kinks_of(W, breakpoints)
    mp = _as_multipoles(W, R, lmax, tol)
    rmax = _radial_extent(mp, R, tol) if r_max is None else positive("r_max", r_max)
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
    drag, rA_of, drA_of = _TRANSLATION_KERNELS[boundary]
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


# --- the paper's examples -------------------------------------------------------------

def janus_multipoles(*, radius: float = 1.0, W0: float = 1.0, p: float = 1.0) -> Multipoles:
    """W = W0 e^{-r/R}(1 + p cos theta), Eqs. (partW), (partw)."""
    R = positive("radius", radius)
    W0, p = finite("W0", W0), finite("p", p)
    return Multipoles.from_mapping({
        (0, 0): lambda r: math.sqrt(4 * math.pi) * W0 * np.exp(-r / R),
        (1, 0): lambda r: math.sqrt(4 * math.pi / 3) * p * W0 * np.exp(-r / R),
    })


def janus_potential(r, theta, phi, *, radius=1.0, W0=1.0, p=1.0):
    return W0 * np.exp(-r / radius) * (1 + p * np.cos(theta))


def janus_velocity(xi, *, radius=1.0, W0=1.0, p=1.0, gamma=1.0, eta=1.0, boundary="no-slip") -> PhoreticResult:
    """Velocity of the Janus intruder, Eqs. (partW)-(partV): V along e_z, Omega = 0."""
    return velocities(janus_multipoles(radius=radius, W0=W0, p=p), radius=radius, xi=xi, gamma=gamma, eta=eta,
                      boundary=boundary)


def active_particle_velocity(xi, *, radius=1.0, a00=None, a10=None, A0=1.0, p=1.0, Gamma=1.0, c0=1.0,
                             kT=1.0, eta=1.0, activity=None) -> PhoreticResult:
    """Correlation-induced self-phoresis of an active particle (Fig. E), Eqs. (partA), (hVact),
    (mulm), (mubvp), (cbvp): delta mu_lm = a_lm R^{l+2}/((l+1) Gamma c0 r^{l+1}) (harmonic),
    delta c from xi^2 lap c - c = -delta mu/kT with a no-flux surface, i.e. the granular
    machinery with W -> delta mu, rho -> delta c, gamma -> -1/kT.

    The surface activity is A(theta) = A0 (1 + p cos theta) (a00, a10 override its two
    coefficients), or `activity` = {l: a_l0}: any axisymmetric A = sum_l a_l0 Y_l0."""
    R = positive("radius", radius)
    xi, eta = positive("xi", xi), positive("eta", eta)
    A0, p = finite("A0", A0), finite("p", p)
    Gamma, c0, kT = positive("Gamma", Gamma), positive("c0", c0), positive("kT", kT)
    if activity is None:
        a00 = math.sqrt(4 * math.pi) * A0 if a00 is None else finite("a00", a00)
        a10 = math.sqrt(4 * math.pi / 3) * p * A0 if a10 is None else finite("a10", a10)
        coefficients = {0: a00, 1: a10}
    else:
        if a00 is not None or a10 is not None:
            raise GrainflowInputError("give activity={l: a_l0} or a00/a10, not both")
        if not isinstance(activity, Mapping) or not activity:
            raise GrainflowInputError(f"activity must be a non-empty mapping {{l: a_l0}}, got {activity!r}")
        coefficients = {integer("activity degree l", l, minimum=0, maximum=LMAX_LIMIT): finite(f"activity[{l}]", a)
                        for l, a in activity.items()}
    degrees = sorted(coefficients)
    # delta mu_l0 = C_l / r^{l+1}
    mu = {l: coefficients[l] * R ** (l + 2) / ((l + 1) * Gamma * c0) for l in degrees}
    # delta c = delta mu/kT + c_hat with xi^2 lap c_hat - c_hat = 0 (delta mu is harmonic) and
    # d c_hat/dr = -d(delta mu)/dr /kT at R: c_hat_l = -(mu_l'(R)/kT) k_l(r/xi) / (k_l'(R/xi)/xi).
    # The flow source grad(delta mu) x grad(delta c) only sees c_hat, which is screened: the
    # integrals converge within a few xi of the surface.
    rmax = R + 60.0 * xi
    grid = RadialGrid(R, rmax, xi, relative_width=0.2)
    r = grid.nodes
    w = np.zeros((len(degrees), r.size), dtype=complex)
    rho = np.zeros_like(w)
    drho = np.zeros_like(w)
    for row, l in enumerate(degrees):
        C = mu[l]
        w[row] = C / r ** (l + 1)
        dmu_R = -(l + 1) * C / R ** (l + 2)
        _, _, kR, dkR = _scaled_bessel(l, np.array([R / xi]))
        _, _, k, dk = _scaled_bessel(l, r / xi)
        decay = np.exp(-(r - R) / xi)
        c_hat = -(dmu_R / kT) * xi * k * decay / dkR[0]
        dc_hat = -(dmu_R / kT) * dk * decay / dkR[0]
        rho[row], drho[row] = c_hat, dc_hat  # only c_hat enters the source (see above)
    return _assemble([(l, 0) for l in degrees], w, rho, drho, grid, R, eta, 0.0, rmax)


SCAN_EXAMPLES: dict[str, Callable[..., PhoreticResult]] = {"janus": janus_velocity,
                                                          "active": active_particle_velocity}


#: the asymptotic laws of the examples, |V| ~ xi^a (xi -> 0) and xi^b (xi -> infinity):
#: the generic xi^2 term vanishes for them (module docstring), leaving xi^3; xi^-2 far out
KNOWN_LAWS = {"janus": (3.0, -2.0), "active": (3.0, -2.0)}


def speed_scan(example: str, xi_over_R, *, progress: Callable[[], None] | None = None):
    """|V| versus xi/R for a named example, R = 1 (Fig. 2: "janus", Fig. E: "active"), as an
    xarray Dataset. Its attrs: the maximum refined by a bounded scalar optimisation on the
    solver (xi_at_max, speed_max; the grid's own in xi_at_max_grid), and the asymptotic
    exponents as the local slopes at the ends of the range with the known laws and whether
    they have converged to them (`asymptotics.end_slopes`)."""
    import xarray as xr

    from ..asymptotics import end_slopes, refined_maximum

    if example not in SCAN_EXAMPLES:
        raise GrainflowInputError(f"example must be one of {', '.join(SCAN_EXAMPLES)}, got {example!r}")
    xis = np.asarray(xi_over_R, dtype=float)
    if xis.ndim != 1 or xis.size < 3 or not np.all(np.isfinite(xis)) or xis[0] <= 0 or np.any(np.diff(xis) <= 0):
        raise GrainflowInputError("xi_over_R must be at least 3 increasing positive finite values")
    fn = SCAN_EXAMPLES[example]
    speeds = []
    for x in xis:
        speeds.append(fn(x).speed)
        if progress is not None:
            progress()
    speed = np.asarray(speeds)
    i = int(np.argmax(speed))
    x_max, s_max = refined_maximum(lambda x: fn(x).speed, xis, speed)
    attrs: dict = {"example": example, "xi_at_max": x_max, "speed_max": s_max, "xi_at_max_grid": float(xis[i]),
                   "local_slope_at_xi_min": None, "local_slope_at_xi_max": None}
    ends = end_slopes(xis, speed, known=KNOWN_LAWS[example])
    attrs.update(local_slope_at_xi_min=ends["slope_small_xi"], local_slope_at_xi_max=ends["slope_large_xi"])
    attrs.update({k: v for k, v in ends.items() if v is not None})
    return xr.Dataset({"speed": ("xi", speed, {"long_name": "|V| (units of W0^2 gamma/eta with R = 1)"})},
                      coords={"xi": ("xi", xis, {"long_name": "xi/R"})}, attrs=attrs)


# --- first order in W: thermal creep at the surface ---------------------------------------

#: Thermal-creep coefficients c_T of u_s = c_T (eta/(rho T)) grad_s T by wall rule.
#: "diffuse": Maxwell's first approximation, 3/4 (Maxwell 1879; Sone's hard-sphere value for
#: the Knudsen-layer-corrected slip is ~1.1, same sign). "bounce-back": the same 3/4, because in
#: Maxwell's half-range argument the wall shear of a bounce-back wall, twice the incoming
#: half-range flux, vanishes at leading order under the same condition as the diffuse wall's
#: (incoming half-range flux = 0). "specular": 0 (mirror symmetry: a specular wall takes no
#: tangential momentum, so no creep at first order).
THERMAL_CREEP_COEFFICIENT = {"diffuse": 0.75, "bounce-back": 0.75, "specular": 0.0}


@dataclass(frozen=True)
class CreepVelocity:
    """The intruder's velocity from thermal creep at its surface (`creep_velocity`).

    `velocity` (3-vector); `temperature_dipole` a: the l = 1 part of the surface temperature
    perturbation, T1(R, n) = a . n; `slip_dipole` B: the surface slip u_s = B - (B . n) n;
    `coefficient` c_T and `wall`; `kinematic_viscosity` eta/rho."""

    velocity: np.ndarray
    temperature_dipole: np.ndarray
    slip_dipole: np.ndarray
    coefficient: float
    wall: str
    kinematic_viscosity: float

    def to_dict(self) -> dict:
        return {"velocity": self.velocity.tolist(), "temperature_dipole": self.temperature_dipole.tolist(),
                "slip_dipole": self.slip_dipole.tolist(), "coefficient": self.coefficient, "wall": self.wall,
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
                   wall: str = "bounce-back", coefficient: float | None = None) -> CreepVelocity:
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
    wall's c_T (`THERMAL_CREEP_COEFFICIENT`)."""
    R = positive("radius", radius)
    eta = positive("eta", eta)
    rho = positive("mass_density", mass_density)
    T = positive("temperature", temperature)
    if wall not in THERMAL_CREEP_COEFFICIENT:
        raise GrainflowInputError(f"wall must be one of {sorted(THERMAL_CREEP_COEFFICIENT)}, got {wall!r}")
    c = THERMAL_CREEP_COEFFICIENT[wall] if coefficient is None else finite("coefficient", coefficient)
    a = surface_dipole(surface_temperature, name="surface_temperature")
    nu = eta / rho
    slip = c * nu * a / (T * R)        # u_s = slip - (slip . n) n
    velocity = -(2.0 / 3.0) * slip     # V = -<u_s>
    return CreepVelocity(velocity=velocity, temperature_dipole=a, slip_dipole=slip, coefficient=float(c), wall=wall,
                         kinematic_viscosity=nu)

"""The radial problem: the heat potential rho of Eq. (rhobvp) around the sphere, by the
Green function of Eq. (rhobvp2) (exponentially scaled modified spherical Bessel functions,
Eq. rholm) on a composite Gauss-Legendre radial grid graded from the surface.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.special import ive, kve, sph_harm_y

from ...errors import GrainflowInputError
from ...validation import finite, numbers, positive
from .angular import Multipoles

# --- W's expansion and its radial extent ---------------------------------------------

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
    given = () if breakpoints is None else tuple(numbers("breakpoints", breakpoints, positive, scalar=True,
                                                         minimum_size=0))
    own = tuple(getattr(W, "breakpoints", ()) or ())
    out = []
    for k, b in enumerate(given + own):
        out.append(positive(f"breakpoints[{k}]", b))
    return tuple(sorted(set(out)))


#: the largest lmax `velocities` accepts (~2 min here; cost ~ lmax^4.3)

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



"""Self-phoresis of an intruder in a periodic box: the theory for the box that MD simulates.

The MD holds the intruder at the centre of a periodic box; its estimate is V = -<u>, the
mean gas velocity (`phoresis_md`). The unbounded theory (`theory.phoresis`) is the limit of
an infinite box. In the box, by the Lorentz reciprocal theorem between the flow u driven by
the body force b (the intruder held, u = 0 or u.n = 0 on it, periodic) and the flow u' driven
by a uniform body force g (the Stokes flow through a simple cubic array of held spheres,
u' = M(x) g), both periodic with no imposed pressure drop:

    integral_D u'.b dV = g . integral_D u dV   =>   V = -<u> = -(1/|D|) integral_D M^T b dV,

D the fluid volume. M vanishes on the sphere (no slip) and is divergence-free, so every
gradient in b drops out and b may be taken as -rho grad W with rho (or rho_hat) the heat
potential of Eq. (rhobvp) (the same combination the unbounded formula uses: there
M/|D| -> (I - T)/zeta, T the flow of the translating sphere per unit velocity, and V ->
(1/zeta) integral (I - T) rho grad W = Eq. (Vgeneral)).

M is computed by the method of fundamental solutions: N_s periodic Stokeslets (Ewald sum
of the Oseen tensor with Hasimoto's splitting) on a sphere of radius 0.5 R inside the
intruder, plus a uniform velocity U_0, fitted in least squares to the boundary condition on
2 N_s surface points, with the total force fixed by momentum balance (sum F = -g V_box).
No slip: u = 0; perfect slip: u.n = 0 and zero tangential traction. Validated against the
Sangani-Acrivos drag of a simple cubic array (`array_drag`), against the exact unbounded
sphere when the Oseen tensor replaces the periodic one, and (as L grows) against the
unbounded velocity.

rho in the box: the unbounded rho of the intruder plus those of its periodic images (W is
tapered to zero inside the box, so the images' W do not overlap it; beyond the taper rho_lm
is the decaying k_l(r/xi) solution), with the Neumann condition on the central sphere
restored by a decaying Helmholtz correction (the images' own corrections are smaller by
another e^{-L/xi} and are left out; their size is reported as `image_rho_weight`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import erfc, sph_harm_y

from ...errors import GrainflowInputError
from ...validation import check_memory, integer, positive
from .angular import sphere_quadrature
from .heat import HeatPotential, RadialGrid, _scaled_bessel

__all__ = ["PeriodicStokeslet", "ArrayFlow", "array_flow", "array_drag", "sangani_acrivos_drag",
           "fibonacci_sphere", "box_velocity", "BoxPrediction", "box_prediction", "box_rho", "translation_flow",
           "W_at", "grad_W"]


def fibonacci_sphere(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (golden-angle spiral), shape (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = math.pi * (1 + math.sqrt(5.0)) * i
    s = np.sqrt(1 - z**2)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


class PeriodicStokeslet:
    """The Oseen tensor O(x) = (I + x x/|x|^2)/|x| summed over a rectangular lattice of
    periods `lengths`, with the uniform counter-force that a periodic Stokes flow needs
    (the k = 0 term dropped): u(x) = O_per(x - y) F/(8 pi eta) for a force F at y.

    Ewald sum with Hasimoto's splitting: real space
        erfc(a r)/r (I + rr) + (2a/sqrt pi) e^{-a^2 r^2} (rr - I)          (r = |x|, rr = x x/r^2)
    over the 27 nearest images, and reciprocal space
        (8 pi/V) sum_{k != 0} (I - k k/k^2)(1 + k^2/(4 a^2)) e^{-k^2/(4 a^2)}/k^2 e^{i k.x}.
    The splitting parameter a follows from `tol`; the result does not depend on it (tested)."""

    def __init__(self, lengths, tol: float = 1e-9, oseen_only: bool = False):
        self.lengths = np.array([positive(f"lengths[{k}]", v) for k, v in enumerate(lengths)], dtype=float)
        if self.lengths.size != 3:
            raise GrainflowInputError(f"lengths must have 3 entries, got {lengths!r}")
        self.volume = float(np.prod(self.lengths))
        self.oseen_only = bool(oseen_only)
        s = math.sqrt(math.log(1.0 / tol))
        self.a = 2 * s / float(self.lengths.min())   # erfc(a L/2) ~ tol beyond the 27 images
        kc = 2 * self.a * s                          # e^{-k^2/(4 a^2)} ~ tol beyond kc
        m = [np.arange(-int(kc * L / (2 * math.pi)) - 1, int(kc * L / (2 * math.pi)) + 2) for L in self.lengths]
        K = np.stack(np.meshgrid(*[2 * math.pi * mm / L for mm, L in zip(m, self.lengths, strict=True)],
                                 indexing="ij"), -1).reshape(-1, 3)
        k2 = (K**2).sum(1)
        keep = (k2 > 0) & (k2 <= kc**2)
        # half of the k space: the sum over k and -k is twice the real part of one
        first = (K[:, 0] > 0) | ((K[:, 0] == 0) & (K[:, 1] > 0)) | ((K[:, 0] == 0) & (K[:, 1] == 0) & (K[:, 2] > 0))
        keep &= first
        self.k = K[keep]
        k2 = k2[keep]
        amp = 2 * 8 * math.pi / self.volume * (1 + k2 / (4 * self.a**2)) * np.exp(-k2 / (4 * self.a**2)) / k2
        khat = self.k / np.sqrt(k2)[:, None]
        self.k_tensor = amp[:, None, None] * (np.eye(3)[None] - khat[:, :, None] * khat[:, None, :])  # (nk, 3, 3)
        shifts = np.stack(np.meshgrid(*(np.arange(-1, 2),) * 3, indexing="ij"), -1).reshape(-1, 3)
        self.shifts = shifts * self.lengths

    def wrap(self, d: np.ndarray) -> np.ndarray:
        """Minimum-image separation vectors."""
        return d - self.lengths * np.round(d / self.lengths)

    def _real(self, d: np.ndarray) -> np.ndarray:
        """Real-space part (or the plain Oseen tensor) at separations d (..., 3) -> (..., 3, 3)."""
        r = np.sqrt((d**2).sum(-1))
        rr = d[..., :, None] * d[..., None, :] / np.maximum(r, 1e-300)[..., None, None] ** 2
        eye = np.eye(3)
        if self.oseen_only:
            return (eye + rr) / r[..., None, None]
        a = self.a
        e = erfc(a * r) / r
        g = 2 * a / math.sqrt(math.pi) * np.exp(-(a * r) ** 2)
        return e[..., None, None] * (eye + rr) + g[..., None, None] * (rr - eye)

    def pair_matrix(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """O_per(x_i - y_j) as an array (n_x, 3, n_y, 3)."""
        d = x[:, None, :] - y[None, :, :]
        if self.oseen_only:
            out = self._real(d)
        else:
            d = self.wrap(d)
            out = np.zeros(d.shape[:2] + (3, 3))
            for s in self.shifts:
                out += self._real(d + s)
            ex, ey = np.exp(1j * x @ self.k.T), np.exp(-1j * y @ self.k.T)   # (n_x, nk), (n_y, nk)
            for i in range(3):
                for j in range(i, 3):
                    c = ((ex * self.k_tensor[:, i, j]) @ ey.T).real
                    out[:, :, i, j] += c
                    if j != i:
                        out[:, :, j, i] += c
        return out.transpose(0, 2, 1, 3)

    def velocity(self, x: np.ndarray, y: np.ndarray, F: np.ndarray, chunk: int = 1024) -> np.ndarray:
        """sum_j O_per(x - y_j) F_j at the points x (n, 3) (without 1/(8 pi eta)); F is (n_y, 3)
        -> (n, 3), or (n_f, n_y, 3) for several force sets at once -> (n_f, n, 3)."""
        F = np.asarray(F, dtype=float)
        single = F.ndim == 2
        Fs = F[None] if single else F
        out = np.zeros((Fs.shape[0], x.shape[0], 3))
        if not self.oseen_only:
            ey = np.exp(-1j * y @ self.k.T)                                     # (n_y, nk)
            SK = np.einsum("kij,fkj->fki", self.k_tensor, np.einsum("yk,fyj->fkj", ey, Fs))
        for lo in range(0, x.shape[0], chunk):
            xs = x[lo:lo + chunk]
            d = xs[:, None, :] - y[None, :, :]
            if self.oseen_only:
                out[:, lo:lo + chunk] = np.einsum("abij,fbj->fai", self._real(d), Fs)
                continue
            d = self.wrap(d)
            real = np.zeros(d.shape[:2] + (3, 3))
            for s in self.shifts:
                real += self._real(d + s)
            acc = np.einsum("abij,fbj->fai", real, Fs)
            ex = np.exp(1j * xs @ self.k.T)
            acc += np.einsum("ak,fki->fai", ex, SK).real
            out[:, lo:lo + chunk] = acc
        return out[0] if single else out


@dataclass
class ArrayFlow:
    """The flow through the periodic array of held spheres under a uniform body force:
    M(x) g = U_0 g + sum_j O_per(x - y_j) F_j(g)/(8 pi eta) for the three unit forces g."""

    kernel: PeriodicStokeslet
    centre: np.ndarray
    radius: float
    boundary: str
    sources: np.ndarray           # (n_s, 3)
    forces: np.ndarray            # (3 directions, n_s, 3): per unit body force
    mean_velocity: np.ndarray     # (3 directions, 3): U_0, the superficial velocity
    residual: float               # max boundary-condition error on test points, relative
    eta: float = 1.0

    @property
    def fluid_volume(self) -> float:
        return self.kernel.volume - 4.0 / 3.0 * math.pi * self.radius**3

    def M(self, x: np.ndarray) -> np.ndarray:
        """M(x) as (n, 3, 3): M[:, i, a] is u_i under unit body force along a."""
        u = self.kernel.velocity(x, self.sources, self.forces) / (8 * math.pi * self.eta)   # (3, n, 3)
        return (u + self.mean_velocity[:, None, :]).transpose(1, 2, 0)

    @property
    def drag_ratio(self) -> float:
        """K = F/(zeta U_s): the drag of a sphere of the array over the isolated sphere's at the
        same superficial velocity U_s (zeta = 6 pi eta R no slip, 4 pi eta R slip)."""
        zeta = (6 if self.boundary == "no-slip" else 4) * math.pi * self.eta * self.radius
        # Sangani & Acrivos drive the array by a mean pressure gradient G, whose force on a
        # sphere, G V_box, includes the G V_sphere that a body force on the fluid (our g,
        # the same flow) leaves out: the comparable force is g V_box.
        force = self.kernel.volume
        return float(force / (zeta * np.mean(np.diag(self.mean_velocity))))


def _traction_rows(kernel: PeriodicStokeslet, x: np.ndarray, n: np.ndarray, y: np.ndarray, eta: float,
                   h: float) -> np.ndarray:
    """Tangential traction per unit source force at the surface points: (n_x, 3, n_y, 3).

    The strain rate by central differences of the velocity (step h); the pressure of a
    Stokeslet is isotropic in the traction's tangential part and drops out of it."""
    grad = np.zeros((x.shape[0], 3, 3, y.shape[0], 3))   # d u_i / d x_k
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        grad[:, :, k] = (kernel.pair_matrix(x + e, y) - kernel.pair_matrix(x - e, y)) / (2 * h)
    grad /= 8 * math.pi
    strain = grad + grad.transpose(0, 2, 1, 3, 4)
    t = eta * np.einsum("aikbj,ak->aibj", strain, n)
    return t - n[:, :, None, None] * np.einsum("aibj,ai->abj", t, n)[:, None]


def source_count(n_sources) -> int:
    """`n_sources` checked: an integer >= 1 whose fit fits in memory (its collocation matrix
    holds 18 n_sources^2 numbers, and the Ewald sums a few times that)."""
    n = integer("n_sources", n_sources, minimum=1)
    check_memory("n_sources", 8.0 * 18 * 4 * float(n) ** 2, f"the fit of {n} Stokeslet sources")
    return n


def array_flow(lengths, radius: float, *, boundary: str = "no-slip", n_sources: int = 120, eta: float = 1.0,
               source_radius: float = 0.5, tol: float = 1e-9, oseen_only: bool = False) -> ArrayFlow:
    """Fit the method-of-fundamental-solutions representation of the held-array flow
    (module docstring). `oseen_only` replaces the periodic tensor by the plain Oseen tensor
    (an isolated sphere in a uniform stream: the exact answer is known, a test)."""
    R = positive("radius", radius)
    if not isinstance(boundary, str) or boundary not in ("no-slip", "slip"):
        raise GrainflowInputError(f"boundary must be 'no-slip' or 'slip', got {boundary!r}")
    n_sources = source_count(n_sources)
    kernel = PeriodicStokeslet(lengths, tol=tol, oseen_only=oseen_only)
    if 2 * R >= kernel.lengths.min():
        raise GrainflowInputError(f"a sphere of radius {R:g} does not fit the box {tuple(kernel.lengths)}")
    centre = kernel.lengths / 2
    ys = centre + source_radius * R * fibonacci_sphere(n_sources)
    nc = fibonacci_sphere(2 * n_sources)
    xc = centre + R * nc
    ns = n_sources
    # unknowns: F_j (3 n_s) and U_0 (3)
    if boundary == "no-slip":
        A = kernel.pair_matrix(xc, ys).reshape(3 * len(xc), 3 * ns) / (8 * math.pi * eta)
        A = np.hstack([A, np.tile(np.eye(3), (len(xc), 1))])
    else:
        Ov = kernel.pair_matrix(xc, ys) / (8 * math.pi * eta)              # (n_c, 3, n_s, 3)
        normal = np.einsum("ai,aibj->abj", nc, Ov).reshape(len(xc), 3 * ns)
        normal = np.hstack([normal, nc])
        tang = _traction_rows(kernel, xc, nc, ys, eta, 1e-4 * R).reshape(3 * len(xc), 3 * ns)
        tang = np.hstack([tang * R, np.zeros((3 * len(xc), 3))])        # traction x R: a velocity scale
        A = np.vstack([normal, tang])
    # the force balance sum F_j = -g V_box, enforced with weight
    weight = 1e3 * np.abs(A).max()
    C = np.hstack([np.tile(np.eye(3), (1, ns)), np.zeros((3, 3))]) * weight / ns
    zeta = (6 if boundary == "no-slip" else 4) * math.pi * eta * R
    totals = -np.eye(3) * (zeta if oseen_only else kernel.volume)     # oseen_only: U_0 = g far away
    rhs = np.vstack([np.zeros((A.shape[0], 3)), totals * weight / ns])   # one column per direction of g
    sol, *_ = np.linalg.lstsq(np.vstack([A, C]), rhs, rcond=None)
    forces = [sol[:3 * ns, a].reshape(ns, 3) for a in range(3)]
    means = [sol[3 * ns:, a] for a in range(3)]
    flow = ArrayFlow(kernel, centre, R, boundary, ys, np.array(forces), np.array(means), 0.0, eta)
    # the boundary condition on points that were not fitted
    xt = centre + R * fibonacci_sphere(3 * n_sources + 1)[::-1]
    u = flow.M(xt)
    scale = np.abs(flow.M(centre[None] + np.array([[0.0, 0.0, 0.45 * kernel.lengths.min()]]))).max()
    if boundary == "no-slip":
        err = np.abs(u).max()
    else:
        nt = (xt - centre) / R
        err = np.abs(np.einsum("ai,aib->ab", nt, u)).max()
    flow.residual = float(err / scale)
    return flow


def sangani_acrivos_drag(volume_fraction: float) -> float:
    """The drag ratio K of a simple cubic array of no-slip spheres at small volume fraction c:
    1/K = 1 - 1.7601 c^(1/3) + c - 1.5593 c^2 + 3.9799 c^(8/3) - 3.0734 c^(10/3)
    (Sangani & Acrivos, Int. J. Multiphase Flow 8, 343 (1982), Eq. (4.8); Hasimoto's first
    two terms), K = F/(6 pi eta R U), U the superficial velocity."""
    c = float(volume_fraction)
    return 1.0 / (1 - 1.7601 * c ** (1 / 3) + c - 1.5593 * c**2 + 3.9799 * c ** (8 / 3) - 3.0734 * c ** (10 / 3))


def array_drag(lengths, radius: float, **options) -> float:
    """K of `array_flow` (see `ArrayFlow.drag_ratio`)."""
    return array_flow(lengths, radius, **options).drag_ratio


def box_velocity(flow: ArrayFlow, points: np.ndarray, weights: np.ndarray, body_force: np.ndarray) -> np.ndarray:
    """V = -(1/|D|) sum_x w_x M(x)^T b(x) (module docstring) on a quadrature of the fluid."""
    M = flow.M(points)
    return -np.einsum("n,nia,ni->a", weights, M, body_force) / flow.fluid_volume


def translation_flow(x: np.ndarray, centre, radius: float, boundary: str) -> np.ndarray:
    """T(x): the flow around an isolated sphere translating at unit velocity, (n, 3, 3).
    No slip: (3R/4r)(I + rr) + (R^3/4r^3)(I - 3 rr); perfect slip: (R/2r)(I + rr)."""
    d = np.asarray(x, dtype=float) - np.asarray(centre, dtype=float)
    r = np.sqrt((d**2).sum(1))
    rr = d[:, :, None] * d[:, None, :] / r[:, None, None] ** 2
    eye = np.eye(3)[None]
    if boundary == "no-slip":
        return (3 * radius / (4 * r))[:, None, None] * (eye + rr) + (radius**3 / (4 * r**3))[:, None, None] * (
            eye - 3 * rr)
    return (radius / (2 * r))[:, None, None] * (eye + rr)


@dataclass
class BoxPrediction:
    """The phoretic velocity in the periodic box and the checks of its computation."""

    velocity: np.ndarray
    #: the same quadrature with the unbounded kernel (I - T)/zeta and the unbounded rho:
    #: must equal `theory.phoresis.velocities` (a check of the quadrature)
    velocity_unbounded_quadrature: np.ndarray
    #: Sangani-Acrivos-comparable drag ratio of the box's sphere array
    drag_ratio: float
    #: largest boundary-condition error of the array flow on unfitted surface points
    flow_residual: float
    #: rms of the periodic images' rho over that of the intruder's own, where grad W acts
    image_rho_weight: float
    n_points: int
    flow: ArrayFlow | None = field(default=None, repr=False)


def _points(R: float, r_max: float, xi: float, kinks, angular: int, radial_order: int, centre):
    grid = RadialGrid(R, r_max, xi, order=radial_order, breakpoints=tuple(kinks))
    T, P, wa = sphere_quadrature(angular)
    n = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    r = grid.nodes
    x = centre + r[:, None, None] * n[None]
    w = (grid.weights * r**2)[:, None] * wa.reshape(-1)[None]
    return x.reshape(-1, 3), w.reshape(-1), n, wa.reshape(-1), T.reshape(-1), P.reshape(-1)


def W_at(W, x: np.ndarray, centre) -> np.ndarray:
    """W(r, theta, phi) about `centre` at 3D points x (n, 3)."""
    d = x - centre
    r = np.sqrt((d**2).sum(1))
    theta = np.arccos(np.clip(d[:, 2] / np.maximum(r, 1e-300), -1, 1))
    return np.asarray(W(r, theta, np.arctan2(d[:, 1], d[:, 0])), dtype=float) * np.ones(r.size)


def grad_W(W, x: np.ndarray, centre, h: float) -> np.ndarray:
    """grad W at x by central differences of step h (W is C^1: the taper's cos^2 included)."""
    g = np.zeros_like(x)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g[:, k] = (W_at(W, x + e, centre) - W_at(W, x - e, centre)) / (2 * h)
    return g


def box_rho(heat: HeatPotential, x: np.ndarray, lengths: np.ndarray, *, correction: bool = True,
             angular: int | None = None) -> np.ndarray:
    """rho in the periodic box at points x (module docstring): the intruder's own rho, its 26
    nearest images' (the next shell is e^{-L/xi} smaller again), and, with `correction`, the
    decaying Helmholtz field that restores d rho/dr = 0 on the central sphere."""
    R, xi = heat.grid.R, heat.xi
    centre = lengths / 2
    shifts = [(np.array(s) - 1) * lengths for s in np.ndindex(3, 3, 3) if s != (1, 1, 1)]

    def images(points):
        return sum(heat.at(points, centre + s) for s in shifts)

    total = heat.at(x, centre) + images(x)
    if not correction:
        return total
    lmax = max(l for l, _ in heat.lm)
    L_ang = 2 * lmax + 8 if angular is None else int(angular)
    T, P, wa = sphere_quadrature(L_ang)
    T, P, wa = T.reshape(-1), P.reshape(-1), wa.reshape(-1)
    n_hat = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1)
    h = 1e-4 * R
    g = (images(centre + (R + h) * n_hat) - images(centre + (R - h) * n_hat)) / (2 * h)
    d = x - centre
    r = np.sqrt((d**2).sum(1))
    theta, phi = np.arccos(np.clip(d[:, 2] / r, -1, 1)), np.arctan2(d[:, 1], d[:, 0])
    for l in range(L_ang + 1):
        _, _, _, dkR = _scaled_bessel(l, np.array([R / xi]))
        radial = -xi * _scaled_bessel(l, r / xi)[2] / dkR[0] * np.exp(-(r - R) / xi)
        for m in range(-l, l + 1):
            g_lm = np.sum(wa * g * np.conj(sph_harm_y(l, m, T, P)))
            if abs(g_lm) > 1e-14 * (np.abs(g).max() + 1e-300):
                total += (g_lm * radial * sph_harm_y(l, m, theta, phi)).real
    return total


def box_prediction(W, heat: HeatPotential, *, lengths, boundary: str = "no-slip", eta: float = 1.0,
                    flow: ArrayFlow | None = None, n_sources: int = 120, angular: int | None = None,
                    radial_order: int = 6) -> BoxPrediction:
    """V of the intruder held at the centre of the periodic box `lengths` (module docstring),
    from the heat potential `heat` of `theory.phoresis.heat_potential` for the same W.

    W must vanish beyond heat.grid.r_max (a tapered W: `phoresis_md.taper_to_zero`), which must
    lie within the box. `angular`: degree of the angular quadrature (default 2 lmax(W) + 8;
    measured: 10 and 14 agree to 1e-6 for the Janus W; 120 and 200 sources to 2e-5)."""
    lengths = np.array([positive(f"lengths[{k}]", v) for k, v in enumerate(lengths)], dtype=float)
    R, r_max, xi = heat.grid.R, heat.grid.r_max, heat.xi
    if r_max > lengths.min() / 2 + 1e-12:
        raise GrainflowInputError(f"W must vanish inside the box: r_max = {r_max:g} > L/2 = {lengths.min() / 2:g}")
    centre = lengths / 2
    if flow is None:
        flow = array_flow(lengths, R, boundary=boundary, n_sources=n_sources, eta=eta)
    lmax = max(l for l, _ in heat.lm)
    L_ang = 2 * lmax + 8 if angular is None else int(angular)
    x, w, _n_hat, _wa, _T, _P = _points(R, r_max, xi, heat.grid.kinks, L_ang, radial_order, centre)
    own = heat.at(x, centre)
    image = box_rho(heat, x, lengths, correction=True) - own
    gradW = grad_W(W, x, centre, 1e-5 * R)
    b_box = -(own + image)[:, None] * gradW
    b_own = -own[:, None] * gradW
    V = box_velocity(flow, x, w, b_box)
    zeta = (6 if boundary == "no-slip" else 4) * math.pi * eta * R
    Tm = translation_flow(x, centre, R, boundary)
    V_unb = -np.einsum("n,nia,ni->a", w, np.eye(3)[None] - Tm, b_own) / zeta
    weight_grad = w * (gradW**2).sum(1)
    rms = float(np.sqrt(np.sum(weight_grad * image**2) / max(np.sum(weight_grad * own**2), 1e-300)))
    return BoxPrediction(V, V_unb, flow.drag_ratio, flow.residual, rms, int(x.shape[0]), flow)

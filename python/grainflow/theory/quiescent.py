"""Does a stationary, quiescent state exist in the potential W?

The argument of the paper (Eqs. stat1-stat3 and nTxphi): in a quiescent
steady state hydrostatic balance, grad p = -n grad W (Eq. stat1), forces the
isopycnics, isotherms and equipotentials to coincide (Eq. nTxphi), so that
n = nu(W) and T = tau(W) wherever grad W != 0. Energy balance (Eq. stat2) then
becomes, with alpha(W) = (D/2) nu G(nu, tau) and
beta(W) = kappa dtau/dW + mu dnu/dW,

    alpha(W) = beta(W) lap W + beta'(W) |grad W|^2         # Eq. (stat3)

which must hold at every point of every level set W = w. Three cases follow.

1. lap W and |grad W|^2 are both constant on every level set (functions of W
   alone: gravity, the isotropic harmonic well). Eq. (stat3) is then a single
   ODE in W for tau(W) (with nu(W) from hydrostatics), solvable for any model:
   a quiescent state *can* exist (`possible = True`).
2. On some level set they are not both constant, but the points
   (|grad W|^2, lap W) lie on one straight line a lap W + b |grad W|^2 = c.
   Then beta, beta' and alpha are pinned by the geometry, beta'/beta = b/a and
   alpha/beta = c/a on every level set, which together with hydrostatics
   over-determines the two profiles nu, tau: infinitely many conditions on the
   constitutive functions p, G, kappa, mu. No quiescent state for a generic
   model (the anisotropic harmonic well, where lap W is constant but
   |grad W|^2 is not; the two-mode potential in a square box).
3. On some level set the points do not even lie on a straight line: no pair
   (beta, beta') satisfies Eq. (stat3) there, and no quiescent state exists
   for any model at all (the two-mode potential in a rectangular box).

`assess` measures this on a sampled W without fitting anything in W: a
field f is a function of W alone exactly where its tangential derivative
along the level sets vanishes, i.e. where grad f x grad W = 0. For
f = |grad W|^2 and f = lap W the code forms T_f = grad f x grad W
(= |grad W| times the derivative of f along the level set), made scale-free
with the natural scales <|grad W|^2>, <|grad W|^2>/(max W - min W) and the
length l = (max W - min W)/sqrt(<|grad W|^2>):

* `level_set_spread`: on each level set (a slab of grid points between two
  levels) the RMS of T_f, i.e. the relative change of f along the level set
  over the length l, worst over level sets and over the two fields;
* `collinearity_defect`: the points (|grad W|^2, lap W) of a level set lie on
  one line exactly when T_lap = lambda T_g with one lambda for the whole level
  set: the smallest singular value of the stacked pairs (T_g, T_lap) measures
  the departure, worst over level sets.

Both are 0 up to discretisation error in case 1, the defect is 0 in case 2.
Levels are slabs of finite width: a case-2 potential whose line tilts from
level to level shows a small defect of order (slab width) x (tilt rate);
pass more `levels` to resolve it.

Given xi, it also reports the O(W^2) baroclinic source of the perturbative
theory (Eq. flowlin): |grad rho x grad W| with rho from Eq. (heatlin)
(gamma = 1), relative to |grad rho| |grad W|. In a square box the two-mode
potential is case 2 yet this source vanishes identically (lap W is
proportional to W): it is "too symmetric at this order" and any flow appears
only beyond O(W^2), the weakest flow of the paper's Fig. C.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.fft as sfft

from ..errors import GrainflowInputError
from ..grids import spectral_gradient, wavenumbers
from ..validation import boolean, field_array, integer, positive

#: Relative spread or defect below which a level-set property counts as exact.
DEFAULT_TOLERANCE = 1e-3

CASE_POSSIBLE = "quiescent state possible"
CASE_GENERIC = "no quiescent state for generic constitutive relations"
CASE_ANY = "no quiescent state for any constitutive relations"


@dataclass(frozen=True)
class Verdict:
    """Outcome of `assess`. See the module docstring for the three cases."""

    possible: bool
    level_set_spread: float
    collinearity_defect: float
    linear_flow_source: float | None
    case: str
    any_model_excluded: bool
    levels_used: int
    tolerance: float

    def as_dict(self) -> dict:
        return asdict(self)


def _spacings(spacing, dim: int) -> tuple[float, ...]:
    if np.ndim(spacing) == 0:
        return (positive("spacing", spacing),) * dim
    sp = tuple(positive(f"spacing[{i}]", s) for i, s in enumerate(spacing))
    if len(sp) != dim:
        raise GrainflowInputError(f"spacing has {len(sp)} entries, W is {dim}-dimensional")
    return sp


class _Calculus:
    """Gradient, Laplacian and a Helmholtz solve on the grid: spectral for a
    periodic W, second-order finite differences (exact for quadratics) and a
    Neumann (insulated-wall) cosine-transform solve otherwise."""

    def __init__(self, shape, h, periodic: bool):
        self.shape, self.h, self.periodic = shape, h, periodic
        if periodic:
            self.k = wavenumbers([n * d for n, d in zip(shape, h, strict=False)], shape)
            self.k2 = sum(ki**2 for ki in self.k)
        else:
            ks = [np.pi * np.arange(n) / ((n - 1) * d) for n, d in zip(shape, h, strict=False)]
            self.k2 = sum(ki**2 for ki in np.meshgrid(*ks, indexing="ij", sparse=True))

    def grad(self, f):
        if self.periodic:
            return spectral_gradient(sfft.fftn(f), self.k)
        return [np.gradient(f, d, axis=a, edge_order=2) for a, d in enumerate(self.h)]

    def laplacian(self, f, grad_f=None):
        if self.periodic:
            return sfft.ifftn(-self.k2 * sfft.fftn(f)).real
        grad_f = self.grad(f) if grad_f is None else grad_f
        return sum(np.gradient(g, d, axis=a, edge_order=2) for a, (g, d) in enumerate(zip(grad_f, self.h, strict=False)))

    def helmholtz(self, W, xi):
        """rho with xi^2 lap rho - rho = W (Eq. heatlin with gamma = 1)."""
        if self.periodic:
            return sfft.ifftn(-sfft.fftn(W) / (1.0 + xi**2 * self.k2)).real
        return sfft.idctn(-sfft.dctn(W, type=1) / (1.0 + xi**2 * self.k2), type=1)


def assess(W, spacing, *, periodic: bool = True, xi: float | None = None,
           levels: int | None = None, tol: float = DEFAULT_TOLERANCE) -> Verdict:
    """Decide whether a stationary quiescent state can exist in the potential W.

    Parameters
    ----------
    W : ndarray (nx, ny) or (nx, ny, nz), samples on a uniform grid (axis 0 = x).
    spacing : grid spacing, scalar or one per axis.
    periodic : W is periodic on the box (spectral derivatives) or sampled on a
        bounded grid including its edges (finite differences).
    xi : if given, also report the linear baroclinic source (Eq. flowlin).
    levels : number of level sets to examine (default from the grid size).
    tol : relative threshold for "constant on a level set" / "collinear".
    """
    W = field_array("W", W, min_points=3)
    h = _spacings(spacing, W.ndim)
    tol = positive("tol", tol)
    periodic = boolean("periodic", periodic)
    if xi is not None:
        xi = positive("xi", xi)
    if levels is not None:
        # each level set is a pass over the grid; more levels than grid points say nothing more
        levels = integer("levels", levels, minimum=1, maximum=W.size,
                         why=f" (at most one level set per grid point of W, {W.shape})")
    calc = _Calculus(W.shape, h, periodic)

    grad_W = calc.grad(W)
    g = np.sum([c * c for c in grad_W], axis=0)  # |grad W|^2
    lap = calc.laplacian(W, grad_W)         # lap W
    w_range = float(W.max() - W.min())
    g_scale = float(g.mean())

    lfs = None
    if xi is not None:
        rho = calc.helmholtz(W, xi)
        grad_rho = calc.grad(rho)
        if W.ndim == 2:
            cross2 = (grad_rho[0] * grad_W[1] - grad_rho[1] * grad_W[0]) ** 2
        else:
            cross2 = (np.cross(np.stack(grad_rho, -1), np.stack(grad_W, -1)) ** 2).sum(-1)
        scale = np.sqrt(np.mean(sum(c * c for c in grad_rho)) * g_scale)
        lfs = float(np.sqrt(cross2.mean()) / scale) if scale > 0 else 0.0

    if w_range == 0.0 or g_scale == 0.0:  # constant W: the homogeneous state
        return Verdict(True, 0.0, 0.0, lfs, CASE_POSSIBLE, False, 0, tol)

    # Tangential derivatives T_f = grad f x grad W, scale-free (see module docstring).
    tangential = []
    for f, f_scale in ((g, g_scale), (lap, g_scale / w_range)):
        grad_f = calc.grad(f)
        norm = w_range / (f_scale * g_scale)
        if W.ndim == 2:
            T = (grad_f[0] * grad_W[1] - grad_f[1] * grad_W[0])[..., None] * norm
        else:
            T = np.cross(np.stack(grad_f, -1), np.stack(grad_W, -1)) * norm
        tangential.append(T.reshape(-1, T.shape[-1]))
    T_g, T_l = tangential
    weight = g.ravel() / g_scale

    n_levels = levels if levels is not None else int(np.clip(W.size // 100, 8, 128))
    if n_levels < 1:
        raise GrainflowInputError(f"levels must be >= 1, got {levels}")
    edges = np.linspace(W.min(), W.max(), n_levels + 1)
    which = np.clip(np.searchsorted(edges, W.ravel(), side="right") - 1, 0, n_levels - 1)

    spread = defect = 0.0
    used = 0
    for b in range(n_levels):
        sel = which == b
        count = int(sel.sum())
        mean_w = float(weight[sel].mean()) if count else 0.0
        if count < 4 or mean_w <= 1e-12:
            continue  # an empty slab or one collapsed onto a critical point
        used += 1
        tg, tl = T_g[sel], T_l[sel]
        spread = max(spread, float(np.sqrt(np.mean(tg**2) * tg.shape[1] / mean_w)),
                     float(np.sqrt(np.mean(tl**2) * tl.shape[1] / mean_w)))
        pairs = np.stack([tg.ravel(), tl.ravel()], axis=1)
        sv = np.linalg.svd(pairs, compute_uv=False)
        defect = max(defect, float(sv[-1] / np.sqrt(count * mean_w)))
    if used == 0:
        raise GrainflowInputError("W has too few grid points per level set; refine the grid or pass fewer levels")

    possible = spread <= tol
    any_excluded = defect > tol
    case = CASE_POSSIBLE if possible else (CASE_ANY if any_excluded else CASE_GENERIC)
    return Verdict(bool(possible), spread, defect, lfs, case, bool(any_excluded), used, tol)

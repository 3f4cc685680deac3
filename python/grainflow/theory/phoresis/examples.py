"""The paper's examples: the Janus intruder and the active particle (Fig. E), and the speed
scans over xi/R with their asymptotic laws.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from ...errors import GrainflowInputError
from ...validation import callback, finite, increasing, integer, positive
from .angular import Multipoles
from .heat import RadialGrid, _scaled_bessel
from .velocity import LMAX_LIMIT, PhoreticResult, _assemble, velocities

# --- the paper's examples -------------------------------------------------------------

def janus_multipoles(*, radius: float = 1.0, W0: float = 1.0, p: float = 1.0) -> Multipoles:
    """W = W0 e^{-r/R}(1 + p cos theta), Eqs. (partW), (partw)."""
    R = positive("radius", radius)
    W0, p = finite("W0", W0), finite("p", p)
    return Multipoles.from_mapping({
        (0, 0): lambda r: math.sqrt(4 * math.pi) * W0 * np.exp(-r / R),
        (1, 0): lambda r: math.sqrt(4 * math.pi / 3) * p * W0 * np.exp(-r / R),
    })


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

    from ...asymptotics import end_slopes, refined_maximum

    if not isinstance(example, str) or example not in SCAN_EXAMPLES:
        raise GrainflowInputError(f"example must be one of {', '.join(SCAN_EXAMPLES)}, got {example!r}")
    # a string, a complex or an empty xi_over_R is refused by name before the first solve
    xis = increasing("xi_over_R", xi_over_R)
    if xis.size < 3:
        raise GrainflowInputError(f"xi_over_R must hold at least 3 increasing positive finite values (the end "
                                  f"slopes and the maximum need them), got {xis.size}")
    callback("progress", progress)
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



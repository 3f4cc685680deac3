"""Kinetic theory of the driven granular gas: the "Delta model" of Brito,
Risso & Soto (PRE 87, 022209, 2013) used in the paper's simulations.

Hard disks (D = 2) or hard spheres (D = 3) of mass m and diameter sigma; a collision with unit vector
s (from 1 to 2) and normal approach speed g_n = (v1 - v2).s > 0 gives

    v1' = v1 - (1+alpha)/2 g_n s - Delta s,   v2' = v2 + (1+alpha)/2 g_n s + Delta s

(the Supplemental Material prints v2* = v1 + ..., which violates momentum
conservation: a typo). The energy change of a collision is
dE = m [Delta^2 + alpha Delta g_n - (1 - alpha^2) g_n^2 / 4], so the gas heats
up when cold and cools when hot: a homogeneous steady state T_st exists for
alpha < 1, Delta > 0.

Dilute (Boltzmann) results to first order in the Sonine coefficient a2, with
v0 = sqrt(2T/m), Delta* = Delta/v0, rates in units of n sigma^(D-1) v0. The
formulas below are the D = 2 ones; the D = 3 ones (`zeta_star_3d`, ...) were derived the
same way (exact Gaussian moments of the collision integrals, contact direction fixed by
rotation invariance) and are checked by the same tests in 3D. The
expressions below were checked independently (tests/theory/test_kinetics.py): by
Monte Carlo evaluation of the collision integrals, by exact Gaussian moments of
the relative speed, in the Delta = 0 and elastic limits, and by the
Maxwellian identity kappa/kappa_el = eta/eta_el at the steady state.

* zeta* = sqrt(pi/2) [(1-alpha^2)(1 + 3 a2/16) - sqrt(2 pi) alpha Delta* - 2 Delta*^2 (1 - a2/16)]
* mu4 (fourth-moment collision integral, mu4 = -<d(v^4)/dt>_coll /(n sigma v0^5)); the
  steady state solves zeta* = 0 = mu4.
* Away from T_st the homogeneous "normal" solution has a2 = a2(T) obeying
  mu4 = zeta* [4 (1 + a2) + 2 X], X = T da2/dT; at T_st (zeta* = 0) regularity
  gives a quadratic for X, of which the root continuous with X = 0 at
  zeta_a2 -> 0 is taken.
* eta = T/(sigma^(D-1) v0 nu_eta*),
  kappa = ((D+2)/2)(T/m)(1 + 2 a2 + X)/(sigma^(D-1) v0 (nu_kappa* - G_T*)),
  mu = ((D+2)/2)(T^2/(m n)) a2/(sigma^(D-1) v0 nu_kappa*), p = n T, G = zeta T
  (G_n = 0 at T_st); the factors (D+2)/2 and (1 + 2 a2 + X) follow from projecting the
  Chapman-Enskog source on the first Sonine heat-flux polynomial c (c^2 - (D+2)/2).
* The homogeneous moment equations: d a2/dt = n sigma^(D-1) v0 [2 zeta*(1 + a2) -
  4 mu4*/(D (D+2))], so the steady state solves zeta* = 0 = mu4* in every dimension.

Since G_n = 0, gamma = -(n0 p_T/p_n) mu0/(p_n kappa0 - p_T mu0): the flow-driving
factor gamma is carried entirely by mu0, i.e. by a2. The first-Sonine a2 is an
approximation; `DeltaModel(..., a2=measured)` overrides it (the steady state
then solves zeta* = 0 alone).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import GrainflowInputError
from ..validation import choice, in_range, nonnegative, numbers, positive
from .state import HomogeneousState

SQ2PI = math.sqrt(2.0 * math.pi)
SQPI2 = math.sqrt(math.pi / 2.0)
#: Close packing of disks, phi = pi n sigma^2 / 4 <= pi / (2 sqrt 3).
PHI_CLOSE_PACKING = math.pi / (2.0 * math.sqrt(3.0))
#: Close packing of disks (D = 2) and spheres (D = 3, pi / (3 sqrt 2)).
CLOSE_PACKING = {2: PHI_CLOSE_PACKING, 3: math.pi / (3.0 * math.sqrt(2.0))}


# --- reduced collision integrals (D = 2), linear in a2 --------------------------------

def zeta_star(alpha, ds, a2):
    """Reduced cooling rate zeta/(n sigma v0) (dissipation minus injection)."""
    return SQPI2 * ((1 - alpha**2) * (1 + 3 * a2 / 16) - SQ2PI * alpha * ds - 2 * ds**2 * (1 - a2 / 16))


def mu4_star(alpha, ds, a2):
    """Reduced fourth-moment collision integral -<d v^4/dt>_coll/(n sigma v0^5)."""
    a = alpha
    A0 = (SQ2PI * (1 - a * a) * (7 / 4 + a * a / 2) - math.pi / 2 * a * ds * (5 + 3 * a * a)
          - SQ2PI * ds**2 * (5 / 2 + 3 * a * a) - 2 * math.pi * a * ds**3 - SQ2PI * ds**4)
    A1 = (SQPI2 * (3 / 32 * (59 + 10 * a * a) * (1 - a * a) + (1 + a))
          + math.pi * ds * (0.5 - 11 * a / 4 - 3 * a**3 / 4)
          - SQ2PI * ds**2 * (39 / 32 + 9 * a * a / 16) + SQ2PI * ds**4 / 16)
    return A0 + a2 * A1


def nu_eta_star(alpha, ds, a2):
    """Reduced collision frequency of the shear viscosity."""
    return (SQ2PI * (1 + alpha) * (7 - 3 * alpha) / 8 * (1 - a2 / 32) + math.pi / 2 * (1 - alpha) * ds
            - SQ2PI / 4 * ds**2 * (1 + 3 * a2 / 32))


def nu_kappa_star(alpha, ds, a2):
    """Reduced collision frequency of the heat flux."""
    return (SQ2PI * ((1 + alpha) * (19 - 15 * alpha) / 16 + (1 + alpha) * (7 - 3 * alpha) * a2 / 512)
            + math.pi / 4 * (1 - 5 * alpha) * ds - 5 * SQ2PI / 8 * ds**2 * (1 - 3 * a2 / 160))


# --- the same reduced collision integrals for hard spheres (D = 3), linear in a2 ---------

def zeta_star_3d(alpha, ds, a2):
    """Reduced cooling rate zeta/(n sigma^2 v0) of hard spheres."""
    return (SQ2PI * (2 / 3 * (1 - alpha**2) * (1 + 3 * a2 / 16) - 4 / 3 * ds**2 * (1 - a2 / 16))
            - 4 * math.pi / 3 * alpha * ds)


def mu4_star_3d(alpha, ds, a2):
    """Reduced fourth-moment collision integral of hard spheres."""
    a = alpha
    A0 = (SQ2PI * (1 - a * a) * (9 / 2 + a * a) - math.pi * a * ds * (7 + 3 * a * a)
          - SQ2PI * ds**2 * (7 + 6 * a * a) - 4 * math.pi * a * ds**3 - 2 * SQ2PI * ds**4)
    A1 = (SQ2PI * (3 / 32 * (69 + 10 * a * a) * (1 - a * a) + 2 * (1 + a))
          + math.pi * ds * (2 - 13 * a / 2 - 3 * a**3 / 2)
          - SQ2PI * ds**2 * (45 / 16 + 9 * a * a / 8) + SQ2PI * ds**4 / 8)
    return A0 + a2 * A1


def nu_eta_star_3d(alpha, ds, a2):
    """Reduced collision frequency of the shear viscosity of hard spheres."""
    return (SQ2PI * (2 / 5 * (1 + alpha) * (3 - alpha) * (1 - a2 / 32) - 4 / 15 * ds**2 * (1 + 3 * a2 / 32))
            + 4 * math.pi / 15 * (3 - 2 * alpha) * ds)


def nu_kappa_star_3d(alpha, ds, a2):
    """Reduced collision frequency of the heat flux of hard spheres."""
    return (SQ2PI * ((1 + alpha) * (49 - 33 * alpha) / 30 + (1 + alpha) * (19 - 3 * alpha) * a2 / 960
                     - 11 / 15 * ds**2 + ds**2 * a2 / 160)
            + 2 * math.pi / 15 * (4 - 11 * alpha) * ds)


@dataclass(frozen=True)
class CollisionIntegrals:
    """The reduced collision integrals of one dimension, and the partial derivatives of
    zeta* that G_T needs (analytic: zeta* is a quadratic in Delta*, linear in a2)."""

    zeta: Callable
    mu4: Callable
    nu_eta: Callable
    nu_kappa: Callable
    zeta_d_ds: Callable
    zeta_d_a2: Callable


COLLISION_INTEGRALS = {
    2: CollisionIntegrals(
        zeta_star, mu4_star, nu_eta_star, nu_kappa_star,
        lambda a, ds, a2: SQPI2 * (-SQ2PI * a - 4 * ds * (1 - a2 / 16)),
        lambda a, ds, a2: SQPI2 * (3 * (1 - a * a) / 16 + ds**2 / 8)),
    3: CollisionIntegrals(
        zeta_star_3d, mu4_star_3d, nu_eta_star_3d, nu_kappa_star_3d,
        lambda a, ds, a2: -4 * math.pi / 3 * a - 8 / 3 * SQ2PI * ds * (1 - a2 / 16),
        lambda a, ds, a2: SQ2PI * ((1 - a * a) / 8 + ds**2 / 12)),
}


def sonine_moment_factor(dim: int) -> float:
    """<c^4> / <c^2>^2 of a Maxwellian in D dimensions is (D+2)/D; the homogeneous
    a2 equation carries c_D = D (D+2)/2 (4 in 2D, 15/2 in 3D)."""
    return dim * (dim + 2) / 2


def packing_fraction(density: float, diameter: float, dim: int) -> float:
    """Area (2D: pi n sigma^2/4) or volume (3D: pi n sigma^3/6) fraction (density a number
    or, inside the solvers, an array of local densities)."""
    if not isinstance(density, np.ndarray | list | tuple):
        density = nonnegative("density", density)
    else:  # the solvers' local densities: a numeric array (a string inside, a ragged list, no entry: refused)
        try:
            density = np.asarray(density)
        except ValueError:
            raise GrainflowInputError("density must be a number or a numeric array, got a ragged list") from None
        if density.dtype.kind not in "iuf" or density.size == 0:
            raise GrainflowInputError(f"density must be a number or a non-empty numeric array, got "
                                      f"{'an empty array' if density.size == 0 else density.dtype}")
    diameter, dim = positive("diameter", diameter), _dimension(dim)
    return density * (math.pi * diameter**2 / 4 if dim == 2 else math.pi * diameter**3 / 6)


def _dimension(dim) -> int:
    if isinstance(dim, bool | np.bool_) or dim not in (2, 3) or not isinstance(dim, int | np.integer):
        raise GrainflowInputError(f"dim must be 2 or 3, got {dim!r}")
    return int(dim)


def contact_value(phi, dim: int):
    """Pair correlation at contact: Henderson's (1 - 7 phi/16)/(1 - phi)^2 for disks,
    Carnahan-Starling's (1 - phi/2)/(1 - phi)^3 for spheres (phi a number or an array).
    The one copy of these formulas: the hydrodynamics and the analysis call it."""
    if dim == 2:
        return (1 - 7 * phi / 16) / (1 - phi) ** 2
    return (1 - phi / 2) / (1 - phi) ** 3


def _d(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@dataclass(frozen=True)
class SteadyState:
    delta_star: float
    a2: float
    X: float


def _solve_steady(alpha: float, approximation: str, a2_fixed: float | None, dim: int = 2) -> SteadyState:
    """Delta* and a2 of the homogeneous steady state, and X = T da2/dT there."""
    ci = COLLISION_INTEGRALS[dim]
    zeta, mu4 = ci.zeta, ci.mu4
    if a2_fixed is not None or approximation == "maxwellian":
        a2 = 0.0 if a2_fixed is None else a2_fixed
        # zeta* = 0 is a quadratic in Delta*: c2 D^2 + c1 D - c0 = 0, positive root
        z0 = zeta(alpha, 0.0, a2)
        z1 = (zeta(alpha, 1.0, a2) - zeta(alpha, -1.0, a2)) / 2
        z2 = (zeta(alpha, 1.0, a2) + zeta(alpha, -1.0, a2)) / 2 - z0
        c2, c1, c0 = -z2, -z1, z0
        if c2 <= 0 or c0 <= 0:
            raise GrainflowInputError(f"no homogeneous steady state for alpha={alpha}, a2={a2}")
        ds = (-c1 + math.sqrt(c1 * c1 + 4 * c2 * c0)) / (2 * c2)
        return SteadyState(ds, a2, 0.0)

    def a2_of(ds):  # mu4 = 0 is linear in a2
        A0 = mu4(alpha, ds, 0.0)
        return -A0 / (mu4(alpha, ds, 1.0) - A0)

    # zeta* decreases with Delta*; bracket the root starting from the Maxwellian one
    ds_max = _solve_steady(alpha, "maxwellian", None, dim).delta_star
    f = lambda ds: zeta(alpha, ds, a2_of(ds))  # noqa: E731
    lo, hi = 0.5 * ds_max, 1.5 * ds_max
    if not f(lo) > 0 > f(hi):
        raise GrainflowInputError(f"could not bracket the Sonine steady state for alpha={alpha}")
    ds = brentq(f, lo, hi, xtol=1e-15, rtol=1e-15)
    a2 = a2_of(ds)
    # Along the normal solution a2(Delta*), mu4 = zeta* c_D [(1 + a2) + X/2] with
    # X = -(Delta*/2) y, y = da2/dDelta* (c_D = D(D+2)/2). Its derivative at zeta* = 0 is a
    # quadratic in y: za E y^2 + (ma + zd E - za C) y + (md - zd C) = 0, C = c_D (1 + a2),
    # E = c_D Delta*/4 (in 2D: C = 4 (1 + a2), E = Delta*).
    cD = sonine_moment_factor(dim)
    C, E = cD * (1 + a2), cD * ds / 4
    za, zd = zeta(alpha, ds, 1.0) - zeta(alpha, ds, 0.0), _d(lambda x: zeta(alpha, x, a2), ds)
    ma, md = mu4(alpha, ds, 1.0) - mu4(alpha, ds, 0.0), _d(lambda x: mu4(alpha, x, a2), ds)
    qa, qb, qc = -za * E, C * za - zd * E - ma, C * zd - md
    disc = qb * qb - 4 * qa * qc
    if disc < 0:
        raise GrainflowInputError(f"no regular normal solution through the steady state (alpha={alpha})")
    roots = [(-qb + sgn * math.sqrt(disc)) / (2 * qa) for sgn in (1, -1)] if qa != 0 else [-qc / qb]
    y = min(roots, key=abs)  # the root that tends to -qc/qb as za -> 0
    return SteadyState(ds, a2, -0.5 * ds * y)


def enskog_factors(density: float, dim: int, alpha: float = 1.0, diameter: float = 1.0) -> dict[str, float]:
    """The Enskog factors of the collision rates, eta, kappa and mu at `density` (the
    formulas and their sources: `DeltaModel.enskog_factors`)."""
    alpha = in_range("alpha", alpha, 0.0, 1.0, low_open=True)
    phi = packing_fraction(density, diameter, dim)
    if phi >= CLOSE_PACKING[dim]:
        raise GrainflowInputError(f"density {density!r} is a packing fraction {phi:.3g}, at or beyond close "
                                  f"packing ({CLOSE_PACKING[dim]}): no gas")
    chi = float(contact_value(phi, dim))
    if dim == 3:
        b = 4.0 * phi
        eta = 1 / chi + 0.8 * b + 0.7614 * b**2 * chi
        kappa = 1 / chi + 1.2 * b + 0.7574 * b**2 * chi
    else:
        eta = 1 / chi + 2 * phi + (1 + 8 / math.pi) * phi**2 * chi
        kappa = 1 / chi + 3 * phi + (9 / 4 + 4 / math.pi) * phi**2 * chi
    mu = (1 + 3 * 2.0 ** (dim - 2) / (dim + 2) * phi * chi * (1 + alpha)) / chi
    return {"collision_rate": chi, "eta": eta, "kappa": kappa, "mu": mu}


def enskog_pressure(n, T, *, alpha: float, delta: float, dim: int, mass: float = 1.0, diameter: float = 1.0):
    """Enskog pressure n T [1 + 2^(D-2) (1+alpha) phi chi] + 2^(D-1) n phi chi Delta sqrt(m T/pi)
    (`DeltaModel.p`); with alpha = 1, delta = 0 the elastic hard-sphere (disk) pressure."""
    phi = packing_fraction(n, diameter, dim)
    chi = contact_value(phi, dim)
    k = 2.0 ** (dim - 2)
    return n * T * (1 + k * (1 + alpha) * phi * chi) + 2 * k * n * phi * chi * delta * np.sqrt(mass * T / math.pi)


@dataclass(frozen=True)
class DeltaModel:
    """Dilute gas of driven inelastic hard disks (dim=2) or spheres (dim=3)
    (Brito-Risso-Soto Delta model).

    Parameters: restitution `alpha` in (0, 1], kick `delta` > 0, number
    density `density` (per sigma^dim); `approximation` "sonine" (first Sonine a2) or
    "maxwellian" (a2 = 0); `a2` overrides the Sonine value (e.g. measured).
    All quantities are in the units of m, sigma and energy of the inputs.
    """

    alpha: float
    delta: float
    density: float
    dim: int = 2
    mass: float = 1.0
    diameter: float = 1.0
    approximation: str = "sonine"
    a2_override: float | None = None
    #: measured transport coefficients replacing the theory's mu0 and kappa0 (e.g. from the heat
    #: flux of MD's response, `experiments.fluxes.transport_fit`)
    mu_override: float | None = None
    kappa_override: float | None = None
    pressure: str = "ideal"
    transport: str = "dilute"
    _steady: SteadyState = field(init=False, repr=False, compare=False)

    def __init__(self, alpha, delta, density, *, dim=2, mass=1.0, diameter=1.0, approximation="sonine",
                 a2=None, pressure="ideal", transport="dilute", mu=None, kappa=None):
        alpha = in_range("alpha", alpha, 0.0, 1.0, low_open=True)
        delta = nonnegative("delta", delta)
        density = positive("density", density)
        mass, diameter = positive("mass", mass), positive("diameter", diameter)
        dim = _dimension(dim)
        phi = packing_fraction(density, diameter, dim)
        if phi >= CLOSE_PACKING[dim]:
            word = "area" if dim == 2 else "volume"
            raise GrainflowInputError(f"density {density} is beyond close packing ({word} fraction {phi:.3f})")
        approximation = choice("approximation", approximation, ("sonine", "maxwellian"))
        if alpha == 1.0 or delta == 0.0:
            raise GrainflowInputError(
                f"no homogeneous steady state for alpha={alpha}, delta={delta}: it needs alpha < 1 "
                "(dissipation) and delta > 0 (injection)")
        if a2 is not None:
            # the first-Sonine distribution M (1 + a2 S2) turns negative near c^2 = (D + 2)/2 for
            # a2 >= 1 and loses its meaning long before; measured a2 of driven gases are |a2| < 0.2
            a2 = in_range("a2", a2, -1.0, 1.0, low_open=True, high_open=True,
                          why=" (a first-Sonine coefficient: |a2| << 1)")
        pressure = choice("pressure", pressure, ("ideal", "enskog"))
        transport = choice("transport", transport, ("dilute", "enskog"))
        from ..validation import finite

        mu = None if mu is None else finite("mu", mu)
        kappa = None if kappa is None else positive("kappa", kappa)
        for name, value in (("alpha", alpha), ("delta", delta), ("density", density), ("dim", dim),
                            ("mass", mass), ("diameter", diameter), ("approximation", approximation),
                            ("a2_override", a2), ("pressure", pressure), ("transport", transport),
                            ("mu_override", mu), ("kappa_override", kappa)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_steady", _solve_steady(alpha, approximation, a2, dim))

    # --- steady state -------------------------------------------------------------
    @property
    def delta_star(self) -> float:
        return self._steady.delta_star

    @property
    def steady_temperature(self) -> float:
        """T_st from Delta* = Delta / sqrt(2 T/m)."""
        return self.mass * self.delta**2 / (2 * self.delta_star**2)

    @property
    def a2(self) -> float:
        return self._steady.a2

    @property
    def X(self) -> float:
        """T da2/dT of the homogeneous normal solution at T_st."""
        return self._steady.X

    @property
    def v0(self) -> float:
        return math.sqrt(2 * self.steady_temperature / self.mass)

    @property
    def _integrals(self) -> CollisionIntegrals:
        return COLLISION_INTEGRALS[self.dim]

    def _rate(self, n, T):
        """The unit of the reduced rates: n sigma^(D-1) v0."""
        return n * self.diameter ** (self.dim - 1) * math.sqrt(2 * T / self.mass)

    def _a2_at(self, T):
        # first order in ln(T/T_st) along the normal solution (exact slope X at T_st)
        return self.a2 + self.X * math.log(T / self.steady_temperature)

    # --- energy source, pressure ---------------------------------------------------
    def zeta(self, n, T) -> float:
        """Cooling rate (dissipation minus injection) at (n, T), with a2(T) = a2 + X ln(T/T_st)."""
        n, T = positive("n", n), positive("T", T)
        ds = self.delta / math.sqrt(2 * T / self.mass)
        return self._rate(n, T) * self._integrals.zeta(self.alpha, ds, self._a2_at(T))

    def G(self, n, T) -> float:
        """Energy source term G = zeta T (Eq. Gfull with the injection inside zeta)."""
        return self.zeta(n, T) * T

    @property
    def G_n(self) -> float:
        """dG/dn at the steady state: G = n sigma v0 T zeta*(T) is proportional to n and
        vanishes at T_st, so G_n = G/n = 0 exactly (the solver's residual, ~1e-17, is dropped)."""
        return 0.0

    @property
    def G_T(self) -> float:
        """dG/dT at the steady state: G = n sigma^(D-1) v0 T zeta*(Delta*(T), a2(T)) with
        zeta* = 0 there, so G_T = n sigma^(D-1) v0 [-(Delta*/2) d zeta*/d Delta* + X d zeta*/d a2]
        (analytic partials; the tests compare a numerical derivative of G)."""
        return self.enskog_factors["collision_rate"] * self._G_T_dilute

    @property
    def _G_T_dilute(self) -> float:
        ds, a2, a = self.delta_star, self.a2, self.alpha
        ci = self._integrals
        return self._rate(self.density, self.steady_temperature) * (
            -0.5 * ds * ci.zeta_d_ds(a, ds, a2) + ci.zeta_d_a2(a, ds, a2) * self.X)

    @property
    def enskog_factors(self) -> dict[str, float]:
        """Factors by which transport="enskog" multiplies the dilute (Boltzmann) values.

        chi is the contact value (`contact_value`), phi the packing fraction. Every collision
        rate (so the cooling and injection in G, hence G_T, and the collision frequency) is
        chi times the dilute one (Enskog); T_st is unchanged (both sides of zeta = 0 scale).
        The viscosity and heat conductivity take the elastic Enskog factors, in 3D
        (Chapman & Cowling, The Mathematical Theory of Non-Uniform Gases, 3rd ed., Sect. 16.5,
        with b n = 4 phi): eta: 1/chi + 0.8 (4 phi) + 0.7614 (4 phi)^2 chi, kappa: 1/chi +
        1.2 (4 phi) + 0.7574 (4 phi)^2 chi; in 2D (Gass, J. Chem. Phys. 54, 1898 (1971)):
        eta: 1/chi + 2 phi + (1 + 8/pi) phi^2 chi, kappa: 1/chi + 3 phi + (9/4 + 4/pi) phi^2 chi.
        mu (no elastic counterpart) takes the kinetic factor of the inelastic Enskog theory
        (Garzo & Dufty, Phys. Rev. E 59, 5895 (1999)): [1 + 3 2^(D-2)/(D+2) phi chi (1 + alpha)]/chi.
        Inelasticity and the Delta kicks in the collisional transfer are not included: an
        approximation good to O(1 - alpha) (documented, not tuned). With transport="dilute" all
        factors are 1."""
        if self.transport == "dilute":
            return {"collision_rate": 1.0, "eta": 1.0, "kappa": 1.0, "mu": 1.0}
        return enskog_factors(self.density, self.dim, self.alpha, self.diameter)

    def p(self, n, T):
        """Pressure (n, T numbers or arrays): ideal gas n T (dilute, default) or, with pressure="enskog", the
        Enskog form n T [1 + 2^(D-2) (1+alpha) phi chi] + 2^(D-1) n phi chi Delta sqrt(m T/pi):
        in 2D phi = pi n sigma^2/4 and chi = (1 - 7 phi/16)/(1 - phi)^2 (Henderson), in 3D
        phi = pi n sigma^3/6 and chi = (1 - phi/2)/(1 - phi)^3 (Carnahan-Starling). The
        Delta term is the collisional transfer of the kicks. The option changes p, p_n,
        p_T only; the transport coefficients stay dilute (Boltzmann)."""
        if self.pressure == "ideal":
            return n * T
        return enskog_pressure(n, T, alpha=self.alpha, delta=self.delta, dim=self.dim, mass=self.mass,
                               diameter=self.diameter)

    @property
    def p_n(self) -> float:
        if self.pressure == "ideal":
            return self.steady_temperature
        n, T = self.density, self.steady_temperature
        return (self.p(n * (1 + 1e-6), T) - self.p(n * (1 - 1e-6), T)) / (2e-6 * n)

    @property
    def p_T(self) -> float:
        if self.pressure == "ideal":
            return self.density
        n, T = self.density, self.steady_temperature
        return (self.p(n, T * (1 + 1e-6)) - self.p(n, T * (1 - 1e-6))) / (2e-6 * T)

    # --- transport ----------------------------------------------------------------
    @property
    def _sigma_v0(self) -> float:
        return self.diameter ** (self.dim - 1) * self.v0

    @property
    def eta0(self) -> float:
        T, ds, a2 = self.steady_temperature, self.delta_star, self.a2
        return self.enskog_factors["eta"] * T / (self._sigma_v0 * self._integrals.nu_eta(self.alpha, ds, a2))

    @property
    def kappa0(self) -> float:
        if self.kappa_override is not None:
            return self.kappa_override
        T, ds, a2 = self.steady_temperature, self.delta_star, self.a2
        G_T_star = self._G_T_dilute / self._rate(self.density, T)
        return self.enskog_factors["kappa"] * ((self.dim + 2) / 2 * T / self.mass) * (1 + 2 * a2 + self.X) / (
            self._sigma_v0 * (self._integrals.nu_kappa(self.alpha, ds, a2) - G_T_star))

    @property
    def mu0(self) -> float:
        if self.mu_override is not None:
            return self.mu_override
        T, ds, a2 = self.steady_temperature, self.delta_star, self.a2
        return self.enskog_factors["mu"] * ((self.dim + 2) / 2 * T**2 / self.mass) * a2 / (
            self.density * self._sigma_v0 * self._integrals.nu_kappa(self.alpha, ds, a2))

    @property
    def collision_frequency(self) -> float:
        """Collisions per particle per unit time: n sigma^(D-1) <|g|> times the contact
        solid angle, sqrt(2 pi) n sigma v0 (1 - a2/16) in 2D, 2 sqrt(2 pi) n sigma^2 v0
        (1 - a2/16) in 3D."""
        prefactor = SQ2PI if self.dim == 2 else 2 * SQ2PI
        rate = self._rate(self.density, self.steady_temperature)
        return self.enskog_factors["collision_rate"] * prefactor * rate * (1 - self.a2 / 16)

    @property
    def mean_free_path(self) -> float:
        """<|v|> / collision frequency, <|v|> = v0 Gamma((D+1)/2)/Gamma(D/2) (1 - a2/8)
        (v0 sqrt(pi)/2 in 2D, 2 v0/sqrt(pi) in 3D)."""
        mean_c = math.gamma((self.dim + 1) / 2) / math.gamma(self.dim / 2)
        return self.v0 * mean_c * (1 - self.a2 / 8) / self.collision_frequency

    # --- the perturbative theory's numbers ------------------------------------------
    def reference_state(self) -> HomogeneousState:
        return HomogeneousState(n0=self.density, T0=self.steady_temperature, p_n=self.p_n, p_T=self.p_T,
                                G_n=self.G_n, G_T=self.G_T, eta0=self.eta0, kappa0=self.kappa0,
                                mu0=self.mu0, m=self.mass, dim=self.dim)

    @property
    def xi(self) -> float:
        return self.reference_state().xi

    @property
    def gamma(self) -> float:
        return self.reference_state().gamma

    def growth_rates(self, k) -> np.ndarray:
        """Largest real part of the eigenvalues of the hydrodynamic matrix (Eq. M) at wavenumbers k."""
        n0, D, m = self.density, self.dim, self.mass
        eta, kap, mu, p0 = self.eta0, self.kappa0, self.mu0, self.p(self.density, self.steady_temperature)
        out = []
        for kk in numbers("k", k, scalar=True):  # a string or a complex k is refused, by name
            M = np.array([
                [0, -1j * n0 * kk, 0],
                [-1j * kk * self.p_n / (m * n0), -2 * (1 - 1 / D) * eta * kk**2 / (m * n0), -1j * kk * self.p_T / (m * n0)],
                [-self.G_n - 2 * mu * kk**2 / (D * n0), -1j * kk * 2 * p0 / (D * n0), -self.G_T - 2 * kap * kk**2 / (D * n0)],
            ])
            shear = -eta * kk**2 / (m * n0)
            out.append(max(np.linalg.eigvals(M).real.max(), shear))
        return np.array(out)

    @property
    def is_linearly_stable(self) -> bool:
        """All hydrodynamic modes decay, checked for wavelengths from the mean free path to 10^6 of it."""
        k = np.geomspace(1e-6, 1.0, 200) / self.mean_free_path
        return bool(self.G_T > 0 and self.reference_state().heat_modulus > 0
                    and np.all(self.growth_rates(k) < 0))

    def as_dict(self) -> dict:
        s = self.reference_state()
        return {"dim": self.dim, "alpha": self.alpha, "delta": self.delta, "density": self.density,
                "pressure": self.pressure, "transport": self.transport,
                "approximation": self.approximation if self.a2_override is None else "a2 given",
                "T_st": self.steady_temperature, "a2": self.a2, "X": self.X, "delta_star": self.delta_star,
                "eta0": self.eta0, "kappa0": self.kappa0, "mu0": self.mu0, "G_T": self.G_T, "G_n": self.G_n,
                "p_n": self.p_n, "p_T": self.p_T, "xi": s.xi, "gamma": s.gamma,
                "mean_free_path": self.mean_free_path, "collision_frequency": self.collision_frequency,
                "is_linearly_stable": self.is_linearly_stable}


@dataclass(frozen=True)
class CallableGasModel:
    """A user's own gas (its injection model and transport) from callables, giving the
    homogeneous reference state the theory needs (`homogeneous()`, a `HomogeneousState`):
    p(n, T), G(n, T), eta(n, T), kappa(n, T), mu(n, T); T0 solves G(n0, T0) = 0
    if not given; derivatives by central differences (relative step 1e-5)."""

    p: Callable
    G: Callable
    eta: Callable
    kappa: Callable
    mu: Callable
    n0: float
    T0: float | None = None
    m: float = 1.0
    dim: int = 2
    T_bracket: tuple[float, float] = (1e-6, 1e6)

    def homogeneous(self) -> HomogeneousState:
        n0 = positive("n0", self.n0)
        T0 = self.T0
        if T0 is None:
            lo, hi = self.T_bracket
            g = lambda T: self.G(n0, T)  # noqa: E731
            if not g(lo) * g(hi) < 0:
                raise GrainflowInputError(f"G(n0, T) does not change sign on T in {self.T_bracket}: give T0")
            T0 = brentq(g, lo, hi, xtol=1e-14, rtol=1e-14)
        T0 = positive("T0", T0)
        hn, hT = 1e-5 * n0, 1e-5 * T0
        dn = lambda f: (f(n0 + hn, T0) - f(n0 - hn, T0)) / (2 * hn)  # noqa: E731
        dT = lambda f: (f(n0, T0 + hT) - f(n0, T0 - hT)) / (2 * hT)  # noqa: E731
        return HomogeneousState(n0=n0, T0=T0, p_n=dn(self.p), p_T=dT(self.p), G_n=dn(self.G), G_T=dT(self.G),
                                eta0=self.eta(n0, T0), kappa0=self.kappa(n0, T0), mu0=self.mu(n0, T0),
                                m=self.m, dim=self.dim)

    # the attributes solve(state=...) reads
    def __getattr__(self, name):
        if name in ("p_n", "p_T", "G_n", "G_T", "eta0", "kappa0", "mu0"):
            return getattr(self.homogeneous(), name)
        raise AttributeError(name)


#: the keyword arguments of `DeltaModel` that `alpha_scan` passes on
ALPHA_SCAN_OPTIONS = frozenset({"dim", "mass", "diameter", "approximation", "a2", "pressure", "transport"})


def alpha_scan(alphas, delta: float, density: float, **options):
    """The numbers of `DeltaModel.as_dict` tabulated versus the restitution alpha, as an
    xarray Dataset on the coordinate "alpha" (`options`: approximation, a2, pressure, dim)."""
    import xarray as xr

    from .. import __version__

    # every argument before the first model: an empty scan, a string or a complex alpha are refused
    alphas = numbers("alphas", alphas, lambda name, a: in_range(name, a, 0.0, 1.0, low_open=True,
                                                                 why=" (a restitution coefficient)"))
    delta, density = nonnegative("delta", delta), positive("density", density)
    unknown = sorted(set(options) - ALPHA_SCAN_OPTIONS)
    if unknown:
        raise GrainflowInputError(f"unknown alpha_scan option(s) {', '.join(unknown)} (known: "
                                  f"{', '.join(sorted(ALPHA_SCAN_OPTIONS))})")
    rows = [DeltaModel(float(a), delta, density, **options).as_dict() for a in alphas]
    columns = [k for k, v in rows[0].items()
               if isinstance(v, float | bool | int) and k not in ("alpha", "delta", "density", "dim")]
    return xr.Dataset({k: ("alpha", np.asarray([r[k] for r in rows], dtype=float)) for k in columns},
                      coords={"alpha": ("alpha", alphas)},
                      attrs={"delta": delta, "density": density, "dim": rows[0]["dim"],
                             "approximation": rows[0]["approximation"], "pressure": rows[0]["pressure"],
                             "grainflow_version": __version__})

"""The driven gas's first-order response to one mode of W (issue 35): Navier-Stokes and kinetic.

W = W_k cos(k x) held fixed; the steady gas answers with n = n0 + n1 W_k cos(k x), T = T0 +
T1 W_k cos(k x) and a heat flux q = q W_k sin(k x). `response(k, gas, closure=...)` gives n1, T1, q
per unit W_k:

* closure="navier-stokes": the first-Sonine Navier-Stokes gas every solver of grainflow uses
  (Eqs. rhobvp, rhodef, heatfull and the first-order hydrostatic balance p1 = -n0 W).
* closure="kinetic" (default): a BGK kinetic model of the same gas, solved exactly in k (no
  expansion in k lambda), so that it holds from the hydrodynamic limit to free streaming:

      v.grad f - grad(W + U_c).d_v f / m = -nu (f - n Phi(v; T_ref)),

  Phi the homogeneous state's first-Sonine distribution F_M (1 + a2(T) S2) (a2 and its slope X =
  T da2/dT along the normal solution are the Delta model's), nu the Delta model's heat-flux
  relaxation rate nu_kappa, and T_ref fixed by the local energy balance: the model's collisional
  energy change -nu (D/2) n (T - T_ref) is the Delta model's -(D/2) n T zeta(T, a2) at the local T
  and local a2 of f (plus the collisional heat flux's divergence in the dense gas). Why this model:
  the static mode has no flow, so the viscosity does not enter at Navier-Stokes order; what sets
  T1 and the non-local part of n1 is the heat flux (kappa, mu), and nu = nu_kappa makes the model's
  Navier-Stokes limit the Delta model's kappa and mu; the velocity-filtration limit (f = F(v^2/2 +
  W) when collisions are rare) is exact in any BGK model whose reference carries a2. What it cannot
  get right: one rate for every moment (Prandtl number 1; the Delta model's stress relaxes at
  nu_eta, its a2 at the mu4 rate): `relaxation="eta"` takes nu_eta instead and brackets that error;
  `relaxation="hard-sphere"` makes the rate the hard-sphere collision frequency of each speed, nu(v) =
  s g(c) (`hard_sphere_rate`; slow grains collide less), with the drifting reference momentum
  conservation then needs and s matched to the Navier-Stokes mu (solved on a velocity quadrature).
  Derivation: docs/physics.md, "The kinetic response".
* Dense gas (pressure="enskog"): the collisional transfer acts as a mean force -grad U_c with
  n0 U_c = p_c1, the collisional pressure's linear response with the Enskog contact kernels: the
  pair term (both grains' densities and temperatures, a distance sigma apart) carries the contact
  form factor S(k sigma), the contact value chi evaluated at the pair's midpoint S(k sigma/2)
  (`contact_form_factor`); with transport="enskog" the kinetic rate is chi nu and the collisional
  parts of kappa and mu enter as a local collisional heat flux. This is the Enskog theory's
  structure (a mean-field c(r) = -chi Theta(sigma - r)), not the exact hard-sphere S(k).

Every function takes per-unit-W_k quantities in the gas's own units (m, sigma, T).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import erfcx, gammaln, genlaguerre, j1

from ..errors import GrainflowInputError
from ..validation import choice, finite, integer, numbers, positive

CLOSURES = ("kinetic", "navier-stokes")
RELAXATIONS = ("kappa", "eta", "hard-sphere")


@dataclass(frozen=True)
class ElasticGas:
    """Elastic hard disks (dim=2) or spheres (dim=3) at rest: the equilibrium control of the
    response (no energy source, a Maxwellian, T fixed by the initial energy). pressure="ideal" or
    "enskog" (Henderson / Carnahan-Starling contact value, as `DeltaModel`)."""

    density: float
    temperature: float = 1.0
    dim: int = 2
    mass: float = 1.0
    diameter: float = 1.0
    pressure: str = "ideal"
    transport: str = "dilute"

    def __post_init__(self):
        from .kinetics import _dimension

        positive("density", self.density)
        positive("temperature", self.temperature)
        positive("mass", self.mass)
        positive("diameter", self.diameter)
        _dimension(self.dim)
        choice("pressure", self.pressure, ("ideal", "enskog"))
        choice("transport", self.transport, ("dilute", "enskog"))


@dataclass(frozen=True)
class Response:
    """The first-order response of the homogeneous driven gas to W = W_k cos(k x), per unit
    W_k, at the wavenumbers k (`response`).

    n1, T1: density and temperature amplitudes of the closure `closure`; q: the heat flux's sin(k x)
    amplitude (Navier-Stokes: k (kappa0 T1 + mu0 n1), Eq. heatfull; kinetic: the model's own moment
    plus the collisional part). stress_anisotropy: P_xx1 - P_yy1 of the kinetic stress (zero in the
    Navier-Stokes gas at rest). n1_free_streaming, T1_free_streaming: the collisionless limit. Free
    streaming in a static W keeps f a function of the energy, f = F(v^2/2 + W) with F the
    homogeneous state's distribution, so f1 = W dF/d(v^2/2); for the first-Sonine F = F_M (1 + a2
    S2) its moments give n1 = -(n0/T0)(1 + a2) and T1 = a2 ("velocity filtration"; docs/physics.md).
    Both limits are the ideal gas's."""

    k: np.ndarray
    n1: np.ndarray
    T1: np.ndarray
    q: np.ndarray
    n1_free_streaming: float
    T1_free_streaming: float
    gas: object
    closure: str = "navier-stokes"
    stress_anisotropy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    relaxation: str | None = None
    #: the collisional-transfer part of q (the Enskog kappa and mu beyond their kinetic 1/chi
    #: parts; zero for dilute transport): q - q_collisional is the streaming heat flux
    q_collisional: np.ndarray = field(default_factory=lambda: np.zeros(0))


def response(k, gas, *, closure: str = "kinetic", relaxation: str = "kappa", sonine=None) -> Response:
    """The first-order response of `gas` (a `DeltaModel` or an `ElasticGas`) to one mode of W at
    wavenumbers `k` (module docstring; Eqs. rhobvp, rhodef, heatfull and the hydrostatic balance for
    closure="navier-stokes", the BGK model solved exactly in k for closure="kinetic").

    sonine: the kinetic model's higher Sonine coefficients {p: a_p} (p >= 3; e.g. measured in MD,
    `experiments.homogeneous.velocity_distribution`) beside the gas's a2: its reference distribution is
    then F_M (1 + a2 S2 + sum_p a_p S_p). They change neither the Navier-Stokes limit (kappa and mu
    need only <c^4>) nor a2; they change the kinetic regime and the free-streaming limit (in 2D,
    T1 = F(0)/F_M(0) - 1 = a2 + a3 + a4 + ...)."""
    from .kinetics import DeltaModel

    if not isinstance(gas, DeltaModel | ElasticGas):
        raise GrainflowInputError(f"gas must be a DeltaModel or an ElasticGas, got {type(gas).__name__}")
    closure = choice("closure", closure, CLOSURES + ("ns",))
    closure = "navier-stokes" if closure == "ns" else closure
    relaxation = choice("relaxation", relaxation, RELAXATIONS)
    k = numbers("k", k)
    if np.any(k < 0):
        raise GrainflowInputError("k must be non-negative (a wavenumber)")
    sonine = _sonine_input(sonine)
    if sonine and closure == "navier-stokes":
        raise GrainflowInputError("sonine= is the kinetic closure's input: the Navier-Stokes gas has a2 only")
    if closure == "kinetic" and (getattr(gas, "mu_override", None) is not None
                                 or getattr(gas, "kappa_override", None) is not None):
        raise GrainflowInputError("a gas with mu= or kappa= given (measured transport) has a Navier-Stokes response "
                                  "only: the kinetic closure derives its own mu and kappa from its F and rate; "
                                  "use closure='navier-stokes'")
    model = _KineticGas.of(gas, relaxation, sonine)
    n_fs, T_fs = model.free_streaming()
    if closure == "navier-stokes":
        if isinstance(gas, ElasticGas):
            n1 = -gas.density / model.p_n * np.ones_like(k)
            return Response(k=k, n1=n1, T1=np.zeros_like(k), q=np.zeros_like(k), gas=gas, n1_free_streaming=n_fs,
                            T1_free_streaming=T_fs)
        s = gas.reference_state()
        n1 = -(s.gamma / (1 + s.xi**2 * k**2) + s.rho_shift)  # Eqs. (rhobvp), (rhodef)
        T1 = -(s.n0 + s.p_n * n1) / s.p_T  # the first-order hydrostatic balance
        q = k * (s.kappa0 * T1 + s.mu0 * n1)  # Eq. (heatfull): q = -kappa grad T - mu grad n
        return Response(k=k, n1=n1, T1=T1, q=q, gas=gas, stress_anisotropy=np.zeros_like(k), n1_free_streaming=n_fs,
                        T1_free_streaming=T_fs, q_collisional=k * (model.kappa_c * T1 + model.mu_c * n1))
    # k = 0 exactly is the local limit (singular in the solver, reached continuously by it):
    # T1 = 0 and the barometric n1 = -n0/p_n of the full equation of state
    n1, T1, q, anisotropy = (np.zeros_like(k) for _ in range(4))
    n1[k == 0] = -gas.density / model.p_n
    if np.any(k > 0):
        n1[k > 0], T1[k > 0], q[k > 0], anisotropy[k > 0] = model.solve(k[k > 0])
    return Response(k=k, n1=n1, T1=T1, q=q, gas=gas, closure="kinetic", stress_anisotropy=anisotropy,
                    relaxation=relaxation, n1_free_streaming=n_fs, T1_free_streaming=T_fs,
                    q_collisional=k * (model.kappa_c * T1 + model.mu_c * n1))


def on_cells(k, cell_size: float, respond, *, harmonics: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """The response (n1, T1 per unit W_k) as the MD engine realises and measures it: W constant on
    each cell of width h = `cell_size` (its value at the cell centre: a staircase, with harmonics
    at q_m = k + 2 pi m/h of amplitude sinc(q_m h/2)), and n, T averaged over the cells (another
    sinc(q_m h/2)), the cells' cosine coefficient at k:

        n1_cells(k) = sum_m sinc^2(q_m h/2) n1(|q_m|)

    (the weights sum to 1: an ideal gas's barometric response is unchanged). A dense gas answers
    the harmonics at q ~ 2 pi/h with its S(q) ~ 1 rather than S(k) < 1, so |n1_cells| exceeds
    |n1(k)|: +7 % in the 3D n = 0.2 gas at k sigma = 0.79 with h = sigma. `respond(q)` returns (n1,
    T1) arrays at the wavenumbers q (e.g. from `response`); the weight of |m| > harmonics goes to
    the last harmonic's value."""
    h = positive("cell_size", cell_size)
    k = numbers("k", k)
    m = np.arange(-harmonics, harmonics + 1)
    out_n, out_T = np.empty_like(k), np.empty_like(k)
    for i, kk in enumerate(k):
        q = np.abs(kk + 2 * math.pi * m / h)
        weight = np.sinc(q * h / (2 * math.pi)) ** 2  # numpy's sinc(x) = sin(pi x)/(pi x)
        n1, T1 = (np.asarray(a, dtype=float) for a in respond(q))
        far = np.argmax(q)
        rest = 1.0 - weight.sum()
        out_n[i] = np.sum(weight * n1) + rest * n1[far]
        out_T[i] = np.sum(weight * T1) + rest * T1[far]
    return out_n, out_T


def thermal_response(r: Response) -> Response:
    """The response `r` net of the equilibrium static structure: n1(k) - [n1_eq(k) - n1_eq(0)], n1_eq
    the kinetic response of the elastic gas at the same density, temperature, dimension and
    equation of state (`ElasticGas`). In a dense gas the Enskog contact structure makes n1 depend
    on k in equilibrium too, where the nonlocal collisional stress balances it and nothing flows;
    a flow theory built on a local equation of state (Eqs. rhobvp - ukin) must be fed only the
    part of n1's k-dependence that the driving makes, this one. A dilute gas is unchanged."""
    from .kinetics import DeltaModel

    gas = r.gas
    if not isinstance(gas, DeltaModel | ElasticGas):
        raise GrainflowInputError("thermal_response needs a Response of a DeltaModel or an ElasticGas")
    T0 = gas.temperature if isinstance(gas, ElasticGas) else gas.steady_temperature
    elastic = ElasticGas(gas.density, T0, dim=gas.dim, mass=gas.mass, diameter=gas.diameter, pressure=gas.pressure,
                         transport=gas.transport)
    eq = response(np.concatenate([[0.0], r.k]), elastic)
    from dataclasses import replace

    return replace(r, n1=r.n1 - (eq.n1[1:] - eq.n1[0]))


def _sonine_input(sonine) -> dict[int, float]:
    if sonine is None:
        return {}
    if not isinstance(sonine, dict):
        raise GrainflowInputError(f"sonine must be a mapping {{p: a_p}} with p >= 3, got {type(sonine).__name__}")
    out = {}
    for p, a in sonine.items():
        p = integer("sonine order", p, minimum=3)
        if p > 8:
            raise GrainflowInputError(f"sonine order {p}: orders 3 to 8 are supported")
        out[p] = finite(f"sonine a_{p}", a)
        if abs(out[p]) >= 1:
            raise GrainflowInputError(f"sonine a_{p} = {a}: a Sonine coefficient of a near-Maxwellian gas is |a_p| << 1")
    return out


def contact_form_factor(x, dim: int):
    """The Enskog contact kernel's form factor S(x) = <cos^2 th sin(x cos th)/(x cos th)> /
    <cos^2 th> over contact directions: 2 J1(x)/x for disks, 3 (sin x - x cos x)/x^3 for spheres
    (the Fourier transform of the contact disk / ball, normalised to S(0) = 1; x = k sigma)."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    if dim == 2:
        exact = 2 * j1(xs) / xs
        series = 1 - x**2 / 8 + x**4 / 192
    else:
        exact = 3 * (np.sin(xs) - xs * np.cos(xs)) / xs**3
        series = 1 - x**2 / 10 + x**4 / 280
    return np.where(small, series, exact)


# --- the kinetic model ------------------------------------------------------------------------

def _lorentz_moments(b: np.ndarray, n_max: int) -> np.ndarray:
    """K_n(b) = pi^(-1/2) int exp(-x^2) x^(2n) / (1 + b^2 x^2) dx for n = 0..n_max (rows) and the
    b of the array (columns): Gauss-Hermite where the poles x = +-i/b lie far from the real axis
    (b < 1), else K_0 = sqrt(pi) erfcx(1/b)/b and the upward recurrence K_(n+1) = (G_n - K_n)/b^2,
    G_n = Gamma(n + 1/2)/sqrt(pi) (stable for b >= 1)."""
    b = np.asarray(b, dtype=float)
    out = np.empty((n_max + 1, b.size))
    x, w = np.polynomial.hermite.hermgauss(160)
    w = w / math.sqrt(math.pi)
    low = b < 1.0
    if low.any():
        denom = 1.0 + np.outer(b[low] ** 2, x**2)  # (b, nodes)
        for n in range(n_max + 1):
            out[n, low] = (w * x ** (2 * n) / denom).sum(axis=1)
    high = ~low
    if high.any():
        bh = b[high]
        kn = math.sqrt(math.pi) * erfcx(1.0 / bh) / bh
        for n in range(n_max + 1):
            out[n, high] = kn
            g = math.exp(gammaln(n + 0.5)) / math.sqrt(math.pi)
            kn = (g - kn) / bh**2
    return out


class _Poly:
    """A polynomial in (c_x^2, c_perp^2): coefficient c[i, j] of c_x^(2i) c_perp^(2j)."""

    def __init__(self, c):
        self.c = np.atleast_2d(np.asarray(c, dtype=float))

    def __add__(self, other):
        other = other if isinstance(other, _Poly) else _Poly([[other]])
        shape = np.maximum(self.c.shape, other.c.shape)
        out = np.zeros(shape)
        out[: self.c.shape[0], : self.c.shape[1]] += self.c
        out[: other.c.shape[0], : other.c.shape[1]] += other.c
        return _Poly(out)

    __radd__ = __add__

    def __mul__(self, other):
        if not isinstance(other, _Poly):
            return _Poly(self.c * float(other))
        a, b = self.c, other.c
        out = np.zeros((a.shape[0] + b.shape[0] - 1, a.shape[1] + b.shape[1] - 1))
        for i, j in zip(*np.nonzero(a), strict=True):
            out[i: i + b.shape[0], j: j + b.shape[1]] += a[i, j] * b
        return _Poly(out)

    __rmul__ = __mul__

    def __sub__(self, other):
        return self + (-1.0) * other

    def __rsub__(self, other):
        return (-1.0) * self + other


C2 = _Poly([[0.0, 1.0], [1.0, 0.0]])  # c^2 = c_x^2 + c_perp^2


def _of_c2(coefficients) -> _Poly:
    """The polynomial sum_n coefficients[n] (c^2)^n."""
    out, power = _Poly([[0.0]]), _Poly([[1.0]])
    for c in coefficients:
        out = out + float(c) * power
        power = power * C2
    return out


def sonine_polynomial(p: int, dim: int):
    """S_p(x) = L_p^(D/2 - 1)(x), the generalised Laguerre polynomial (S_2 = x^2/2 - (D+2) x/2 +
    D (D+2)/8), as ascending coefficients; a_p = <S_p(c^2)> p! Gamma(D/2)/Gamma(p + D/2) (`sonine_coefficient`)."""
    return genlaguerre(p, dim / 2 - 1).coef[::-1]


def sonine_coefficient(c2, p: int, dim: int) -> float:
    """The Sonine coefficient a_p of the reduced squared speeds c^2 = m v^2/(2T) (samples): the
    projection <S_p(c^2)>/<S_p^2>_M of the distribution on S_p."""
    alpha = dim / 2 - 1
    norm = math.exp(gammaln(p + alpha + 1) - gammaln(alpha + 1) - gammaln(p + 1))
    return float(np.mean(np.polynomial.polynomial.polyval(np.asarray(c2, dtype=float), sonine_polynomial(p, dim))) / norm)


def _shape_polys(dim: int, coefficients: dict[int, float], X: float):
    """P_n = Phi/F_M, P_W = T0 dPhi/d(eps)/F_M and P_T = T0 dPhi/dT/F_M of the reference
    Phi = F_M (1 + sum_p a_p S_p(c^2)), a_2's slope along the normal solution X = T da2/dT."""
    P_n, Sp_sum, S2 = _Poly([[1.0]]), _Poly([[0.0]]), _of_c2(sonine_polynomial(2, dim))
    for p, a in coefficients.items():
        coef = sonine_polynomial(p, dim)
        P_n = P_n + a * _of_c2(coef)
        Sp_sum = Sp_sum + a * _of_c2(np.polynomial.polynomial.polyder(coef))
    P_W = -1.0 * P_n + Sp_sum
    P_T = (C2 - dim / 2) * P_n - C2 * Sp_sum + X * S2
    return P_n, P_W, P_T


def _maxwellian_moment(P: _Poly, dim: int) -> float:
    """int F_M P d^D c (<c_x^(2i)> = Gamma(i + 1/2)/Gamma(1/2), <c_perp^(2j)> = Gamma(j + (D-1)/2)/Gamma((D-1)/2))."""
    total = 0.0
    for i, j in zip(*np.nonzero(P.c), strict=True):
        total += P.c[i, j] * math.exp(gammaln(i + 0.5) - gammaln(0.5) + gammaln(j + (dim - 1) / 2)
                                      - gammaln((dim - 1) / 2))
    return total


@dataclass(frozen=True)
class _KineticGas:
    """The numbers the kinetic model of a gas needs (module docstring), in the gas's units."""

    dim: int
    n0: float
    T0: float
    mass: float
    diameter: float
    a2: float
    X: float
    nu: float  # BGK relaxation rate (hard-sphere: the scale s of nu(v) = s g(c))
    zeta_T: float  # T0 d zeta/dT at fixed a2
    zeta_a2: float  # d zeta/d a2
    kappa_c: float  # collisional heat conductivity
    mu_c: float
    phi: float
    chi: float
    chi_prime: float  # d chi/d phi
    h: float  # p_c = n phi chi h(T)
    h_T: float  # dh/dT
    kappa_ns: float  # the Navier-Stokes kappa0, mu0 of the model (for the checks)
    mu_ns: float
    coefficients: dict  # Sonine coefficients {p: a_p} of the reference distribution, a_2 included
    speed_dependent: bool = False  # nu(v) = nu g(c)/g_kappa: the hard-sphere collision frequency

    def free_streaming(self) -> tuple[float, float]:
        """(n1, T1) per unit W_k of free streaming, f1 = W n0 dPhi/d(eps): n1 = (n0/T0) <P_W>,
        T1 = (2/D) <c^2 P_W> - T0 n1/n0 (2D: n1 = -(n0/T0) F(0)/F_M(0), T1 = F(0)/F_M(0) - 1;
        first Sonine in any D: -(n0/T0)(1 + a2) and a2)."""
        _, P_W, _ = _shape_polys(self.dim, self.coefficients, self.X)
        n1 = self.n0 / self.T0 * _maxwellian_moment(P_W, self.dim)
        return float(n1), float(2 / self.dim * _maxwellian_moment(C2 * P_W, self.dim) - self.T0 * n1 / self.n0)

    @classmethod
    def of(cls, gas, relaxation: str, sonine: dict | None = None) -> _KineticGas:
        from .kinetics import COLLISION_INTEGRALS, contact_value, enskog_factors, packing_fraction

        D, m, sigma, n0 = gas.dim, gas.mass, gas.diameter, gas.density
        phi = float(packing_fraction(n0, sigma, D))
        enskog_p = gas.pressure == "enskog"
        enskog_t = gas.transport == "enskog"
        chi = float(contact_value(phi, D)) if (enskog_p or enskog_t) else 1.0
        eps = 1e-6
        chi_prime = float(contact_value(phi + eps, D) - contact_value(phi - eps, D)) / (2 * eps)
        if isinstance(gas, ElasticGas):
            T0, alpha, delta, a2, X = gas.temperature, 1.0, 0.0, 0.0, 0.0
            v0 = math.sqrt(2 * T0 / m)
            rate = n0 * sigma ** (D - 1) * v0
            nu_star = COLLISION_INTEGRALS[D].nu_eta(1.0, 0.0, 0.0) if relaxation == "eta" else \
                COLLISION_INTEGRALS[D].nu_kappa(1.0, 0.0, 0.0)
            nu = chi * rate * nu_star
            zeta_T = zeta_a2 = 0.0
            kappa_dil = (D + 2) / 2 * n0 * T0 / m / (rate * COLLISION_INTEGRALS[D].nu_kappa(1.0, 0.0, 0.0))
            mu_dil = 0.0
        else:
            T0, alpha, delta, a2, X = gas.steady_temperature, gas.alpha, gas.delta, gas.a2, gas.X
            ci, ds = COLLISION_INTEGRALS[D], gas.delta_star
            rate = gas._rate(n0, T0)
            nu_star = ci.nu_eta(alpha, ds, a2) if relaxation == "eta" else ci.nu_kappa(alpha, ds, a2)
            nu = chi * rate * nu_star if enskog_t else rate * nu_star
            c = chi if enskog_t else 1.0
            zeta_T = c * rate * (-0.5 * ds * ci.zeta_d_ds(alpha, ds, a2))
            zeta_a2 = c * rate * ci.zeta_d_a2(alpha, ds, a2)
            f = gas.enskog_factors
            kappa_dil, mu_dil = gas.kappa0 / f["kappa"], gas.mu0 / f["mu"]
        if enskog_t:
            # the Enskog kappa, mu minus their kinetic (1/chi) parts: the collisional transfer
            f = enskog_factors(n0, D, alpha, sigma)
            kappa_c, mu_c = kappa_dil * (f["kappa"] - 1 / chi), mu_dil * (f["mu"] - 1 / chi)
            kappa_ns, mu_ns = kappa_dil * f["kappa"], mu_dil * f["mu"]
        else:
            kappa_c = mu_c = 0.0
            kappa_ns, mu_ns = kappa_dil, mu_dil
        if enskog_p:
            k2 = 2.0 ** (D - 2)
            h = k2 * (1 + alpha) * T0 + 2 * k2 * delta * math.sqrt(m * T0 / math.pi)
            h_T = k2 * (1 + alpha) + k2 * delta * math.sqrt(m / (math.pi * T0))
        else:
            h = h_T = 0.0
        coefficients = {2: a2, **(sonine or {})}
        model = cls(dim=D, n0=n0, T0=T0, mass=m, diameter=sigma, a2=a2, X=X, nu=nu, zeta_T=zeta_T,
                    zeta_a2=zeta_a2, kappa_c=kappa_c, mu_c=mu_c, phi=phi, chi=chi, chi_prime=chi_prime, h=h,
                    h_T=h_T, kappa_ns=kappa_ns, mu_ns=mu_ns, coefficients=coefficients)
        if relaxation == "hard-sphere":
            model = model._speed_dependent()
        return model

    def _speed_dependent(self) -> _KineticGas:
        """The model with nu(v) = s g(c), s chosen so that its Navier-Stokes mu (the coefficient that
        drives the flow, from its own heat flux at k lambda = 1e-4) is the constant-rate model's;
        where mu vanishes (a Maxwellian reference) s makes the mean rate <g> s the constant rate."""
        from dataclasses import replace

        cx, cp, w = _velocity_quadrature(self.dim, 0.0)
        first = replace(self, nu=self.nu / float(np.sum(w * hard_sphere_rate(np.sqrt(cx**2 + cp**2), self.dim))),
                        speed_dependent=True)
        k = np.array([1e-4 * self.nu / math.sqrt(2 * self.T0 / self.mass)])
        n1, _, q, _ = self.solve(k)
        n1_s, _, q_s, _ = first.solve(k)
        mu, mu_s = q[0] / (k[0] * n1[0]), q_s[0] / (k[0] * n1_s[0])
        if abs(mu) < 1e-12 * self.T0 or abs(mu_s) < 1e-12 * self.T0:
            return first
        return replace(first, nu=first.nu * mu_s / mu)  # mu is proportional to 1/s

    @property
    def p_n(self) -> float:
        """dp/dn at fixed T: T0 + (2 phi chi + phi^2 chi') h."""
        return self.T0 + (2 * self.phi * self.chi + self.phi**2 * self.chi_prime) * self.h

    def _collisional_potential(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u_n, u_T): U_c/T0 = u_n n1/n0 + u_T T1/T0, the collisional pressure's response p_c1/(n0 T0)
        with the contact kernels (module docstring)."""
        D = self.dim
        x1, x2 = contact_form_factor(k * self.diameter, D), contact_form_factor(k * self.diameter / 2, D)
        u_n = (2 * self.phi * self.chi * x1 + self.phi**2 * self.chi_prime * x2) * self.h / self.T0
        return u_n, self.phi * self.chi * self.h_T * x1

    def solve(self, k: np.ndarray):
        """(n1, T1, q, P_xx1 - P_yy1) per unit W_k at the wavenumbers k: the 4 x 4 linear system of
        the model's moments (docs/physics.md): momentum balance P_xx1 = -n0 (W + U_c), the energy
        balance, the definitions of T1 and of the local a2. A speed-dependent rate goes to
        `_solve_speed_dependent`."""
        if self.speed_dependent:
            return self._solve_speed_dependent(k)
        D, n0, T0, a2, X = self.dim, self.n0, self.T0, self.a2, self.X
        P_n, P_W, P_T = _shape_polys(D, self.coefficients, X)
        c2 = C2
        cx2, c4 = _Poly([[0.0], [1.0]]), c2 * c2
        v0 = math.sqrt(2 * T0 / self.mass)
        b = k * v0 / self.nu
        n_max = max(P.c.shape[0] + P.c.shape[1] for P in (P_n, P_W, P_T)) + 3
        K = _lorentz_moments(b, n_max + 1)
        perp = np.array([math.exp(gammaln(j + (D - 1) / 2) - gammaln((D - 1) / 2)) for j in range(n_max + 2)])

        def A(psi: _Poly, P: _Poly) -> np.ndarray:
            """int F_M psi P (1 - R) d^D c, R = 1/(1 + b^2 c_x^2), for every b."""
            c = (psi * P).c
            total = np.zeros_like(b)
            for i, j in zip(*np.nonzero(c), strict=True):
                total += c[i, j] * perp[j] * b**2 * K[i + 1]
            return total

        moments = {name: (A(psi, P_W), A(psi, P_n), A(psi, P_T)) for name, psi in
                   (("x", cx2), ("e", c2), ("4", c4))}
        u_n, u_T = self._collisional_potential(k)
        # unknowns y = (y_n, y_T, y_r, y_a) = (n1/n0, T1/T0, T_ref1/T0, a2_1); w = W_eff/T0 =
        # 1/T0 + u_n y_n + u_T y_T; A_psi[D'] = w A_W - y_n A_n - y_r A_T
        nk = k.size
        M = np.zeros((nk, 4, 4))
        rhs = np.zeros((nk, 4))

        def a_row(name):
            aW, an, aT = moments[name]
            row = np.zeros((nk, 4))
            row[:, 0] = aW * u_n - an
            row[:, 1] = aW * u_T
            row[:, 2] = -aT
            return row, aW / T0  # coefficients of y, constant part

        ax, ax0 = a_row("x")
        ae, ae0 = a_row("e")
        a4, a40 = a_row("4")
        # (1) momentum: y_n + y_r + 2 A_x + w = 0
        M[:, 0, 0], M[:, 0, 2] = 1.0, 1.0
        M[:, 0] += 2 * ax
        M[:, 0, 0] += u_n
        M[:, 0, 1] += u_T
        rhs[:, 0] = -(2 * ax0 + 1 / T0)
        # (2) temperature: y_T - y_r - (2/D) A_e = 0
        M[:, 1, 1], M[:, 1, 2] = 1.0, -1.0
        M[:, 1] -= 2 / D * ae
        rhs[:, 1] = 2 / D * ae0
        # (3) energy balance: nu (y_T - y_r) = zeta_T y_T + zeta_a2 y_a + (2 k^2/(D n0 T0)) (kappa_c T0 y_T
        #     + mu_c n0 y_n)
        g = 2 * k**2 / (D * n0 * T0)
        M[:, 2, 0] = -g * self.mu_c * n0
        M[:, 2, 1] = self.nu - self.zeta_T - g * self.kappa_c * T0
        M[:, 2, 2] = -self.nu
        M[:, 2, 3] = -self.zeta_a2
        # (4) local a2: (D (D+2)/4) [2 (1 + a2)(y_T - y_r) + y_a - X y_r] - A_4 = 0
        c = D * (D + 2) / 4
        M[:, 3, 1] = 2 * c * (1 + a2)
        M[:, 3, 2] = -2 * c * (1 + a2) - c * X
        M[:, 3, 3] = c
        M[:, 3] -= a4
        rhs[:, 3] = a40
        y = np.linalg.solve(M, rhs[..., None])[..., 0]
        y_n, y_T, y_r = y[:, 0], y[:, 1], y[:, 2]
        w = 1 / T0 + u_n * y_n + u_T * y_T
        aW, an, aT = moments["e"]
        A_e = w * aW - y_n * an - y_r * aT
        with np.errstate(divide="ignore", invalid="ignore"):
            q_kin = np.where(k > 0, -(self.nu / np.where(k > 0, k, 1.0)) * n0 * T0 * A_e, 0.0)
        q = q_kin + k * (self.kappa_c * T0 * y_T + self.mu_c * n0 * y_n)
        # kinetic stress: P_xx1 = -n0 W_eff, trace D (nT)_1 = D (n0 T1 + T0 n1)
        pxx = -n0 * w * T0
        ptrace = D * n0 * T0 * (y_T + y_n)
        anisotropy = pxx - (ptrace - pxx) / (D - 1)
        return n0 * y_n, T0 * y_T, q, anisotropy



    def _solve_speed_dependent(self, k: np.ndarray):
        """The model with nu(v) = nu g(c) (g: `hard_sphere_rate`), on a velocity quadrature. A speed-
        dependent rate conserves momentum only with a drifting reference, f_ref1 = n_r1 Phi + n0 T_r1
        dPhi/dT - n0 u_r m v_x dPhi/d(eps) (u_r is fixed by int nu v_x (f1 - f_ref1) = 0). The even part
        of f1 - f_ref1 is then (1 - R) D + delta n0 F_M P_W b c_x^2 g/(g^2 + b^2 c_x^2), with R = g^2/(g^2 +
        b^2 c_x^2), b = k v0/nu, D = W_eff n0 dPhi/d(eps) - f_ref1 (even part), delta = u_r's amplitude in
        units of T0/(m v0). Unknowns (n_r1/n0, T_r1/T0, n1/n0, T1/T0, a2_1, delta) from: the rate-weighted
        mass conservation int nu (f1 - f_ref1) = 0, n1 = int f1, T1 from int eps f1, a2_1 from int c^4 f1,
        the energy balance int nu eps (f1 - f_ref1) = (D/2) n0 T0 zeta1 + k^2 (kappa_c T1 + mu_c n1), and
        momentum conservation. With g = 1, delta = 0 and it is the constant-rate model (a test)."""
        u_n, u_T = self._collisional_potential(k)
        g_ = 2 * k**2 / (self.dim * self.n0 * self.T0)
        out = np.zeros((4, k.size))
        for i, kk in enumerate(k):
            out[:, i] = self._speed_dependent_at(float(kk), float(u_n[i]), float(u_T[i]), float(g_[i]))
        return out[0], out[1], out[2], out[3]

    def _speed_dependent_at(self, kk: float, u_n: float, u_T: float, g_: float) -> tuple[float, float, float, float]:
        """One wavenumber of `_solve_speed_dependent`: (n1, T1, q, P_xx1 - P_yy1)."""
        D, n0, T0, a2, X = self.dim, self.n0, self.T0, self.a2, self.X
        P_n, P_W, P_T = _shape_polys(D, self.coefficients, X)
        v0 = math.sqrt(2 * T0 / self.mass)
        c = D * (D + 2) / 4
        b = kk * v0 / self.nu
        cx, cp, w = _velocity_quadrature(D, b)
        c2 = cx**2 + cp**2
        g = hard_sphere_rate(np.sqrt(c2), D)
        denom = g**2 + (b * cx) ** 2
        one_minus_R, R = (b * cx) ** 2 / denom, g**2 / denom
        drift = b * cx**2 * g / denom  # the drift's even part per unit delta, over n0 F_M P_W
        pW, pn, pT = (_evaluate(P, cx, cp) for P in (P_W, P_n, P_T))

        def moments(weight, kernel):
            return tuple(float(np.sum(w * weight * kernel * P)) for P in (pW, pn, pT))

        weights = {"m": g, "1": 1.0, "e": c2, "4": c2**2, "ne": g * c2}
        rows = {name: moments(weight, one_minus_R) for name, weight in weights.items()}
        drifts = {name: float(np.sum(w * weight * drift * pW)) for name, weight in weights.items()}
        # unknowns: y = (y_r, t_r, y_n, y_T, y_a, delta)
        M = np.zeros((6, 6))
        rhs = np.zeros(6)

        def add(row, name, factor, table=rows, with_drift=True):
            """factor x (A_psi[D'] + delta B_psi), A_psi[D'] = w_eff A_W - y_r A_n - t_r A_T and
            w_eff = 1/T0 + u_n y_n + u_T y_T."""
            aW, an, aT = table[name]
            M[row, 0] += -factor * an
            M[row, 1] += -factor * aT
            M[row, 2] += factor * aW * u_n
            M[row, 3] += factor * aW * u_T
            rhs[row] -= factor * aW / T0
            if with_drift:
                M[row, 5] += factor * drifts[name]

        add(0, "m", 1.0)  # int nu (f1 - f_ref1) = 0
        M[1, 2], M[1, 0] = 1.0, -1.0  # y_n - y_r - A_1 = 0
        add(1, "1", -1.0)
        # (D/2)(y_T + y_n) = (D/2)(t_r + y_r) + A_e
        M[2, 3], M[2, 2], M[2, 1], M[2, 0] = D / 2, D / 2, -D / 2, -D / 2
        add(2, "e", -1.0)
        # c [y_n (1 + a2) + 2 y_T (1 + a2) + y_a] = c [y_r (1 + a2) + 2 t_r (1 + a2) + X t_r] + A_4
        M[3, 2], M[3, 3], M[3, 4] = c * (1 + a2), 2 * c * (1 + a2), c
        M[3, 0], M[3, 1] = -c * (1 + a2), -2 * c * (1 + a2) - c * X
        add(3, "4", -1.0)
        # nu A_ne = (D/2) [zeta_T y_T + zeta_a2 y_a] + (D/2) g_ (kappa_c T0 y_T + mu_c n0 y_n)
        add(4, "ne", self.nu)
        M[4, 3] -= D / 2 * (self.zeta_T + g_ * self.kappa_c * T0)
        M[4, 4] -= D / 2 * self.zeta_a2
        M[4, 2] -= D / 2 * g_ * self.mu_c * n0
        # momentum: int F_M c_x^2 R D' = delta b int F_M g c_x^4 P_W/(g^2 + b^2 c_x^2)
        add(5, "x", 1.0, table={"x": moments(cx**2, R)}, with_drift=False)
        M[5, 5] -= b * float(np.sum(w * g * cx**4 * pW / denom))
        scale = np.abs(M).max(axis=1, keepdims=True)
        y = np.linalg.solve(M / scale, rhs / scale[:, 0])
        y_r, t_r, y_n, y_T, _, delta = y
        w_eff = 1 / T0 + u_n * y_n + u_T * y_T
        aW, an, aT = rows["ne"]
        A_ne = w_eff * aW - y_r * an - t_r * aT
        # the heat flux's sin(k x) amplitude: the odd part of f1 (module docstring of this method)
        drift_flux = float(np.sum(w * c2 * cx**2 * R * pW))
        q_kin = (-(self.nu / kk) * n0 * T0 * A_ne - delta * T0 * v0 * n0 * drift_flux) if kk > 0 else 0.0
        q = q_kin + kk * (self.kappa_c * T0 * y_T + self.mu_c * n0 * y_n)
        pxx = -n0 * w_eff * T0
        ptrace = D * n0 * T0 * (y_T + y_n)
        return n0 * y_n, T0 * y_T, q, pxx - (ptrace - pxx) / (D - 1)


def hard_sphere_rate(c, dim: int):
    """g(c) = <|c - c'|> over a Maxwellian c' (reduced speeds, weight exp(-c'^2)): up to a constant, the
    collision frequency of a hard disk (sphere) of reduced speed c (3D: (c + 1/(2c)) erf(c) + exp(-c^2)/sqrt(pi);
    2D: (sqrt(pi)/2) exp(-c^2/2) [(1 + c^2) I0(c^2/2) + c^2 I1(c^2/2)]); g(0) = <|c'|>, g ~ c at large c."""
    from scipy.special import erf, i0e, i1e

    c = np.asarray(c, dtype=float)
    if dim == 2:
        x = c * c / 2
        return math.sqrt(math.pi) / 2 * ((1 + c * c) * i0e(x) + c * c * i1e(x))
    small = c < 1e-6
    cs = np.where(small, 1.0, c)
    exact = (cs + 1 / (2 * cs)) * erf(cs) + np.exp(-cs * cs) / math.sqrt(math.pi)
    return np.where(small, 2 / math.sqrt(math.pi) * (1 + c * c / 3), exact)


def _velocity_quadrature(dim: int, b: float):
    """Nodes (c_x >= 0, c_perp) and weights of int F_M(c) (.) d^D c for integrands even in c_x: composite
    Gauss-Legendre in c_x on panels that shrink geometrically towards c_x = 0 down to the Lorentzian's
    width ~1/b, Gauss-Hermite (2D, c_perp on the line) or Gauss-Laguerre (3D, c_perp^2) across."""
    x, wx = np.polynomial.legendre.leggauss(10)
    first = min(0.5, 0.3 / max(b, 1e-12))
    breaks = np.concatenate([[0.0], np.geomspace(first, 7.0, 28)])
    cx = np.concatenate([(lo + hi) / 2 + (hi - lo) / 2 * x for lo, hi in zip(breaks[:-1], breaks[1:], strict=True)])
    wcx = np.concatenate([(hi - lo) / 2 * wx for lo, hi in zip(breaks[:-1], breaks[1:], strict=True)])
    wcx = 2 * wcx * np.exp(-cx * cx) / math.sqrt(math.pi)  # both signs of c_x
    if dim == 2:
        cp, wp = np.polynomial.hermite.hermgauss(48)
        wp = wp / math.sqrt(math.pi)
    else:
        s, wp = np.polynomial.laguerre.laggauss(40)
        cp = np.sqrt(s)
    CX, CP = np.meshgrid(cx, cp, indexing="ij")
    return CX.ravel(), CP.ravel(), np.outer(wcx, wp).ravel()


def _evaluate(P: _Poly, cx, cp):
    total = np.zeros_like(cx)
    for i, j in zip(*np.nonzero(P.c), strict=True):
        total = total + P.c[i, j] * cx ** (2 * i) * cp ** (2 * j)
    return total

"""Independent checks of the Delta-model kinetic theory (grainflow.kinetics)."""

import math

import numpy as np
import pytest
from scipy.special import gamma as Gamma

from grainflow.errors import GrainflowInputError
from grainflow.theory.kinetics import SQ2PI, SQPI2, CallableGasModel, DeltaModel, mu4_star, nu_eta_star, nu_kappa_star, zeta_star
from grainflow.theory.periodic import solve, two_mode_potential

PAPER = dict(alpha=0.85, delta=0.1643, density=0.028)


def S2(x):  # 2D Sonine polynomial
    return x * x / 2 - 2 * x + 1


@pytest.fixture(scope="module")
def collision_sample():
    """Monte Carlo pairs from a Maxwellian (v0 = 1) and random contact angles, fixed seed."""
    rng = np.random.default_rng(20261214)
    n = 1_000_000
    c1 = rng.standard_normal((n, 2)) * math.sqrt(0.5)
    c2 = rng.standard_normal((n, 2)) * math.sqrt(0.5)
    th = rng.uniform(0, 2 * np.pi, n)
    s = np.stack([np.cos(th), np.sin(th)], 1)
    gn = ((c1 - c2) * s).sum(1)
    weight = 2 * np.pi * np.clip(gn, 0, None)  # integral over the contact angle of Theta(g_n) g_n
    sonine = S2((c1**2).sum(1)) + S2((c2**2).sum(1))  # first order in a2 of f(c1) f(c2)
    return c1, c2, s, gn, weight, sonine


def collide(c1, c2, s, gn, alpha, ds):
    """The Delta-model rule with the corrected second line (v2' = v2 + ...)."""
    b = ((1 + alpha) / 2 * gn + ds)[:, None]
    return c1 - b * s, c2 + b * s


def mean_and_error(x):
    return x.mean(), x.std() / math.sqrt(x.size)


@pytest.mark.parametrize("alpha,ds", [(0.85, 0.12), (0.6, 0.35), (0.95, 0.05)])
def test_collision_integrals_against_monte_carlo(collision_sample, alpha, ds):
    c1, c2, s, gn, w, son = collision_sample
    v1, v2 = collide(c1, c2, s, gn, alpha, ds)
    # momentum is conserved exactly by the corrected rule
    assert np.abs((v1 + v2) - (c1 + c2)).max() < 1e-14
    sq = lambda v: (v**2).sum(1)  # noqa: E731
    dE = 0.5 * (sq(v1) + sq(v2) - sq(c1) - sq(c2))      # m = 1, energy per pair
    d4 = sq(v1) ** 2 + sq(v2) ** 2 - sq(c1) ** 2 - sq(c2) ** 2
    # zeta T = -(n sigma/2) <w dE>  with T = 1/2  ->  zeta* = -<w dE>
    for q, formula, scale in ((dE, zeta_star, -1.0), (d4, mu4_star, -0.5)):
        m0, e0 = mean_and_error(scale * q * w)
        m1, e1 = mean_and_error(scale * q * w * son)
        f0 = formula(alpha, ds, 0.0)
        f1 = formula(alpha, ds, 1.0) - f0
        assert abs(m0 - f0) < 4 * e0 + 1e-12, (formula.__name__, m0, f0, e0)
        assert abs(m1 - f1) < 4 * e1 + 1e-12, (formula.__name__, m1, f1, e1)


def pair_quadrature(nG=6, nphi=16, nr=48, nth=24, rmax=12.0):
    """Deterministic nodes/weights for < F(c1, c2, s) >: c1, c2 Maxwellian (v0 = 1)
    and the contact-angle integral of Theta(g.s) (g.s). In G = (c1+c2)/2 the rule is
    Gauss-Hermite (exact for the polynomials here), in the direction of g uniform
    (exact for trigonometric polynomials), in |g| and the contact angle
    Gauss-Legendre (spectrally accurate). Shares nothing with grainflow.kinetics."""
    xh, wh = np.polynomial.hermite_e.hermegauss(nG)
    xh, wh = 0.5 * xh, wh / math.sqrt(2 * math.pi)  # each G component ~ N(0, 1/4)
    Gx, Gy = np.meshgrid(xh, xh, indexing="ij")
    WG = np.outer(wh, wh).ravel()
    phi = 2 * np.pi * np.arange(nphi) / nphi
    xr, wr = np.polynomial.legendre.leggauss(nr)
    r, wr = (xr + 1) * rmax / 2, wr * rmax / 2
    wr = wr * r * np.exp(-r * r / 2)  # density of |g| in 2D (unit variance per component)
    xt, wt = np.polynomial.legendre.leggauss(nth)
    th, wt = xt * np.pi / 2, wt * np.pi / 2
    G = np.stack([Gx.ravel(), Gy.ravel()], 1)[:, None, None, None, :]
    gh = np.stack([np.cos(phi), np.sin(phi)], 1)[None, :, None, None, :]
    gp = np.stack([-np.sin(phi), np.cos(phi)], 1)[None, :, None, None, :]
    g = r[None, None, :, None, None] * gh
    s = np.cos(th)[None, None, None, :, None] * gh + np.sin(th)[None, None, None, :, None] * gp
    gn = r[None, None, :, None] * np.cos(th)[None, None, None, :]
    W = WG[:, None, None, None] / nphi * wr[None, None, :, None] * wt[None, None, None, :] * gn
    shape = np.broadcast_shapes((G + g).shape, s.shape)
    flat = lambda a: np.broadcast_to(a, shape).reshape(-1, 2)  # noqa: E731
    return (flat(G + g / 2), flat(G - g / 2), flat(s), np.broadcast_to(gn, shape[:-1]).ravel(),
            np.broadcast_to(W, shape[:-1]).ravel())


@pytest.mark.parametrize("alpha,ds", [(1.0, 0.0), (0.85, 0.12), (0.6, 0.35)])
def test_all_collision_integrals_by_exact_quadrature(alpha, ds):
    """zeta*, mu4*, nu_eta*, nu_kappa* to both orders in a2, to 1e-8. The transport
    frequencies are the first-Sonine Chapman-Enskog ones: f1 = f_M psi with
    psi = c_x c_y (shear) or c_x (c^2 - 2) (heat), the reference f0 = f_M (1 + a2 S2)
    in the other slot of the linearised operator."""
    c1, c2, s, gn, W = pair_quadrature()
    assert W.sum() == pytest.approx(SQ2PI, rel=1e-12)  # <2|g|> = sqrt(2 pi)
    sq = lambda c: (c**2).sum(1)  # noqa: E731
    s1, s2 = S2(sq(c1)), S2(sq(c2))
    v1, v2 = collide(c1, c2, s, gn, alpha, ds)
    dE = 0.5 * (sq(v1) + sq(v2) - sq(c1) - sq(c2))
    d4 = sq(v1) ** 2 + sq(v2) ** 2 - sq(c1) ** 2 - sq(c2) ** 2

    def check(formula, order0, order1):
        f0 = formula(alpha, ds, 0.0)
        assert order0 == pytest.approx(f0, rel=1e-8, abs=1e-10), formula.__name__
        assert order1 == pytest.approx(formula(alpha, ds, 1.0) - f0, rel=1e-8, abs=1e-10), formula.__name__

    check(zeta_star, -(W * dE).sum(), -(W * dE * (s1 + s2)).sum())
    check(mu4_star, -0.5 * (W * d4).sum(), -0.5 * (W * d4 * (s1 + s2)).sum())
    for psi, norm, formula in ((lambda c: c[:, 0] * c[:, 1], 0.25, nu_eta_star),
                               (lambda c: c[:, 0] * (sq(c) - 2), 1.0, nu_kappa_star)):
        dpsi = W * (psi(v1) - psi(c1))  # <psi^2>_Maxwell = norm
        check(formula, -((psi(c1) + psi(c2)) * dpsi).sum() / norm,
              -((s1 * psi(c2) + psi(c1) * s2) * dpsi).sum() / norm)


def test_X_is_the_slow_manifold_of_the_homogeneous_moment_dynamics():
    """The normal solution a2(T) is the slow eigen-direction of the homogeneous
    moment equations dT/dt = -zeta T, d a2/dt = n sigma v0 [4 zeta*(1 + a2) - mu4]/2
    linearised at the steady state: its slope d a2/d ln T must equal X."""
    for alpha in (0.3, 0.6, 0.85, 0.95):
        model = DeltaModel(alpha, 0.1643, 0.028)

        def rhs(y, alpha=alpha, model=model):
            v0 = math.sqrt(2 * math.exp(y[0]))
            z, mu = zeta_star(alpha, model.delta / v0, y[1]), mu4_star(alpha, model.delta / v0, y[1])
            return np.array([-v0 * z, v0 * (4 * z * (1 + y[1]) - mu) / 2])

        y0 = np.array([math.log(model.steady_temperature), model.a2])
        assert np.abs(rhs(y0)).max() < 1e-14  # a fixed point
        J = np.column_stack([(rhs(y0 + 1e-6 * e) - rhs(y0 - 1e-6 * e)) / 2e-6 for e in np.eye(2)])
        lam, V = np.linalg.eig(J)
        assert np.all(lam.real < 0)  # the homogeneous state attracts
        slow = int(np.argmin(np.abs(lam)))
        assert model.X == pytest.approx(V[1, slow] / V[0, slow], rel=1e-6)


def test_zeta_from_exact_relative_speed_moments():
    """dE depends on g_n only: integrate the contact angle and the Gaussian
    (with its first-Sonine correction) exactly, with Gamma functions."""
    def g_moment(k, a2):  # <g^k (1 + a2 S2(g^2/2)/2)>, g^2/2 ~ Exp(1) for v0 = 1
        plain = 2 ** (k / 2) * Gamma(1 + k / 2)
        sonine = 2 ** (k / 2) * (Gamma(3 + k / 2) / 2 - 2 * Gamma(2 + k / 2) + Gamma(1 + k / 2))
        return plain + a2 * sonine / 2
    for alpha, ds, a2 in [(0.85, 0.1, 0.0), (0.5, 0.4, -0.07), (0.95, 0.02, 0.2)]:
        angle = {1: 2.0, 2: math.pi / 2, 3: 4.0 / 3.0}  # int cos^j over the half circle
        exact = -(ds**2 * angle[1] * g_moment(1, a2) + alpha * ds * angle[2] * g_moment(2, a2)
                  - (1 - alpha**2) / 4 * angle[3] * g_moment(3, a2))
        assert zeta_star(alpha, ds, a2) == pytest.approx(exact, rel=1e-12)


def test_delta_zero_limit_gives_the_known_hcs_a2():
    """Delta = 0: the homogeneous cooling state obeys mu4 = 4 zeta*(1 + a2) (linear in a2);
    its solution must be van Noije & Ernst's 2D result."""
    for alpha in (0.3, 0.6, 0.85, 0.95):
        z0 = SQPI2 * (1 - alpha**2)
        A0 = mu4_star(alpha, 0.0, 0.0)
        A1 = mu4_star(alpha, 0.0, 1.0) - A0
        a2 = (4 * z0 - A0) / (A1 - 4 * z0 * (1 + 3 / 16))
        vne = 16 * (1 - alpha) * (1 - 2 * alpha**2) / (57 - 25 * alpha + 30 * alpha**2 * (1 - alpha))
        assert a2 == pytest.approx(vne, rel=1e-12)


def test_elastic_transport_coefficients():
    """alpha = 1, Delta = 0, a2 = 0: eta = sqrt(m T/pi)/(2 sigma), kappa = (2/sigma) sqrt(T/(pi m))."""
    T, m, sigma = 1.3, 1.0, 1.0
    v0 = math.sqrt(2 * T / m)
    eta = T / (sigma * v0 * nu_eta_star(1.0, 0.0, 0.0))
    kappa = (2 * T / m) / (sigma * v0 * nu_kappa_star(1.0, 0.0, 0.0))
    assert eta == pytest.approx(math.sqrt(m * T / math.pi) / (2 * sigma), rel=1e-14)
    assert kappa == pytest.approx(2 / sigma * math.sqrt(T / (math.pi * m)), rel=1e-14)


def test_maxwellian_closed_form_and_paper_temperature():
    for alpha, delta in [(0.85, 0.1643), (0.5, 0.3), (0.99, 0.01)]:
        m = DeltaModel(alpha, delta, 0.028, approximation="maxwellian")
        closed = (math.pi * delta**2 / (4 * (1 - alpha**2) ** 2)
                  * (alpha + math.sqrt(alpha**2 + 4 * (1 - alpha**2) / math.pi)) ** 2)
        assert m.steady_temperature == pytest.approx(closed, rel=1e-12)
        assert m.a2 == 0.0 and m.mu0 == 0.0 and m.gamma == 0.0  # no a2, no flow driving
    sonine = DeltaModel(**PAPER)
    # the paper: "the final overall asymptotic temperature remains close to 1"
    assert sonine.steady_temperature == pytest.approx(1.0, abs=2e-3)
    assert zeta_star(0.85, sonine.delta_star, sonine.a2) == pytest.approx(0.0, abs=1e-14)
    assert mu4_star(0.85, sonine.delta_star, sonine.a2) == pytest.approx(0.0, abs=1e-13)


def test_maxwellian_identity_kappa_eta():
    for alpha in (0.5, 0.85, 0.97):
        m = DeltaModel(alpha, 0.2, 0.05, approximation="maxwellian")
        T = m.steady_temperature
        eta_el = math.sqrt(T / math.pi) / 2
        kappa_el = 2 * math.sqrt(T / math.pi)
        assert m.kappa0 / kappa_el == pytest.approx(m.eta0 / eta_el, rel=1e-12)


def test_G_T_is_the_derivative_of_G_and_G_vanishes_at_steady_state():
    m = DeltaModel(**PAPER)
    T0, n0 = m.steady_temperature, m.density
    assert abs(m.G(n0, T0)) < 1e-16
    h = 1e-5 * T0
    numeric = (m.G(n0, T0 + h) - m.G(n0, T0 - h)) / (2 * h)
    assert m.G_T == pytest.approx(numeric, rel=1e-7)
    assert m.G_T > 0 and m.is_linearly_stable


def test_elastic_limit_xi_diverges_gamma_vanishes():
    """alpha -> 1 at fixed T_st (Delta -> 0): xi -> infinity, gamma -> 0."""
    xis, gammas = [], []
    for alpha in (0.9, 0.99, 0.999):
        ds = DeltaModel(alpha, 1.0, 0.03).delta_star        # Delta* depends on alpha only
        model = DeltaModel(alpha, ds * math.sqrt(2.0), 0.03)  # T_st = 1
        assert model.steady_temperature == pytest.approx(1.0, rel=1e-9)
        xis.append(model.xi)
        gammas.append(abs(model.gamma))
    assert xis[0] < xis[1] < xis[2] and xis[2] > 10 * xis[0]
    assert gammas[0] > gammas[1] > gammas[2] and gammas[2] < 0.05 * gammas[0]
    # xi ~ (1 - alpha)^(-1/2): G_T ~ (1 - alpha)
    slope = math.log(xis[2] / xis[1]) / math.log(10.0)
    assert slope == pytest.approx(0.5, abs=0.02)


def test_gamma_is_carried_by_a2():
    base = DeltaModel(**PAPER)
    s = base.reference_state()
    expected = -(s.n0 * s.p_T / s.p_n) * s.mu0 / s.heat_modulus  # G_n = 0 form of Eq. (gamma)
    assert base.gamma == pytest.approx(expected, rel=1e-9)
    flipped = DeltaModel(**PAPER, a2=-base.a2)
    assert np.sign(flipped.gamma) == -np.sign(base.gamma)


def test_reference_state_feeds_the_periodic_solver():
    model = DeltaModel(**PAPER)
    L = (120.0, 30.0)
    ds = solve(two_mode_potential(L, 2.0), L, shape=(32, 16), state=model.reference_state())
    assert ds.attrs["xi"] == pytest.approx(model.xi) and ds.attrs["gamma"] == pytest.approx(model.gamma)
    assert "n1" in ds and "T1" in ds and ds.attrs["u_kin"] > 0


def test_generic_reference_state_from_callables():
    model = DeltaModel(**PAPER, approximation="maxwellian")
    rs = CallableGasModel(p=model.p, G=model.G, eta=lambda n, T: model.eta0 * math.sqrt(T / model.steady_temperature),
                        kappa=lambda n, T: model.kappa0, mu=lambda n, T: 0.0, n0=PAPER["density"],
                        T_bracket=(0.1, 10.0))
    h = rs.homogeneous()
    assert h.T0 == pytest.approx(model.steady_temperature, rel=1e-10)
    assert h.G_T == pytest.approx(model.G_T, rel=1e-7)
    assert h.p_n == pytest.approx(model.p_n, rel=1e-9) and h.p_T == pytest.approx(model.p_T, rel=1e-9)


@pytest.mark.parametrize("kwargs,match", [
    (dict(alpha=0.0), "alpha must lie in"),
    (dict(alpha=1.2), "alpha must lie in"),
    (dict(delta=-0.1), "delta must be >= 0"),
    (dict(density=0.0), "density must be finite and positive"),
    (dict(density=1.2), "beyond close packing"),
    (dict(delta=0.0), "no homogeneous steady state"),
    (dict(alpha=1.0), "no homogeneous steady state"),
    (dict(approximation="grad"), "approximation"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(GrainflowInputError, match=match):
        DeltaModel(**{**PAPER, **kwargs})


def test_enskog_pressure_option():
    dilute = DeltaModel(0.85, 0.1643, 1e-5, pressure="enskog")
    assert dilute.p_n == pytest.approx(dilute.steady_temperature, rel=1e-4)
    assert dilute.p_T == pytest.approx(dilute.density, rel=1e-4)
    dense = DeltaModel(0.85, 0.1643, 0.5, pressure="enskog")
    n, T, phi = 0.5, dense.steady_temperature, math.pi * 0.5 / 4
    chi = (1 - 7 * phi / 16) / (1 - phi) ** 2
    assert dense.p(n, T) == pytest.approx(n * T * (1 + 1.85 * phi * chi)
                                          + 2 * n * phi * chi * 0.1643 * math.sqrt(T / math.pi), rel=1e-14)
    # the ideal-gas limit of the Enskog derivatives at the paper's density: a few per cent
    paper = DeltaModel(**PAPER, pressure="enskog")
    assert 1.0 < paper.p_n / paper.steady_temperature < 1.2
    with pytest.raises(GrainflowInputError, match="pressure"):
        DeltaModel(**PAPER, pressure="virial")


def test_the_old_name_reference_state_is_gone():
    # version 0.1.0 was never released: no alias keeps the renamed class alive (issue 34)
    import grainflow.kinetics as face
    import grainflow.theory.kinetics as kinetics

    assert not hasattr(kinetics, "ReferenceState") and not hasattr(face, "ReferenceState")
    assert face.CallableGasModel is kinetics.CallableGasModel is CallableGasModel

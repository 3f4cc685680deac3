"""Independent checks of the Delta-model kinetic theory of hard spheres (DeltaModel(dim=3)):
the closed-form collision integrals against a deterministic quadrature and a Monte
Carlo evaluation, the elastic limits, the homogeneous cooling state and the moment
dynamics, as for disks in test_kinetics.py."""

import math

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.theory.kinetics import (
    SQ2PI,
    DeltaModel,
    mu4_star_3d,
    nu_eta_star_3d,
    nu_kappa_star_3d,
    zeta_star_3d,
)
from grainflow.theory.periodic import solve, three_mode_potential

D = 3


def S2(x):  # 3D Sonine polynomial L_2^(1/2): x^2/2 - 5x/2 + 15/8
    return x * x / 2 - 5 * x / 2 + 15 / 8


def collide(c1, c2, s, gn, alpha, ds):
    b = ((1 + alpha) / 2 * gn + ds)[:, None]
    return c1 - b * s, c2 + b * s


def sq(c):
    return (c**2).sum(1)


def traceless(c):
    """D_ij = c_i c_j - delta_ij c^2/3, flattened (9 components)."""
    t = c[:, :, None] * c[:, None, :] - np.eye(3)[None] * sq(c)[:, None, None] / 3
    return t.reshape(len(c), 9)


def heat(c):
    return c * (sq(c) - 5 / 2)[:, None]


def integrals(c1, c2, s, gn, W, alpha, ds):
    """(order 0, order 1 in a2) of zeta*, mu4*, nu_eta*, nu_kappa* from weighted pairs:
    zeta* = -(2/D) <W dE>, mu4* = -<W d(v^4)>/2, and the transport frequencies as
    full contractions of the first-Sonine Chapman-Enskog functions normalised by
    their Maxwellian norms <D:D> = (D+2)(D-1)/4 and <|psi|^2> = D(D+2)/4."""
    s1, s2 = S2(sq(c1)), S2(sq(c2))
    v1, v2 = collide(c1, c2, s, gn, alpha, ds)
    dE = 0.5 * (sq(v1) + sq(v2) - sq(c1) - sq(c2))
    d4 = sq(v1) ** 2 + sq(v2) ** 2 - sq(c1) ** 2 - sq(c2) ** 2
    out = {"zeta": (-(2 / D) * W * dE, -(2 / D) * W * dE * (s1 + s2)),
           "mu4": (-0.5 * W * d4, -0.5 * W * d4 * (s1 + s2))}
    for name, psi, norm in (("nu_eta", traceless, 5 / 2), ("nu_kappa", heat, 15 / 4)):
        dpsi = W[:, None] * (psi(v1) - psi(c1))
        out[name] = (-((psi(c1) + psi(c2)) * dpsi).sum(1) / norm,
                     -((s1[:, None] * psi(c2) + psi(c1) * s2[:, None]) * dpsi).sum(1) / norm)
    return out


FORMULAS = {"zeta": zeta_star_3d, "mu4": mu4_star_3d, "nu_eta": nu_eta_star_3d, "nu_kappa": nu_kappa_star_3d}


def fixed_contact_quadrature(nG=6, nt=6, n1=64, g1max=12.0):
    """Deterministic nodes: by rotation invariance the contact direction is s = e1 and the
    solid angle gives 4 pi. G = (c1+c2)/2 ~ N(0, 1/4) and the tangential g2, g3 ~ N(0, 1)
    by Gauss-Hermite (exact for these polynomials), g1 = g.s with the weight
    Theta(g1) g1 e^(-g1^2/2)/sqrt(2 pi) by Gauss-Legendre on [0, g1max] (spectral)."""
    xh, wh = np.polynomial.hermite_e.hermegauss(nG)
    wh = wh / math.sqrt(2 * math.pi)
    xt, wt = np.polynomial.hermite_e.hermegauss(nt)
    wt = wt / math.sqrt(2 * math.pi)
    x1, w1 = np.polynomial.legendre.leggauss(n1)
    g1, w1 = (x1 + 1) * g1max / 2, w1 * g1max / 2
    w1 = w1 * g1 * np.exp(-g1 * g1 / 2) / math.sqrt(2 * math.pi)
    grids = np.meshgrid(0.5 * xh, 0.5 * xh, 0.5 * xh, g1, xt, xt, indexing="ij")
    weights = np.meshgrid(wh, wh, wh, w1, wt, wt, indexing="ij")
    G = np.stack([a.ravel() for a in grids[:3]], 1)
    g = np.stack([a.ravel() for a in grids[3:]], 1)
    W = 4 * math.pi * np.prod([w.ravel() for w in weights], axis=0)
    s = np.zeros_like(G)
    s[:, 0] = 1.0
    return G + g / 2, G - g / 2, s, g[:, 0], W


@pytest.mark.parametrize("alpha,ds", [(1.0, 0.0), (0.85, 0.12), (0.6, 0.35)])
def test_collision_integrals_by_deterministic_quadrature(alpha, ds):
    c1, c2, s, gn, W = fixed_contact_quadrature()
    # <4 pi Theta(g1) g1> = pi <|g|> = 2 sqrt(2 pi): the collision rate (n sigma^2 v0)
    assert W.sum() == pytest.approx(2 * SQ2PI, rel=1e-12)
    for name, (order0, order1) in integrals(c1, c2, s, gn, W, alpha, ds).items():
        f0 = FORMULAS[name](alpha, ds, 0.0)
        assert order0.sum() == pytest.approx(f0, rel=1e-9, abs=1e-11), name
        assert order1.sum() == pytest.approx(FORMULAS[name](alpha, ds, 1.0) - f0, rel=1e-9, abs=1e-11), name


@pytest.fixture(scope="module")
def monte_carlo_pairs():
    """Maxwellian pairs (v0 = 1) and contact directions uniform on the sphere, fixed seed:
    shares nothing with the fixed-contact reduction."""
    rng = np.random.default_rng(20261217)
    n = 1_000_000
    c1 = rng.standard_normal((n, 3)) * math.sqrt(0.5)
    c2 = rng.standard_normal((n, 3)) * math.sqrt(0.5)
    s = rng.standard_normal((n, 3))
    s /= np.linalg.norm(s, axis=1)[:, None]
    gn = ((c1 - c2) * s).sum(1)
    W = 4 * math.pi * np.clip(gn, 0, None)
    return c1, c2, s, gn, W


@pytest.mark.parametrize("alpha,ds", [(0.85, 0.12), (0.6, 0.35)])
def test_collision_integrals_against_monte_carlo(monte_carlo_pairs, alpha, ds):
    c1, c2, s, gn, W = monte_carlo_pairs
    v1, v2 = collide(c1, c2, s, gn, alpha, ds)
    assert np.abs((v1 + v2) - (c1 + c2)).max() < 1e-14  # the corrected rule conserves momentum
    for name, (order0, order1) in integrals(c1, c2, s, gn, W, alpha, ds).items():
        f0 = FORMULAS[name](alpha, ds, 0.0)
        f1 = FORMULAS[name](alpha, ds, 1.0) - f0
        for sample, value in ((order0, f0), (order1, f1)):
            mean, err = sample.mean(), sample.std() / math.sqrt(sample.size)
            assert abs(mean - value) < 4 * err + 1e-12, (name, mean, value, err)


def test_elastic_hard_sphere_transport():
    """alpha = 1, Delta = 0, a2 = 0: the first-Sonine (Chapman-Cowling) values
    eta = (5/16) sqrt(m T/pi)/sigma^2 and kappa = (75/64) sqrt(T/(pi m))/sigma^2."""
    T, m = 1.3, 1.0
    v0 = math.sqrt(2 * T / m)
    eta = T / (v0 * nu_eta_star_3d(1.0, 0.0, 0.0))
    kappa = (5 / 2) * (T / m) / (v0 * nu_kappa_star_3d(1.0, 0.0, 0.0))
    assert eta == pytest.approx(5 / 16 * math.sqrt(m * T / math.pi), rel=1e-14)
    assert kappa == pytest.approx(75 / 64 * math.sqrt(T / (math.pi * m)), rel=1e-14)


def test_delta_zero_gives_van_noije_ernsts_cooling_state_a2_in_3d():
    """Homogeneous cooling (Delta = 0) keeps a2 fixed when mu4* = (15/2) zeta* (1 + a2):
    its linear solution must be a2 = 16 (1-alpha)(1-2 alpha^2)/(9 + 24 D + (8 D - 41) alpha
    + 30 alpha^2 (1 - alpha)) at D = 3 (van Noije & Ernst 1998)."""
    for alpha in (0.3, 0.6, 0.85, 0.95):
        z0, z1 = zeta_star_3d(alpha, 0.0, 0.0), zeta_star_3d(alpha, 0.0, 1.0) - zeta_star_3d(alpha, 0.0, 0.0)
        A0 = mu4_star_3d(alpha, 0.0, 0.0)
        A1 = mu4_star_3d(alpha, 0.0, 1.0) - A0
        c = 7.5
        a2 = (c * z0 - A0) / (A1 - c * (z0 + z1))
        vne = 16 * (1 - alpha) * (1 - 2 * alpha**2) / (9 + 24 * D + (8 * D - 41) * alpha + 30 * alpha**2 * (1 - alpha))
        assert a2 == pytest.approx(vne, rel=1e-12)


def test_steady_state_and_its_normal_solution_in_3d():
    """zeta* = mu4* = 0 at T_st, and X is the slow eigen-direction of the homogeneous
    moment equations dT/dt = -zeta T, d a2/dt = n sigma^2 v0 [2 zeta*(1 + a2) - 4 mu4*/15]."""
    for alpha in (0.5, 0.85, 0.95):
        model = DeltaModel(alpha, 0.1643, 0.03, dim=3)
        assert zeta_star_3d(alpha, model.delta_star, model.a2) == pytest.approx(0.0, abs=1e-14)
        assert mu4_star_3d(alpha, model.delta_star, model.a2) == pytest.approx(0.0, abs=1e-12)

        def rhs(y, alpha=alpha, model=model):
            v0 = math.sqrt(2 * math.exp(y[0]))
            ds = model.delta / v0
            z, mu = zeta_star_3d(alpha, ds, y[1]), mu4_star_3d(alpha, ds, y[1])
            return np.array([-v0 * z, v0 * (2 * z * (1 + y[1]) - 4 * mu / 15)])

        y0 = np.array([math.log(model.steady_temperature), model.a2])
        J = np.column_stack([(rhs(y0 + 1e-6 * e) - rhs(y0 - 1e-6 * e)) / 2e-6 for e in np.eye(2)])
        lam, V = np.linalg.eig(J)
        assert np.all(lam.real < 0)
        slow = int(np.argmin(np.abs(lam)))
        assert model.X == pytest.approx(V[1, slow] / V[0, slow], rel=1e-6)


def test_G_T_mean_free_path_and_stability_in_3d():
    model = DeltaModel(0.85, 0.1643, 0.038, dim=3)
    T0, n0 = model.steady_temperature, model.density
    assert abs(model.G(n0, T0)) < 1e-16
    h = 1e-5 * T0
    assert model.G_T == pytest.approx((model.G(n0, T0 + h) - model.G(n0, T0 - h)) / (2 * h), rel=1e-7)
    # collision frequency 4 sqrt(pi) n sigma^2 sqrt(T/m) (1 - a2/16), mean speed sqrt(8T/(pi m))(1 - a2/8)
    nu = 4 * math.sqrt(math.pi) * n0 * math.sqrt(T0) * (1 - model.a2 / 16)
    assert model.collision_frequency == pytest.approx(nu, rel=1e-14)
    assert model.mean_free_path == pytest.approx(math.sqrt(8 * T0 / math.pi) * (1 - model.a2 / 8) / nu, rel=1e-14)
    assert model.is_linearly_stable and model.G_T > 0
    d = model.as_dict()
    assert d["dim"] == 3 and d["xi"] > 0


def test_maxwellian_3d_temperature_and_no_flow_driving():
    for alpha, delta in [(0.85, 0.1643), (0.5, 0.3)]:
        m = DeltaModel(alpha, delta, 0.03, dim=3, approximation="maxwellian")
        # zeta* = 0 at a2 = 0: (2/3)(1 - a^2) - (4/3) D^2 - (4 pi/3)/sqrt(2 pi) a D = 0
        a = alpha
        c = math.sqrt(2 * math.pi) / 2
        ds = (-c * a + math.sqrt(c * c * a * a + 2 * (1 - a * a))) / 2
        assert m.delta_star == pytest.approx(ds, rel=1e-12)
        assert m.a2 == 0.0 and m.mu0 == 0.0 and m.gamma == 0.0


def test_enskog_pressure_of_spheres():
    """Carnahan-Starling contact value and the collisional transfer: in 3D
    p = n T [1 + 2 (1+alpha) phi chi] + 4 n phi chi Delta sqrt(m T/pi)."""
    n, T = 0.2, 1.1
    m = DeltaModel(0.8, 0.2, n, dim=3, pressure="enskog")
    phi = math.pi * n / 6
    chi = (1 - phi / 2) / (1 - phi) ** 3
    assert m.p(n, T) == pytest.approx(n * T * (1 + 2 * 1.8 * phi * chi) + 4 * n * phi * chi * 0.2 * math.sqrt(T / math.pi))
    assert DeltaModel(0.8, 0.2, n, dim=3).p(n, T) == pytest.approx(n * T)


@pytest.mark.parametrize("kwargs,match", [
    (dict(dim=4), "dim must be 2"),
    (dict(dim=3, density=1.5), "volume fraction"),
])
def test_bad_3d_models_are_refused(kwargs, match):
    base = dict(alpha=0.85, delta=0.1643, density=0.03)
    base.update(kwargs)
    with pytest.raises(GrainflowInputError, match=match):
        DeltaModel(base.pop("alpha"), base.pop("delta"), base.pop("density"), **base)


def test_the_3d_reference_state_feeds_the_periodic_solver():
    model = DeltaModel(0.85, 0.1643, 0.038, dim=3)
    L = (60.0, 30.0, 30.0)
    ds = solve(three_mode_potential(L, 0.5), L, shape=(16, 8, 8), state=model.reference_state())
    assert ds.attrs["dim"] == 3 and ds["ux"].dims == ("x", "y", "z")
    assert ds.attrs["u_kin"] > 0

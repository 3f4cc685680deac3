"""Self-phoresis (grainflow.theory.phoresis): closed-form angular algebra against
quadrature, the harmonic-expansion velocities against an independent
reciprocal-theorem volume integral, the rotation prefactor, limits and symmetries."""

import math
import warnings

import numpy as np
import pytest
from scipy.special import sph_harm_y

from grainflow.asymptotics import fit_power_law
from grainflow.errors import GrainflowInputError
from grainflow.theory import phoresis as ph
from phoresis_reference import reciprocal_velocities


def janus_c(x, y, z):
    r = np.sqrt(x * x + y * y + z * z)
    return np.exp(-r) * (1 + z / r)


def chiral_c(x, y, z):
    """Non-axisymmetric, chiral: l <= 3, several m, different radial profiles per (l, m)."""
    r = np.sqrt(x * x + y * y + z * z)
    return (np.exp(-r) * (1 + 0.6 * z / r) + 0.8 * np.exp(-r / 1.5) * x * y / r**2
            + 0.7 * np.exp(-r / 0.8) * (x * x - y * y) / r**2 + 0.5 * np.exp(-r / 1.2) * x * z / r**2
            + 0.4 * np.exp(-r / 0.9) * y * z / r**2 + 0.3 * np.exp(-r / 1.1) * z * (x * x - y * y) / r**3
            + 0.3 * np.exp(-r / 1.3) * x * y * z / r**3)


def spherical(Wc):
    return lambda r, t, p: Wc(r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t))


# --- angular algebra -------------------------------------------------------------

def quadrature_G(l, m, lp, mp, n=24):
    """G^par and G^tau by brute-force quadrature of Eqs. (Gpar), (Gtau), derivatives by differences."""
    mu, wmu = np.polynomial.legendre.leggauss(n)
    T, P = np.meshgrid(np.arccos(mu), 2 * np.pi * np.arange(2 * n) / (2 * n), indexing="ij")
    w = np.outer(wmu, np.full(2 * n, np.pi / n))
    h = 1e-6
    Y = sph_harm_y(l, m, T, P)
    dT = (sph_harm_y(lp, mp, T + h, P) - sph_harm_y(lp, mp, T - h, P)) / (2 * h)
    dP = (sph_harm_y(lp, mp, T, P + h) - sph_harm_y(lp, mp, T, P - h)) / (2 * h) / np.sin(T)
    e_t = np.stack([np.cos(T) * np.cos(P), np.cos(T) * np.sin(P), -np.sin(T)], -1)
    e_p = np.stack([-np.sin(P), np.cos(P), np.zeros_like(P)], -1)
    grad = dT[..., None] * e_t + dP[..., None] * e_p       # grad_par Y_l'm'
    rot = dT[..., None] * e_p - dP[..., None] * e_t        # e_r x grad_par Y_l'm'
    Gp = -np.einsum("ij,ijk->k", w * Y, grad) / (lp + 1)
    Gt = -np.einsum("ij,ijk->k", w * Y, rot) / (lp + 1)
    return Gp, Gt


def test_G_vectors_closed_form_match_quadrature_and_selection_rules():
    L = 4
    for l, m in ph.lm_index(L):
        for lp, mp in ph.lm_index(L):
            Gp_q, Gt_q = quadrature_G(l, m, lp, mp)
            Gp, Gt = ph.G_par(l, m, lp, mp), ph.G_tau(l, m, lp, mp)
            assert np.abs(Gp - Gp_q).max() < 1e-7, (l, m, lp, mp)
            assert np.abs(Gt - Gt_q).max() < 1e-7, (l, m, lp, mp)
            # Eqs. (selectionPar), (selectionTau)
            if not ph.allowed_par(l, m, lp, mp):
                assert np.abs(Gp_q).max() < 1e-8
            if not ph.allowed_tau(l, m, lp, mp):
                assert np.abs(Gt_q).max() < 1e-8
    # the Janus pair of Eq. (partV): G^par_{00;10} = -e_z/sqrt(3)
    assert np.allclose(ph.G_par(0, 0, 1, 0), [0, 0, -1 / math.sqrt(3)], atol=1e-15)


def test_wigner_3j_and_gaunt():
    assert ph.wigner_3j(1, 1, 0, 0, 0, 0) == pytest.approx(-1 / math.sqrt(3))
    assert ph.wigner_3j(2, 1, 1, 0, 0, 0) == pytest.approx(math.sqrt(2 / 15))
    # orthogonality: sum_{m1 m2} (j1 j2 j3; m1 m2 m3)^2 = 1/(2 j3 + 1)
    j1, j2, j3, m3 = 3, 2, 2, 1
    total = sum(ph.wigner_3j(j1, j2, j3, m1, m2, -m1 - m2) ** 2 for m1 in range(-j1, j1 + 1)
                for m2 in range(-j2, j2 + 1) if m1 + m2 == -m3)
    assert total == pytest.approx(1 / (2 * j3 + 1), rel=1e-12)
    mu, wmu = np.polynomial.legendre.leggauss(20)
    T, P = np.meshgrid(np.arccos(mu), 2 * np.pi * np.arange(40) / 40, indexing="ij")
    w = np.outer(wmu, np.full(40, 2 * np.pi / 40))
    for args in [(2, 1, 1, -1, 3, 0), (3, -2, 2, 1, 1, 1), (1, 0, 1, 0, 2, 0)]:
        l1, m1, l2, m2, l3, m3 = args
        q = np.sum(w * sph_harm_y(l1, m1, T, P) * sph_harm_y(l2, m2, T, P) * sph_harm_y(l3, m3, T, P))
        assert ph.gaunt(*args) == pytest.approx(q.real, abs=1e-13)


# --- the kernels: the rotation prefactor --------------------------------------------

def test_rotation_kernel_is_the_rotating_sphere_flow():
    """(R^3/r^3 - 1) Omega' x r = -curl(Phi Omega') with Phi(R) = 0: the reciprocal theorem
    with torque -8 pi eta R^3 Omega' then gives the kernel Phi/(8 pi eta R^3)."""
    R, r = 1.3, np.linspace(1.3, 9.0, 50)
    Phi = 1.5 * R**2 * ((r / R) ** 2 / 3 + 2 * R / (3 * r) - 1)
    assert abs(Phi[0]) < 1e-15
    Phi_of = lambda x: 1.5 * R**2 * ((x / R) ** 2 / 3 + 2 * R / (3 * x) - 1)  # noqa: E731
    h = 1e-6
    assert np.allclose((Phi_of(r + h) - Phi_of(r - h)) / (2 * h), ph.kernel_Phi_prime(r, R), rtol=1e-8, atol=1e-8)
    # curl(Phi e_z) = Phi'(r) e_r x e_z = -(Phi'/r) e_z x r  ->  -Phi'/r = R^3/r^3 - 1
    assert np.allclose(-ph.kernel_Phi_prime(r, R) / r, R**3 / r**3 - 1, rtol=1e-13)
    assert abs(ph.kernel_A(R, R)) < 1e-15


@pytest.mark.parametrize("name,Wc,lmax,xi", [
    ("janus", janus_c, 1, 0.85),
    ("chiral", chiral_c, 3, 0.85),
])
def test_harmonic_expansion_matches_reciprocal_volume_integral(name, Wc, lmax, xi):
    """Two methods that share no code agree to better than 1e-6 (measured: ~1e-10)."""
    V_ref, Om_ref = reciprocal_velocities(Wc, R=1.0, xi=xi, gamma=1.0, eta=1.0, lmax=lmax, r_max=30.0)
    res = ph.velocities(spherical(Wc), radius=1.0, xi=xi, gamma=1.0, eta=1.0)
    scale = np.abs(V_ref).max()
    assert np.abs(res.V - V_ref).max() < 1e-6 * scale
    if name == "chiral":
        assert np.abs(Om_ref).max() > 1e-2 * scale  # a real rotation ...
        assert np.abs(res.Omega - Om_ref).max() < 1e-6 * np.abs(Om_ref).max()
    else:
        # ... and none for the axisymmetric Janus particle (Eq. selectionTau)
        assert np.abs(res.Omega).max() < 1e-12 * scale and np.abs(Om_ref).max() < 1e-9 * scale


@pytest.mark.parametrize("name,Wc,lmax", [("janus", janus_c, 1), ("chiral", chiral_c, 3)])
def test_slip_sphere_matches_its_reciprocal_volume_integral(name, Wc, lmax):
    """The slip kernel (R - r)/2 with drag 4 pi eta R against the direct volume integral of
    the slip sphere's Stokeslet flow, which shares no code with it."""
    V_ref, _ = reciprocal_velocities(Wc, R=1.0, xi=0.85, gamma=1.0, eta=1.0, lmax=lmax, r_max=30.0, boundary="slip")
    res = ph.velocities(spherical(Wc), radius=1.0, xi=0.85, gamma=1.0, eta=1.0, boundary="slip")
    assert np.abs(res.V - V_ref).max() < 1e-6 * np.abs(V_ref).max()
    no_slip = ph.velocities(spherical(Wc), radius=1.0, xi=0.85, gamma=1.0, eta=1.0)
    assert np.abs(res.V - no_slip.V).max() > 0.1 * np.abs(no_slip.V).max()  # a different answer
    assert np.all(np.isnan(res.Omega)) and res.as_dict()["Omega"] is None
    assert abs(ph.kernel_A_slip(1.0, 1.0)) == 0.0
    with pytest.raises(GrainflowInputError, match="boundary"):
        ph.velocities(spherical(Wc), radius=1.0, xi=0.85, gamma=1.0, eta=1.0, boundary="rough")


@pytest.mark.slow
@pytest.mark.parametrize("xi", [0.3, 4.0])
def test_chiral_against_reciprocal_integral_other_xi(xi):
    V_ref, Om_ref = reciprocal_velocities(chiral_c, R=1.0, xi=xi, gamma=1.0, eta=1.0, lmax=3, r_max=30.0)
    res = ph.velocities(spherical(chiral_c), radius=1.0, xi=xi, gamma=1.0, eta=1.0)
    assert np.abs(res.V - V_ref).max() < 1e-6 * np.abs(V_ref).max()
    assert np.abs(res.Omega - Om_ref).max() < 1e-6 * np.abs(Om_ref).max()


# --- internal consistency, symmetries, limits ----------------------------------------

def test_rho_and_rho_hat_forms_agree():
    """The Green function of rho (xi >= R) and of rho_hat = rho + gamma W (xi < R) are
    exact alternatives: at the switch the velocities are continuous."""
    below = ph.janus_velocity(1.0 - 1e-9).V[2]
    above = ph.janus_velocity(1.0).V[2]
    assert below == pytest.approx(above, rel=1e-8)


def test_callable_and_mapping_inputs_agree():
    res_c = ph.velocities(spherical(janus_c), radius=1.0, xi=0.5, gamma=1.0, eta=1.0)
    res_m = ph.janus_velocity(0.5)
    assert res_c.V == pytest.approx(res_m.V, rel=1e-9, abs=1e-15)
    assert res_c.lmax == 1 and res_c.truncation < 1e-12


def test_velocity_is_quadratic_in_W_linear_in_gamma_over_eta_and_scales_with_R():
    base = ph.janus_velocity(0.7).V[2]
    assert ph.janus_velocity(0.7, W0=3.0, gamma=-2.0, eta=4.0).V[2] == pytest.approx(base * 9 * -2 / 4, rel=1e-10)
    # lengths scale: d^3r A(r) grad grad /(6 pi eta R) ~ R^3 R R^-2 / R, so V(R, xi) = R V(1, xi/R)
    assert ph.janus_velocity(0.7 * 2.5, radius=2.5).V[2] == pytest.approx(base * 2.5, rel=1e-9)


def test_rotated_janus_moves_along_its_axis():
    """Janus axis along +x instead of +z: exercises the m = +-1 multipoles of G^par."""
    def Wx(x, y, z):
        return janus_c(z, y, x)  # swap x and z
    res = ph.velocities(spherical(Wx), radius=1.0, xi=0.85, gamma=1.0, eta=1.0)
    ref = ph.janus_velocity(0.85).V[2]
    assert res.V == pytest.approx([ref, 0.0, 0.0], rel=1e-9, abs=1e-12 * abs(ref))


def test_stable_for_xi_over_R_from_1e_minus_3_to_1e3():
    xis = np.geomspace(1e-3, 1e3, 13)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        V = np.array([ph.janus_velocity(x).V[2] for x in xis])
    assert np.all(np.isfinite(V)) and np.all(V > 0)


def test_asymptotic_laws_found_for_the_examples():
    """Measured, not assumed (docs/physics.md): Janus and active particle both go as
    xi^3 for xi -> 0 and xi^-2 for xi -> infinity. The paper's xi^2 small-xi law fails
    for the Janus intruder because its O(xi^2) term, int r A [(lap_0 w)' w - w' lap_1 w],
    vanishes identically for w ~ e^{-r/R}; what remains is the surface-layer xi^3."""
    small = np.geomspace(1e-3, 1e-2, 5)
    large = np.geomspace(1e2, 1e3, 5)
    for fn, tol in ((ph.janus_velocity, 0.03), (ph.active_particle_velocity, 0.06)):
        lo = fit_power_law(small, [fn(x).V[2] for x in small]).exponent
        hi = fit_power_law(large, [fn(x).V[2] for x in large]).exponent
        assert lo == pytest.approx(3.0, abs=tol), fn.__name__
        assert hi == pytest.approx(-2.0, abs=0.015), fn.__name__


def test_janus_has_a_maximum_at_intermediate_xi():
    xis = np.geomspace(0.1, 10, 21)
    V = np.array([ph.janus_velocity(x).V[2] for x in xis])
    i = int(np.argmax(V))
    assert 0 < i < len(xis) - 1
    assert 0.5 < xis[i] < 2.0


# --- bad input --------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs,match", [
    (dict(xi=0.0), "xi must be finite and positive"),
    (dict(radius=-1.0), "radius must be finite and positive"),
    (dict(eta=0.0), "eta"),
])
def test_bad_parameters(kwargs, match):
    args = dict(radius=1.0, xi=1.0, gamma=1.0, eta=1.0) | kwargs
    with pytest.raises(GrainflowInputError, match=match):
        ph.velocities(ph.janus_multipoles(), **args)


def test_non_decaying_and_non_finite_potentials_are_rejected():
    with pytest.raises(GrainflowInputError, match="does not decay"):
        ph.velocities(lambda r, t, p: 1.0 / r + 0 * t, radius=1.0, xi=1.0, gamma=1.0, eta=1.0)
    with pytest.raises(GrainflowInputError, match="non-finite"):
        ph.velocities(lambda r, t, p: np.where(t > 1.0, np.nan, np.exp(-r)), radius=1.0, xi=1.0, gamma=1.0, eta=1.0)


def test_too_small_lmax_warns():
    with pytest.warns(ph.TruncationWarning, match="truncation"):
        ph.velocities(spherical(chiral_c), radius=1.0, xi=1.0, gamma=1.0, eta=1.0, lmax=1, tol=1e-6)


def test_generic_radial_profile_restores_the_xi_squared_law():
    """The xi^2 coefficient int r A [(lap_0 w)' w - w' lap_1 w] vanishes only for exponential
    profiles (f f''' - f' f'' + 2 (f f'' - f'^2)/r = 0 for f = e^{-r/a}); a Gaussian
    monopole + dipole shows the paper's generic xi^2 law."""
    g = lambda r: np.exp(-(r - 1.0) ** 2)  # noqa: E731
    mp = ph.Multipoles.from_mapping({(0, 0): lambda r: math.sqrt(4 * math.pi) * g(r),
                                     (1, 0): lambda r: math.sqrt(4 * math.pi / 3) * g(r)})
    small = np.geomspace(1e-3, 1e-2, 5)
    V = [ph.velocities(mp, radius=1.0, xi=x, gamma=1.0, eta=1.0).V[2] for x in small]
    assert fit_power_law(small, V).exponent == pytest.approx(2.0, abs=0.01)

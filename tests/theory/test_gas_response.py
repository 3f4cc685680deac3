"""Independent checks of the gas's first-order response to W (grainflow.theory.response, issue 35):
the Navier-Stokes closure, the kinetic (BGK) closure solved exactly in k, their limits."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from grainflow.errors import GrainflowInputError
from grainflow.kinetics import DeltaModel, ElasticGas, contact_form_factor, response, sonine_coefficient
from grainflow.theory.response import _KineticGas, _lorentz_moments

# --- the gas's first-order response to W (issue 35) ---------------------------------------------

def test_response_limits_elastic_maxwellian_and_small_k():

    # the elastic limit (alpha -> 1 at fixed T): the equilibrium compressibility, T1 -> 0
    near = DeltaModel(0.9999, 0.000164, 0.028)
    r = response([0.01, 0.1, 1.0], near, closure="navier-stokes")
    s = near.reference_state()
    assert np.allclose(r.n1, -s.n0 / s.p_n, rtol=2e-4) and np.all(np.abs(r.T1) < 2e-3 * s.n0 / s.p_T)
    # a2 = 0 (a Maxwellian homogeneous state): free streaming is barometric, no filtration
    maxwell = response([0.1], DeltaModel(0.85, 0.1643, 0.028, approximation="maxwellian"))
    assert maxwell.T1_free_streaming == pytest.approx(0.0, abs=1e-14)
    assert maxwell.n1_free_streaming == pytest.approx(-0.028 / maxwell.gas.steady_temperature, rel=1e-12)
    # k -> 0: n1 -> -(gamma + s), the flux vanishes linearly
    gas = DeltaModel(0.85, 0.1643, 0.028)
    st = gas.reference_state()
    small = response([1e-7, 2e-7], gas, closure="navier-stokes")
    assert small.n1[0] == pytest.approx(-(st.gamma + st.rho_shift), rel=1e-9)
    assert small.q[1] == pytest.approx(2 * small.q[0], rel=1e-6)
    with pytest.raises(GrainflowInputError, match="gas"):
        response([0.1], {"alpha": 0.85})


@pytest.mark.parametrize("dim", [2, 3])
def test_the_navier_stokes_response_solves_the_first_order_heat_equation(dim):
    # kappa lap T1 + mu lap n1 = (D/2) n0 (G_n n1 + G_T T1) (Eq. heatlin) in Fourier space: the
    # response's n1, T1 satisfy it at every k, to round-off

    gas = DeltaModel(0.85, 0.1643, 0.028 if dim == 2 else 0.2, dim=dim)
    s = gas.reference_state()
    r = response(np.geomspace(1e-3, 3.0, 9), gas, closure="navier-stokes")
    residual = r.k**2 * (s.kappa0 * r.T1 + s.mu0 * r.n1) + dim / 2 * s.n0 * (s.G_n * r.n1 + s.G_T * r.T1)
    scale = dim / 2 * s.n0 * s.G_T * np.abs(r.T1).max()
    assert np.all(np.abs(residual) < 1e-9 * scale)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_free_streaming_limit_is_the_moments_of_f_of_the_energy(dim):
    # an independent check of the velocity-filtration formulas: f = F(v^2/2 + W) with the
    # first-Sonine F, integrated numerically over speeds: n1 = -(n0/T)(1 + a2), T1 = a2 per unit W

    gas = DeltaModel(0.85, 0.1643, 0.05, dim=dim)
    T, a2, n0 = gas.steady_temperature, gas.a2, gas.density

    def F(v2):  # the homogeneous distribution as a function of v^2, normalised to n0
        x = v2 / (2 * T)
        S2 = x * x / 2 - (dim + 2) / 2 * x + dim * (dim + 2) / 8
        return n0 * (2 * math.pi * T) ** (-dim / 2) * math.exp(-x) * (1 + a2 * S2)

    shell = 2 * math.pi if dim == 2 else 4 * math.pi  # the surface of the unit sphere in D dimensions
    W = 1e-5

    def moment(p, w):
        return quad(lambda v: shell * v ** (dim - 1) * v**p * F(v * v + 2 * w), 0, 40, limit=200)[0]

    n_plus, n_minus = moment(0, W), moment(0, -W)
    e_plus, e_minus = moment(2, W) / 2, moment(2, -W) / 2  # kinetic energy densities
    n1 = (n_plus - n_minus) / (2 * W)
    T_of = lambda n, e: 2 * e / (dim * n)  # noqa: E731
    T1 = (T_of(n_plus, e_plus) - T_of(n_minus, e_minus)) / (2 * W)
    r = response([0.1], gas, closure="navier-stokes")
    assert n1 == pytest.approx(r.n1_free_streaming, rel=1e-6)
    assert T1 == pytest.approx(r.T1_free_streaming, rel=1e-5)


# --- the kinetic closure -------------------------------------------------------------------------

PAPER_GAS = DeltaModel(0.85, 0.1643, 0.028)


@pytest.mark.parametrize("b", [0.05, 0.7, 0.999, 1.0, 4.0, 300.0])
def test_the_lorentz_moments_against_quadrature(b):
    K = _lorentz_moments(np.array([b]), 8)[:, 0]
    for n in range(9):
        exact = quad(lambda x, n=n: math.exp(-x * x) * x ** (2 * n) / (1 + b * b * x * x), -np.inf, np.inf,
                     epsabs=0, epsrel=1e-12, limit=400)[0] / math.sqrt(math.pi)
        assert K[n] == pytest.approx(exact, rel=1e-9), n


def _brute_force(k, gas, sonine=None, grid=321, span=7.0):
    """The linearised BGK equation of `theory.response` solved on a 2D velocity grid in complex
    form, f1 = [nu f_ref1 + i k v_x W_eff n0 dPhi/d(eps)]/(nu + i k v_x), with the unknowns fixed by
    their defining moments (mass, T1, the local a2) and the energy balance: none of the module's
    polynomial algebra, Lorentz moments or momentum-balance rewriting is used."""
    g = _KineticGas.of(gas, "kappa", sonine)
    n0, T0, m = g.n0, g.T0, g.mass
    v = np.linspace(-span, span, grid) * math.sqrt(2 * T0 / m)
    dv = v[1] - v[0]
    vx, vy = np.meshgrid(v, v, indexing="ij")
    c2 = m * (vx**2 + vy**2) / (2 * T0)
    FM = np.exp(-c2) * m / (2 * math.pi * T0)
    from grainflow.kinetics import sonine_polynomial

    coeffs = {2: g.a2, **(sonine or {})}
    poly = lambda p, x: np.polynomial.polynomial.polyval(x, sonine_polynomial(p, 2))  # noqa: E731
    dpoly = lambda p, x: np.polynomial.polynomial.polyval(x, np.polynomial.polynomial.polyder(sonine_polynomial(p, 2)))  # noqa: E731
    shape = 1 + sum(a * poly(p, c2) for p, a in coeffs.items())
    Phi = FM * shape
    dPhi_de = FM * (-shape + sum(a * dpoly(p, c2) for p, a in coeffs.items())) / T0
    S2 = poly(2, c2)
    dPhi_dT = FM * ((c2 - 1) * shape - c2 * sum(a * dpoly(p, c2) for p, a in coeffs.items()) + g.X * S2) / T0
    integral = lambda f: np.sum(f) * dv * dv  # noqa: E731
    denom = g.nu + 1j * k * vx
    # f1 = n1 * A + Tr * B + W_eff * C, W_eff = 1 + u_n n1/n0 + u_T T1/T0 (dilute: u = 0)
    A, B, C = g.nu * Phi / denom, g.nu * n0 * dPhi_dT / denom, 1j * k * vx * n0 * dPhi_de / denom
    v2 = vx**2 + vy**2
    # unknowns y = (n1, Tr, T1, a2_1): build the residuals as linear functions
    def moments(y):
        n1, Tr, T1, a21 = y
        f1 = n1 * A + Tr * B + 1.0 * C
        mass = integral(f1).real - n1
        T1_def = (integral(m * v2 / 2 * f1).real - (n0 * T1 + T0 * n1)) / T0
        c4 = integral((m * v2 / (2 * T0)) ** 2 * f1).real
        a2_def = c4 - 2 * (n1 * (1 + g.a2) + 2 * n0 * T1 / T0 * (1 + g.a2) + n0 * a21)
        energy = g.nu * (T1 - Tr) - g.zeta_T * T1 - g.zeta_a2 * a21
        return np.array([mass, T1_def, a2_def, energy]), f1
    r0, _ = moments(np.zeros(4))
    J = np.column_stack([moments(e)[0] - r0 for e in np.eye(4)])
    y = np.linalg.solve(J, -r0)
    _, f1 = moments(y)
    q = -(integral(m * v2 / 2 * vx * f1)).imag  # the sin(k x) amplitude of the heat flux
    return y[0], y[2], q


@pytest.mark.parametrize("k_lambda", [0.3, 1.0, 2.5])
@pytest.mark.parametrize("sonine", [None, {3: -0.026, 4: -0.006}])
def test_the_kinetic_response_matches_a_brute_force_solution(k_lambda, sonine):
    k = k_lambda / PAPER_GAS.mean_free_path
    r = response([k], PAPER_GAS, sonine=sonine)
    n1, T1, q = _brute_force(k, PAPER_GAS, sonine)
    # the grid's quadrature error (a Lorentzian in v_x on a finite trapezoid grid) is ~1e-6 of n1;
    # the kinetic effects sought are 1e-3 to 1e-1
    assert r.n1[0] == pytest.approx(n1, rel=1e-5)
    assert r.T1[0] == pytest.approx(T1, rel=1e-4)
    assert r.q[0] == pytest.approx(q, rel=1e-3)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("gas_options", [{}, {"pressure": "enskog", "transport": "enskog"}])
def test_the_kinetic_response_tends_to_navier_stokes_at_small_k_lambda(dim, gas_options):
    # the BGK rate nu = nu_kappa gives the model's Navier-Stokes limit the Delta model's kappa and
    # mu: n1 and q agree to O(k lambda)^2; T1 (itself O(k xi)^2 there) agrees to O(lambda/xi)^2
    gas = DeltaModel(0.85, 0.1643, 0.028 if dim == 2 else 0.2, dim=dim, **gas_options)
    lam = gas.mean_free_path
    k = np.array([1e-4, 1e-3, 1e-2]) / lam
    kin, ns = response(k, gas), response(k, gas, closure="navier-stokes")
    assert np.allclose(kin.n1, ns.n1, rtol=2e-4)
    assert np.allclose(kin.q, ns.q, rtol=3e-3)
    xi = gas.reference_state().xi
    assert np.allclose(kin.T1, ns.T1, rtol=3 * (lam / xi) ** 2)
    # the local limit: T1 -> 0, n1 -> -n0/p_n (the barometric, local-equilibrium response)
    assert kin.n1[0] == pytest.approx(-gas.density / gas.p_n, rel=1e-6)
    assert abs(kin.T1[0]) < 1e-6


@pytest.mark.parametrize("dim", [2, 3])
def test_the_kinetic_response_tends_to_free_streaming_at_large_k_lambda(dim):
    gas = DeltaModel(0.85, 0.1643, 0.05, dim=dim)
    sonine = {3: -0.02, 4: -0.005}
    r = response(np.array([1e3, 1e4]) / gas.mean_free_path, gas, sonine=sonine)
    assert np.allclose(r.n1, r.n1_free_streaming, rtol=2e-3)
    assert np.allclose(r.T1, r.T1_free_streaming, rtol=2e-3, atol=0)
    if dim == 2:  # T1 = F(0)/F_M(0) - 1 = the sum of the Sonine coefficients (S_p(0) = 1 in 2D)
        assert r.T1_free_streaming == pytest.approx(gas.a2 + sum(sonine.values()), rel=1e-12)


def test_the_maxwellian_gas_responds_barometrically_at_every_k():
    # a2 = 0: f = n0 exp(-W/T) F_M solves the model exactly, at every k
    gas = DeltaModel(0.85, 0.1643, 0.028, approximation="maxwellian")
    k = np.geomspace(1e-3, 30, 7) / gas.mean_free_path
    kin, ns = response(k, gas), response(k, gas, closure="navier-stokes")
    assert np.allclose(kin.n1, -gas.density / gas.steady_temperature, rtol=1e-9)
    assert np.allclose(kin.n1, ns.n1, rtol=1e-9) and np.all(np.abs(kin.T1) < 1e-10)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_elastic_gas_gets_the_enskog_static_structure(dim):
    # equilibrium: T1 = 0 and n1 = -n0/(T + dp_c/dn(k)), the collisional pressure's derivative
    # carried by the contact kernels S(k sigma) (pair) and S(k sigma/2) (chi at the midpoint)
    from grainflow.kinetics import contact_value, packing_fraction

    n0 = 0.2 if dim == 3 else 0.3
    gas = ElasticGas(n0, 1.3, dim=dim, pressure="enskog")
    k = np.array([1e-3, 0.5, 1.0, 2.0])
    r = response(k, gas)
    phi = packing_fraction(n0, 1.0, dim)
    chi = contact_value(phi, dim)
    dchi = (contact_value(phi + 1e-6, dim) - contact_value(phi - 1e-6, dim)) / 2e-6
    h = 2.0 ** (dim - 2) * 2 * 1.3
    p_n = 1.3 + (2 * phi * chi * contact_form_factor(k, dim) + phi**2 * dchi * contact_form_factor(k / 2, dim)) * h
    assert np.allclose(r.n1, -n0 / p_n, rtol=1e-9) and np.all(np.abs(r.T1) < 1e-12)
    # at k -> 0 the Carnahan-Starling / Henderson compressibility of the equation of state
    from grainflow.kinetics import enskog_pressure

    eos = (enskog_pressure(n0 * (1 + 1e-6), 1.3, alpha=1.0, delta=0.0, dim=dim)
           - enskog_pressure(n0 * (1 - 1e-6), 1.3, alpha=1.0, delta=0.0, dim=dim)) / (2e-6 * n0)
    assert r.n1[0] == pytest.approx(-n0 / eos, rel=1e-6)
    assert np.all(np.diff(np.abs(r.n1)) > 0)  # the structure: |n1| grows with k
    ideal = response(k, ElasticGas(n0, 1.3, dim=dim))
    assert np.allclose(ideal.n1, -n0 / 1.3, rtol=1e-12)


def test_the_contact_form_factor():
    from scipy.special import j1

    x = np.array([1e-5, 0.3, 2.0, 5.0])
    assert np.allclose(contact_form_factor(x, 2), [1.0, *(2 * j1(x[1:]) / x[1:])], rtol=1e-9)
    s3 = 3 * (np.sin(x) - x * np.cos(x)) / x**3
    assert np.allclose(contact_form_factor(x[1:], 3), s3[1:], rtol=1e-12)
    assert contact_form_factor(1e-5, 3) == pytest.approx(1.0, abs=1e-10)


@pytest.mark.parametrize("dim", [2, 3])
def test_sonine_coefficients_of_a_known_distribution(dim):
    # samples of a Maxwellian have a_p = 0; a2 is the kurtosis D<c^4>/((D+2)<c^2>^2) - 1
    rng = np.random.default_rng(3)
    v = rng.normal(size=(400_000, dim)) * math.sqrt(0.5)  # m = 1, T = 1/2: c^2 = m v^2/(2T) = v^2
    c2 = (v**2).sum(1)
    for p in (2, 3, 4):
        assert abs(sonine_coefficient(c2, p, dim)) < 0.02
    c2s = c2 * (dim / 2) / c2.mean()  # reduced by the samples' own temperature, <c^2> = D/2
    a2 = sonine_coefficient(c2s, 2, dim)
    assert a2 == pytest.approx(dim * np.mean(c2s**2) / ((dim + 2) * np.mean(c2s) ** 2) - 1, abs=1e-12)


def test_response_input_errors():
    with pytest.raises(GrainflowInputError, match="closure"):
        response([0.1], PAPER_GAS, closure="burnett")
    with pytest.raises(GrainflowInputError, match="relaxation"):
        response([0.1], PAPER_GAS, relaxation="fast")
    with pytest.raises(GrainflowInputError, match="sonine order"):
        response([0.1], PAPER_GAS, sonine={2: -0.05})
    with pytest.raises(GrainflowInputError, match="sonine="):
        response([0.1], PAPER_GAS, sonine={3: -0.02}, closure="navier-stokes")
    with pytest.raises(GrainflowInputError, match="a_3"):
        response([0.1], PAPER_GAS, sonine={3: 2.0})
    with pytest.raises(GrainflowInputError, match="non-negative"):
        response([-0.1], PAPER_GAS)
    with pytest.raises(GrainflowInputError, match="temperature"):
        ElasticGas(0.1, -1.0)


def test_the_kinetic_stress_anisotropy_vanishes_at_both_limits():
    k = np.array([1e-4, 0.3, 1e5]) / PAPER_GAS.mean_free_path
    r = response(k, PAPER_GAS)
    assert abs(r.stress_anisotropy[0]) < 1e-8 and abs(r.stress_anisotropy[2]) < 1e-6
    assert abs(r.stress_anisotropy[1]) > 1e-5  # a Burnett-order normal-stress difference between


def test_a_speed_independent_rate_makes_the_quadrature_solver_the_analytic_one(monkeypatch):
    # relaxation="hard-sphere" solves the model on a velocity quadrature with a drifting reference;
    # with g(c) = 1 the drift vanishes and it must give the closed-form solver's numbers
    import grainflow.theory.response as module

    for dim, options in ((2, {}), (3, {"pressure": "enskog", "transport": "enskog"})):
        gas = DeltaModel(0.85, 0.1643, 0.028 if dim == 2 else 0.2, dim=dim, **options)
        k = np.array([1e-3, 0.3, 3.0, 300.0]) / gas.mean_free_path
        closed = response(k, gas, sonine={3: -0.02})
        monkeypatch.setattr(module, "hard_sphere_rate", lambda c, d: np.ones_like(np.asarray(c, dtype=float)))
        quadrature = response(k, gas, sonine={3: -0.02}, relaxation="hard-sphere")
        monkeypatch.undo()
        assert np.allclose(quadrature.n1, closed.n1, rtol=1e-8)
        assert np.allclose(quadrature.T1, closed.T1, rtol=0, atol=1e-8 * np.abs(closed.T1).max())
        assert np.allclose(quadrature.q, closed.q, rtol=0, atol=1e-8 * np.abs(closed.q).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_the_hard_sphere_rate_keeps_both_limits(dim):
    from grainflow.theory.response import hard_sphere_rate

    # g(c) = <|c - c'|>: <|c'|> at rest, ~c when fast (checked by Monte Carlo)
    rng = np.random.default_rng(5)
    cprime = rng.normal(size=(400_000, dim)) / math.sqrt(2)
    for c in (0.0, 0.7, 2.0):
        mc = np.linalg.norm(cprime - np.array([c] + [0.0] * (dim - 1)), axis=1).mean()
        assert hard_sphere_rate(c, dim) == pytest.approx(mc, rel=4e-3)
    gas = DeltaModel(0.85, 0.1643, 0.05, dim=dim)
    lam = gas.mean_free_path
    hs = response(np.array([1e-4, 1e-3, 1e4]) / lam, gas, relaxation="hard-sphere")
    ns = response(np.array([1e-4, 1e-3]) / lam, gas, closure="navier-stokes")
    # mu matched: n1 and q as Navier-Stokes at small k lambda; free streaming at large k lambda
    assert np.allclose(hs.n1[:2], ns.n1, rtol=1e-6) and np.allclose(hs.q[:2], ns.q, rtol=2e-3)
    assert hs.n1[2] == pytest.approx(hs.n1_free_streaming, rel=1e-4)
    assert hs.T1[2] == pytest.approx(hs.T1_free_streaming, rel=1e-3)


def test_on_cells_is_the_staircase_potential_measured_on_cells():
    # an independent construction: the cell-constant W on a fine periodic grid, a response kernel
    # R(q) applied by FFT, the result averaged over the cells and projected on cos(k x_cells)
    from grainflow.kinetics import on_cells

    def kernel(q):
        return -1.0 / (1.0 + 0.3 * q**2), 0.2 * q**2 / (1 + q**2)

    L, h, mode, sub = 40.0, 1.0, 3, 64
    k = 2 * math.pi * mode / L
    cells = int(L / h)
    x = (np.arange(cells * sub) + 0.5) * h / sub
    centres = (np.arange(cells) + 0.5) * h
    W = np.cos(k * centres[(x // h).astype(int)])
    q = 2 * math.pi * np.fft.fftfreq(x.size, d=h / sub)
    expected = []
    for part in (0, 1):
        field = np.fft.ifft(np.fft.fft(W) * kernel(np.abs(q))[part]).real
        per_cell = field.reshape(cells, sub).mean(axis=1)
        expected.append(2 / cells * np.sum(per_cell * np.cos(k * centres)))
    n1, T1 = on_cells([k], h, kernel)
    assert n1[0] == pytest.approx(expected[0], rel=2e-3) and T1[0] == pytest.approx(expected[1], rel=5e-3)
    # an ideal gas's k-independent response is unchanged (the weights sum to 1)
    flat = on_cells([0.3, 1.1], 1.0, lambda q: (np.full(q.size, -2.0), np.zeros(q.size)))
    assert np.allclose(flat[0], -2.0, rtol=1e-12)


def test_the_3d_elastic_control_is_the_enskog_structure_on_md_cells():
    # the stored MD records (docs/data/response/response3d_elastic): the dense elastic gas's |n1|
    # grows with k by the cell-constant W's harmonics (S(q ~ 2 pi/h) ~ 1 > S(k)) more than by S(k)
    import json
    from pathlib import Path

    from grainflow.kinetics import on_cells

    folder = Path(__file__).resolve().parents[2] / "docs" / "data" / "response" / "response3d_elastic"
    records = sorted((json.loads(p.read_text()) for p in folder.glob("M*.json")), key=lambda d: d["k"])
    assert len(records) >= 4
    for d in records:
        gas = ElasticGas(d["density"], d["temperature"], dim=3, pressure="enskog")
        n1_cells, _ = on_cells([d["k"]], 1.0, lambda q, gas=gas: (response(q, gas).n1, response(q, gas).T1))
        bare = response([d["k"]], gas).n1[0]
        assert abs(d["n_response"] - n1_cells[0]) < 2.5 * d["n_response_err"], d["mode"]
        if d["mode"] == 6:  # without the staircase the structure misses MD by 14 errors
            assert abs(d["n_response"] - bare) > 10 * d["n_response_err"]


def test_the_thermal_response_removes_the_equilibrium_structure():
    from grainflow.kinetics import thermal_response

    k = np.array([0.01, 0.5, 1.0])
    elastic = response(k, ElasticGas(0.2, 1.0, dim=3, pressure="enskog"))
    flat = thermal_response(elastic)  # equilibrium: only the k -> 0 value is left
    assert np.allclose(flat.n1, response([0.0], elastic.gas).n1[0], rtol=1e-12)
    dilute = response(k, PAPER_GAS)  # an ideal-gas equation of state: no structure to remove
    assert np.allclose(thermal_response(dilute).n1, dilute.n1, rtol=1e-12)

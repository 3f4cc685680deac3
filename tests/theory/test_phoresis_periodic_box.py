"""Self-phoresis in the box MD simulates (theory.phoresis_cell, phoresis_md.predict): the
periodic Stokeslet, the held-array flow against the isolated sphere and the Sangani-Acrivos
drag, the cell quadrature against the unbounded solver, the approach to the unbounded
value as the box grows, the resolved radial quadrature, the Enskog gas, bad input."""

import math

import numpy as np
import pytest

from grainflow.errors import GrainflowError, GrainflowInputError
from grainflow.experiments.phoresis import GASES, predict, taper_to_zero
from grainflow.potentials import dipole as dipole_potential
from grainflow.potentials import janus as janus_potential
from grainflow.theory import phoresis as ph
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.phoresis import periodic_box as pc

GAS = dict(alpha=0.85, delta=0.1643, density=0.2)


def test_the_ewald_sum_does_not_depend_on_its_splitting():
    L = (14.0, 14.0, 17.0)
    fine, coarse = pc.PeriodicStokeslet(L, tol=1e-11), pc.PeriodicStokeslet(L, tol=1e-7)
    assert fine.a != coarse.a
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 14, (6, 3)), rng.uniform(0, 14, (5, 3))
    a, b = fine.pair_matrix(x, y), coarse.pair_matrix(x, y)
    assert np.abs(a - b).max() < 1e-5 * np.abs(a).max()
    # periodic in every direction, and symmetric O(d) = O(-d)
    np.testing.assert_allclose(fine.pair_matrix(x + np.array(L), y), a, atol=1e-9)
    np.testing.assert_allclose(fine.pair_matrix(y, x).transpose(2, 3, 0, 1), a, atol=1e-9)


@pytest.mark.parametrize("boundary", ["no-slip", "slip"])
def test_fundamental_solutions_reproduce_the_isolated_sphere(boundary):
    """With the plain Oseen tensor the fitted flow must be the exact U (I - T) of a held sphere."""
    R = 3.0
    flow = pc.array_flow((20.0,) * 3, R, boundary=boundary, n_sources=80, oseen_only=True)
    x = flow.centre + np.array([[0, 0, 3.5], [1.0, 2.0, 2.9], [5.0, -1.0, 0.5], [-3, 3, 3.0]])
    exact = np.eye(3)[None] - pc.translation_flow(x, flow.centre, R, boundary)
    assert np.abs(flow.M(x) - exact).max() < 2e-3
    np.testing.assert_allclose(np.diag(flow.mean_velocity), 1.0, rtol=1e-4)


@pytest.mark.parametrize("R,L", [(6.0, 24.0), (3.0, 24.0)])
def test_array_drag_matches_sangani_acrivos(R, L):
    """The no-slip sphere in the cell against Sangani & Acrivos's simple cubic array series;
    (6, 24) is the MD's box (volume fraction 0.0654, K = 2.842)."""
    c = 4 / 3 * math.pi * R**3 / L**3
    K = pc.array_drag((L,) * 3, R, n_sources=80)
    assert K == pytest.approx(pc.sangani_acrivos_drag(c), rel=2e-3)
    if R == 6.0:
        assert K == pytest.approx(2.842, abs=0.003)


def small_heat(W, R=3.0, outer=6.0, gas=None):
    m = DeltaModel(0.85, 0.1643, 0.2, dim=3) if gas is None else gas
    s = m.reference_state()
    return m, s, ph.heat_potential(W, radius=R, xi=s.xi, gamma=s.gamma, r_max=outer)


@pytest.mark.parametrize("boundary", ["no-slip", "slip"])
def test_the_cell_quadrature_reproduces_the_unbounded_solver(boundary):
    W = taper_to_zero(janus_potential(1.0, 1.0, 3.0), inner=4.5, outer=6.0)
    m, s, heat = small_heat(W)
    cell = pc.box_prediction(W, heat, lengths=(14.0,) * 3, boundary=boundary, eta=m.eta0, n_sources=60, angular=6)
    unb = ph.velocities(W, radius=3.0, xi=s.xi, gamma=s.gamma, eta=m.eta0, boundary=boundary, r_max=6.0).V
    np.testing.assert_allclose(cell.velocity_unbounded_quadrature, unb, rtol=1e-4, atol=1e-6 * abs(unb[2]))
    # the images slow the intruder down, and leave it on its axis
    assert 0.5 < cell.velocity[2] / unb[2] < 1.0
    assert abs(cell.velocity[0]) < 1e-2 * abs(cell.velocity[2])  # 60 sources: the residual's level


def test_the_periodic_velocity_tends_to_the_unbounded_one_as_the_box_grows():
    W = taper_to_zero(janus_potential(1.0, 1.0, 3.0), inner=4.5, outer=6.0)
    m, s, heat = small_heat(W)
    unb = ph.velocities(W, radius=3.0, xi=s.xi, gamma=s.gamma, eta=m.eta0, r_max=6.0).V[2]
    gaps = []
    for L in (14.0, 21.0, 32.0):
        cell = pc.box_prediction(W, heat, lengths=(L,) * 3, eta=m.eta0, n_sources=50, angular=6, radial_order=4)
        gaps.append(1 - cell.velocity[2] / unb)
    assert gaps[0] > gaps[1] > gaps[2] > 0
    # the leading image correction of a force-free cluster falls off at least as 1/L
    assert gaps[2] < gaps[0] * (14.0 / 32.0) * 1.2


def test_the_tapered_janus_w_is_resolved_where_the_kink_is_a_panel_edge():
    """The issue's numbers: with panel edges at the taper's ends the quick point converges
    (no-slip 2.189e-3, slip 6.62e-3 with the ideal gas); inside a panel the kink cost 50 %."""
    R, L = 6.0, 24.0
    free = L**3 - 4 / 3 * math.pi * R**3
    m = DeltaModel(0.85, 0.1643, round(0.2 * free) / free, dim=3)
    s = m.reference_state()
    W = taper_to_zero(janus_potential(4.0, 1.0, R), inner=8.5, outer=11.0)
    assert W.breakpoints == (8.5, 11.0)
    res = {b: ph.velocities(W, radius=R, xi=s.xi, gamma=s.gamma, eta=m.eta0, boundary=b, r_max=11.0)
           for b in ("no-slip", "slip")}
    assert res["no-slip"].V[2] == pytest.approx(2.189e-3, rel=1e-3)
    assert res["slip"].V[2] == pytest.approx(6.62e-3, rel=2e-3)
    assert res["no-slip"].quadrature_error < 1e-3

    def hidden(r, t, p):  # the same W without its breakpoints
        return W(r, t, p)
    with pytest.raises(ph.QuadratureError, match="breakpoints"):
        ph.velocities(hidden, radius=R, xi=s.xi, gamma=s.gamma, eta=m.eta0, r_max=11.0)
    assert issubclass(ph.QuadratureError, GrainflowError)
    loose = ph.velocities(hidden, radius=R, xi=s.xi, gamma=s.gamma, eta=m.eta0, r_max=11.0, quadrature_tol=None)
    assert loose.quadrature_error > 0.1


def test_a_kinked_w_gives_the_same_velocity_in_the_rho_and_rho_hat_forms(monkeypatch):
    """A C0 kink puts a delta function into lap W: the rho_hat form (xi < R) needs its jump
    term. Both forms at the same xi must agree."""
    def W(r, t, p):
        r = np.asarray(r, dtype=float)
        return np.clip(2.0 - r, 0, None) * (1 + np.cos(t)) * np.exp(-r)
    args = dict(radius=1.0, xi=0.7, gamma=1.0, eta=1.0, r_max=3.0, breakpoints=[2.0])
    hat = ph.velocities(W, **args).V[2]
    from grainflow.theory.phoresis import heat

    assert heat._HAT_BELOW * 1.0 > 0.7  # the default form at xi = 0.7, R = 1 is rho_hat
    monkeypatch.setattr(heat, "_HAT_BELOW", 0.5)  # now the plain rho form
    plain = ph.velocities(W, **args).V[2]
    assert hat == pytest.approx(plain, rel=1e-6)


def test_enskog_factors():
    """Dilute limit 1; at n = 0.2 (3D) the Chapman-Cowling factors from an independent formula."""
    for transport in ("dilute", "enskog"):
        f = DeltaModel(0.85, 0.1643, 1e-6, dim=3, transport=transport).enskog_factors
        assert all(v == pytest.approx(1.0, rel=1e-4) for v in f.values()), f
    m = DeltaModel(0.85, 0.1643, 0.2, dim=3, transport="enskog")
    phi = math.pi * 0.2 / 6
    chi = (1 - phi / 2) / (1 - phi) ** 3
    bn = 2 * math.pi * 0.2 / 3
    f = m.enskog_factors
    assert f["eta"] == pytest.approx(bn * (1 / (bn * chi) + 0.8 + 0.7614 * bn * chi), rel=1e-12)
    assert f["kappa"] == pytest.approx(bn * (1 / (bn * chi) + 1.2 + 0.7574 * bn * chi), rel=1e-12)
    dilute = DeltaModel(0.85, 0.1643, 0.2, dim=3)
    assert m.eta0 == pytest.approx(f["eta"] * dilute.eta0)
    assert m.G_T == pytest.approx(chi * dilute.G_T)
    assert m.steady_temperature == dilute.steady_temperature
    assert m.mean_free_path == pytest.approx(dilute.mean_free_path / chi)
    with pytest.raises(GrainflowInputError, match="transport"):
        DeltaModel(0.85, 0.1643, 0.2, transport="dense")


def test_predict_for_the_quick_point_and_its_gases():
    """The gas at packing 0.105: the Enskog gas lowers the prediction (issue 27: gamma 5.64e-3
    -> 1.67e-3 with the Enskog pressure)."""
    W = janus_potential(4.0, 1.0, 6.0)
    ideal = predict(W, radius=6.0, box=24.0, **GAS, gas="ideal", periodic=False)
    press = predict(W, radius=6.0, box=24.0, **GAS, gas="enskog-pressure", periodic=False)
    assert ideal.gamma == pytest.approx(5.64e-3, rel=1e-3) and press.gamma == pytest.approx(1.665e-3, rel=1e-3)
    assert ideal.velocity[2] == pytest.approx(2.190e-3, rel=1e-3)
    assert press.velocity[2] == pytest.approx(6.49e-4, rel=2e-3)
    assert ideal.taper == [8.5, 11.0] and ideal.n_particles == 2584 and ideal.quadrature_error < 1e-3
    d = ideal.to_dict()
    for key in ("velocity", "velocity_unbounded", "quadrature_error", "xi", "gamma", "eta", "gas", "periodic"):
        assert key in d
    assert set(GASES) == {"enskog", "enskog-pressure", "ideal"}
    # the pure dipole: no O(W^2) velocity at all
    dip = predict(dipole_potential(3.0, 6.0), radius=6.0, box=24.0, **GAS, periodic=False)
    assert dip.velocity == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("kwargs,match", [
    (dict(W=lambda r, t, p: np.nan * r), "finite"),
    (dict(taper=(5.0, 13.0)), "taper"),
    (dict(taper=(7.0,)), "taper"),
    (dict(radius=12.0), "radius"),
    (dict(gas="dense"), "gas"),
    (dict(periodic="yes"), "periodic"),
    (dict(boundary="rough"), "boundary"),
    (dict(box=(24.0, 24.0)), "box"),
    (dict(W=3.0), "W must be a callable"),
])
def test_bad_input_to_predict_is_refused_by_name(kwargs, match):
    args = dict(W=janus_potential(4.0, 1.0, 6.0), radius=6.0, box=24.0, **GAS, periodic=False)
    args.update(kwargs)
    with pytest.raises(GrainflowInputError, match=match):
        predict(**args)


def test_the_equilibrium_control_predicts_no_motion():
    """alpha = 1, delta = 0: elastic grains in equilibrium; detailed balance, V = 0 for any W."""
    p = predict(janus_potential(4.0, 1.0, 6.0), radius=6.0, box=24.0, alpha=1.0, delta=0.0, density=0.2,
                periodic=False)
    assert p.velocity == [0.0, 0.0, 0.0] and p.xi is None and p.gamma == 0.0
    # elastic Chapman-Enskog viscosity at T = 1 with the Enskog factor at packing 0.105
    assert p.eta == pytest.approx(5 / 16 / math.sqrt(math.pi) * DeltaModel(0.85, 0.1643, p.density, dim=3,
                                  transport="enskog").enskog_factors["eta"], rel=1e-12)
    with pytest.raises(GrainflowInputError, match="alpha|delta"):
        predict(janus_potential(), radius=6.0, box=24.0, alpha=1.0, delta=0.1, density=0.2, periodic=False)


def test_the_field_estimator_gives_the_theory_its_own_velocity():
    """The Stokes step applied to the theory's density on the MD cells returns the theory's
    periodic V (the estimator and the cell quadrature share nothing but M); a density that is
    a function of W alone drives nothing."""
    from grainflow.experiments.phoresis.fields import CellGeometry, FieldVelocity, theory_cell_fields

    R, L = 4.0, 16.0
    m = DeltaModel(0.85, 0.1643, 0.2, dim=3, pressure="enskog", transport="enskog")
    s = m.reference_state()
    W = taper_to_zero(janus_potential(4.0, 1.0, R), inner=5.5, outer=7.0)
    heat = ph.heat_potential(W, radius=R, xi=s.xi, gamma=s.gamma, r_max=7.0)
    flow = pc.array_flow((L,) * 3, R, n_sources=50, eta=m.eta0)
    cell = pc.box_prediction(W, heat, lengths=(L,) * 3, eta=m.eta0, flow=flow, angular=6)
    geom = CellGeometry([np.arange(16) + 0.5] * 3, 1.0, [8.0] * 3, R)
    est = FieldVelocity(W, flow, geom, exclude_layer=0.0)
    n = s.n0 + theory_cell_fields(heat, W, s, geom, lengths=(L,) * 3)["n"]
    assert est(n)[2] == pytest.approx(cell.velocity[2], rel=0.03)
    Wc = pc.W_at(W, geom.position, geom.centre)
    # the hydrostatic-like response (a smooth function of W, not a cubic) is absorbed by the fit
    # (measured 4.6 % of the theory's V at R = 4: the cells are 1 sigma, the analytic value is 0)
    assert abs(est(0.2 * np.exp(-0.4 * Wc))[2]) < 0.1 * abs(cell.velocity[2])


def test_predict_takes_a_response_through_its_screened_form():
    """predict(response=): the gas's Navier-Stokes response, given as a kinetics.Response, a table or a
    callable, is a Lorentzian and gives back the default prediction; the kinetic response (Enskog
    structure, not a Lorentzian) is fitted with its rms reported."""
    from grainflow.experiments.phoresis import GASES
    from grainflow.kinetics import response

    W = janus_potential(4.0, 1.0, 6.0)
    base = predict(W, radius=6.0, box=24.0, **GAS, periodic=False)
    gas = DeltaModel(GAS["alpha"], GAS["delta"], base.density, dim=3, **GASES["enskog"])
    k = np.geomspace(1e-3, 3.0, 400)
    ns = response(k, gas, closure="navier-stokes")
    # a table is interpolated linearly (1e-4 of n1 on this grid); a callable is exact
    for given, tol in ((ns, 1e-3), ({"k": k, "n1": ns.n1}, 1e-3),
                       (lambda q: response(q, gas, closure="navier-stokes").n1, 1e-6)):
        p = predict(W, radius=6.0, box=24.0, **GAS, periodic=False, response=given)
        assert p.gamma == pytest.approx(base.gamma, rel=tol) and p.xi == pytest.approx(base.xi, rel=tol)
        assert p.velocity[2] == pytest.approx(base.velocity[2], rel=3 * tol) and p.response_fit["rms"] < tol
    # the dense gas's kinetic response carries the equilibrium structure (no screened form: refused);
    # net of it, its screened form fits to ~1 % and moves the prediction
    with pytest.raises(GrainflowInputError, match="thermal_response"):
        predict(W, radius=6.0, box=24.0, **GAS, periodic=False, response=response(k, gas))
    from grainflow.kinetics import thermal_response

    kinetic = predict(W, radius=6.0, box=24.0, **GAS, periodic=False, response=thermal_response(response(k, gas)))
    assert 1e-4 < kinetic.response_fit["rms"] < 0.03 and 0.5 < kinetic.gamma / base.gamma < 1
    with pytest.raises(GrainflowInputError, match="cover"):
        predict(W, radius=6.0, box=24.0, **GAS, periodic=False, response={"k": [0.5, 0.6], "n1": [-0.1, -0.1]})

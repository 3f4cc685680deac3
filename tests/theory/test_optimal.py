"""theory.optimal (issue 30): the quadratic form of the O(W^2) flow, checked against the
forward solver and against brute force, its top eigenpair, the u_kin ascent and the max norm."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.theory.optimal.convection import (
    _dot,
    _target_array,
    _velocity,
    fourier_basis,
    optimal_convection,
    pairing_matrix,
)
from grainflow.theory.periodic import solve

COEFF = dict(xi=3.0, gamma=1.0, eta0=1.0)
L = (60.0, 30.0)


def _amplitude(basis, c, t):
    u = _velocity(solve(basis.field(c), basis.lengths, **COEFF), len(basis.lengths))
    return _dot(u, t) / _dot(t, t)


def test_the_basis_is_orthonormal_in_the_mean_square():
    b = fourier_basis(L, 2)
    assert b.size == 24
    gram = np.tensordot(b.values, b.values, axes=([1, 2], [1, 2])) / b.values[0].size
    assert np.allclose(gram, np.eye(b.size), atol=1e-12)


@pytest.mark.parametrize("lengths", [L, (30.0, 20.0, 15.0)])
def test_the_quadratic_form_is_the_forward_solver_and_its_brute_force_polarisation(lengths):
    b = fourier_basis(lengths, 1 if len(lengths) == 3 else 2)
    rng = np.random.default_rng(4)
    t = _velocity(solve(b.field(rng.normal(size=b.size)), lengths, **COEFF), len(lengths))  # a flow as target
    M = pairing_matrix(b, t, **COEFF) / _dot(t, t)
    S = 0.5 * (M + M.T)
    for _ in range(3):  # c^T S c is the solver's amplitude for any W
        c = rng.normal(size=b.size)
        assert c @ S @ c == pytest.approx(_amplitude(b, c, t), rel=1e-10)
    # brute force: S_ij = (A(e_i + e_j) - A(e_i) - A(e_j)) / 2 from forward solves alone
    e = np.eye(b.size)
    pairs = [(0, 1), (2, 5), (3, 3), (b.size - 1, 0)]
    for i, j in pairs:
        brute = (_amplitude(b, e[i] + e[j], t) - _amplitude(b, e[i], t) - _amplitude(b, e[j], t)) / 2
        if i == j:
            brute = _amplitude(b, e[i], t)
        assert S[i, j] == pytest.approx(brute, abs=1e-12 * np.abs(S).max())


def test_no_unit_w_beats_the_top_eigenvalue_along_the_two_mode_flow():
    opt = optimal_convection(L, modes=2, target="two-mode", **COEFF)
    b = fourier_basis(L, 2)
    t = _target_array("two-mode", b)
    assert opt.amplitude == pytest.approx(opt.eigenvalues[-1], rel=1e-10)
    rng = np.random.default_rng(0)
    for _ in range(30):
        c = rng.normal(size=b.size)
        assert _amplitude(b, c / np.linalg.norm(c), t) <= opt.amplitude * (1 + 1e-10)
    # the two-mode W itself is one unit W: the gain is at least 1
    assert opt.amplitude_gain >= 1.0 and opt.rms_W == pytest.approx(1.0, rel=1e-12)


def test_the_ukin_gradient_is_the_derivative():
    b = fourier_basis(L, 1)
    rng = np.random.default_rng(2)
    c = rng.normal(size=b.size)
    def f(v):
        u = _velocity(solve(b.field(v), L, **COEFF), 2)
        return _dot(u, u), u
    value, u = f(c)
    G = pairing_matrix(b, u, **COEFF)
    grad = 2 * (G + G.T) @ c
    h = 1e-6
    numeric = np.array([(f(c + h * e)[0] - f(c - h * e)[0]) / (2 * h) for e in np.eye(b.size)])
    assert np.allclose(grad, numeric, rtol=1e-6, atol=1e-9 * np.abs(grad).max())


def test_the_ukin_ascent_beats_the_two_mode_w_and_random_w():
    opt = optimal_convection(L, modes=2, **COEFF)
    assert opt.check_relative_error < 1e-10
    assert opt.u_kin > opt.u_kin_two_mode and opt.gain > 1
    b = fourier_basis(L, 2)
    rng = np.random.default_rng(7)
    for _ in range(10):
        c = rng.normal(size=b.size)
        ds = solve(b.field(c / np.linalg.norm(c)), L, **COEFF)
        assert ds.attrs["u_kin"] <= opt.u_kin * (1 + 1e-8)


def test_the_square_box_two_mode_w_drives_nothing_and_the_optimum_does():
    opt = optimal_convection((30.0, 30.0), modes=2, **COEFF)
    assert opt.u_kin_two_mode < 1e-12 and opt.u_kin > 0.1
    assert math.isinf(opt.gain) and opt.to_dict()["gain"] is None
    json.dumps(opt.to_dict(), allow_nan=False)


def test_the_max_norm_optimum_has_max_w_one_and_beats_the_two_mode_w_of_max_one():
    opt = optimal_convection(L, modes=1, norm="max", **COEFF)
    assert opt.max_abs_W == pytest.approx(1.0, rel=1e-12)
    assert opt.u_kin > opt.u_kin_two_mode
    l2 = optimal_convection(L, modes=1, norm="l2", **COEFF)
    # max |W| = 1 allows rms < 1 only: the l2 optimum rescaled to max 1 is no better
    assert opt.u_kin >= l2.u_kin / l2.max_abs_W**2 * (1 - 1e-6)


@pytest.mark.parametrize("kwargs, word", [
    (dict(modes=0), "modes"), (dict(modes=1.5), "modes"), (dict(norm="l1"), "norm"), (dict(xi=0.0), "xi"),
    (dict(xi=-1.0), "xi"), (dict(target=np.zeros((2, 3, 3))), "target"), (dict(target="dipole"), "target"),
    (dict(starts=0), "starts"), (dict(seed=-1), "seed"),
])
def test_bad_input_is_refused_by_name(kwargs, word):
    args = dict(modes=1, **COEFF)
    args.update(kwargs)
    with pytest.raises(GrainflowInputError, match=word):
        optimal_convection(L, **args)


def test_cli_json_and_netcdf(tmp_path):
    out = tmp_path / "opt.nc"
    result = CliRunner().invoke(app, ["optimal", "convection", "--lx", "60", "--ly", "30", "--modes", "1",
                                      "--target", "two-mode", "--json", "--out", str(out)])
    assert result.exit_code == 0, result.output
    d = json.loads(result.output)
    # with modes = 1 the two-mode W is itself the optimum along its own flow (gain 1)
    assert d["objective"] == "target" and d["amplitude_gain"] == pytest.approx(1.0, rel=1e-9) and out.exists()
    bad = CliRunner().invoke(app, ["optimal", "convection", "--modes", "0"])
    assert bad.exit_code != 0 and "modes" in bad.output


def test_the_intruder_form_is_the_forward_solver_and_no_w_beats_its_eigenvalue():
    from grainflow.theory.optimal.intruder import _radial_gram, optimal_intruder
    from grainflow.theory.phoresis import Multipoles, velocities

    opt = optimal_intruder(xi=0.85, lmax=1, radial_basis=(0.5, 1.0))
    assert opt.check_relative_error < 1e-10 and opt.quadrature_error < 1e-6
    # the Janus W of the same norm is Fig. 2's value at xi/R = 0.85 (7.97e-4 W0^2 gamma/eta) over its norm^2
    assert opt.speed_janus * math.exp(-2) * (16 * math.pi / 3) * 1.25 == pytest.approx(7.968e-4, rel=2e-3)
    assert opt.gain > 1
    scales = np.array(opt.radial_scales)
    gram = np.kron(np.eye(2), _radial_gram(scales, 1.0))
    rng = np.random.default_rng(5)
    for _ in range(4):  # random unit-norm W never swims faster than the optimum
        c = rng.normal(size=4)
        c /= math.sqrt(c @ gram @ c)
        mp = Multipoles.from_mapping({(l, 0): (lambda r, row=c[2 * l:2 * l + 2]: sum(
            a * np.exp(-(r - 1.0) / s) for a, s in zip(row, scales, strict=True))) for l in range(2)})
        v = velocities(mp, radius=1.0, xi=0.85, gamma=1.0, eta=1.0, r_max=1.0 + 40.0, estimate_error=False)
        assert abs(v.V[2]) <= opt.speed * (1 + 1e-9)


def test_no_non_axisymmetric_w_beats_the_intruder_optimum():
    # l <= 2 is closed under rotations: the best |V| over it is the best V_z over the m blocks;
    # a random W with m = -2 .. 2 (rotated at random by its coefficients) never beats it
    from grainflow.theory.optimal.intruder import _radial_gram, optimal_intruder
    from grainflow.theory.phoresis import Multipoles, velocities

    opt = optimal_intruder(xi=0.85, lmax=2, radial_basis=(1.0,))
    assert [b["m"] for b in opt.speed_by_m] == [0, 1] and opt.speed == pytest.approx(max(
        b["speed"] for b in opt.speed_by_m), rel=1e-9)
    norm2 = float(_radial_gram(np.array([1.0]), 1.0)[0, 0])
    rng = np.random.default_rng(8)
    for _ in range(3):
        mapping, total = {}, 0.0
        for l in range(3):
            for m in range(-l, l + 1):
                if m < 0:
                    continue
                a = complex(rng.normal(), rng.normal() if m > 0 else 0.0)
                mapping[(l, m)] = (lambda r, a=a: a * np.exp(-(r - 1.0)))
                if m > 0:  # real W: w_l,-m = (-1)^m conj(w_lm)
                    mapping[(l, -m)] = (lambda r, a=a, m=m: (-1) ** m * np.conj(a) * np.exp(-(r - 1.0)))
                total += abs(a) ** 2 * (2 if m > 0 else 1)
        v = velocities(Multipoles.from_mapping(mapping), radius=1.0, xi=0.85, gamma=1.0, eta=1.0, r_max=41.0,
                       estimate_error=False)
        assert np.linalg.norm(v.V) / (total * norm2) <= opt.speed * (1 + 1e-9)


@pytest.mark.parametrize("kwargs, word", [
    (dict(xi=0.0), "xi"), (dict(xi=1.0, lmax=0), "lmax"), (dict(xi=1.0, radial_basis=(-1.0,)), "radial_basis"),
    (dict(xi=1.0, radial_basis=(1.0, 1.0)), "radial_basis"), (dict(xi=1.0, radial_basis=(100.0,)), "radial_basis"),
    (dict(xi=1.0, radial_basis="1"), "radial_basis"), (dict(xi=1.0, boundary="rough"), "boundary"),
    (dict(xi=1.0, norm="max"), "norm"), (dict(xi=1.0, radius=-1.0), "radius"),
])
def test_the_intruder_refuses_bad_input_by_name(kwargs, word):
    from grainflow.theory.optimal import optimal_intruder

    with pytest.raises(GrainflowInputError, match=word):
        optimal_intruder(**kwargs)


def test_cli_intruder_json():
    result = CliRunner().invoke(app, ["optimal", "intruder", "--xi", "2", "--lmax", "1", "--radial-basis", "1",
                                      "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.output)
    # with the Janus profile alone (s = 1, l <= 1) the optimum cannot be slower than the Janus W
    assert d["gain"] >= 1 - 1e-9 and d["xi_over_R"] == 2.0


def test_the_active_particle_optimum_with_l_le_1_is_the_analytic_one():
    # V_z = h a00 a10 over a00^2 + a10^2 = 1: the optimum is a00 = +-a10 = 1/sqrt(2), and Fig. E's
    # A0 (1 + cos theta) (a00 = sqrt(4 pi), a10 = sqrt(4 pi / 3)) reaches 3/(4 sqrt 3) of it:
    # the gain is 2/sqrt(3) exactly
    from grainflow.theory.optimal import optimal_active_particle

    opt = optimal_active_particle(xi=0.85, lmax=1)
    assert abs(opt.coefficients[0]) == pytest.approx(abs(opt.coefficients[1]), rel=1e-9)
    assert opt.gain == pytest.approx(2 / math.sqrt(3), rel=1e-9) and opt.check_relative_error < 1e-10
    more = optimal_active_particle(xi=0.85, lmax=3)
    assert more.gain >= opt.gain * (1 - 1e-12)
    with pytest.raises(GrainflowInputError, match="lmax"):
        optimal_active_particle(xi=0.85, lmax=0)


def test_active_particle_velocity_takes_any_axisymmetric_activity():
    from grainflow.theory.phoresis import active_particle_velocity

    fig_e = active_particle_velocity(0.85)
    same = active_particle_velocity(0.85, activity={0: math.sqrt(4 * math.pi), 1: math.sqrt(4 * math.pi / 3)})
    assert np.allclose(fig_e.V, same.V, rtol=1e-12, atol=0)
    with pytest.raises(GrainflowInputError, match="activity"):
        active_particle_velocity(0.85, activity={0: 1.0}, a00=1.0)

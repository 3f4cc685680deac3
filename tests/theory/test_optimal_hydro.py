"""theory.optimal.hydro (issue 37): the W whose nonlinear steady flow is strongest. The exact
gradient against central differences of full solves, the O(W^2) limit at small rms, the net
current of a ratchet W, the validity radius of the O(W^2) design, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.optimal import optimal_convection
from grainflow.theory.optimal.convection import fourier_basis
from grainflow.theory.optimal.hydro import (
    HydroFlow,
    hydro_gains,
    optimal_convection_hydro,
    perturbative_validity,
)

GAS = DeltaModel(0.85, 0.1643, 0.028)
L = (120.0, 30.0)
SHAPE = (16, 8)


@pytest.fixture(scope="module")
def perturbative():
    return optimal_convection(L, modes=1, state=GAS.reference_state())


@pytest.mark.parametrize("mean_flow", [True, False])
def test_the_gradient_is_the_derivative_of_full_solves(perturbative, mean_flow):
    basis = fourier_basis(L, 1, shape=SHAPE)
    flow = HydroFlow(basis, GAS, n0=GAS.density, shape=SHAPE, mean_flow=mean_flow)
    c = 0.4 * perturbative.coefficients / np.linalg.norm(perturbative.coefficients)
    solved = flow.solve(basis.field(c))
    g = flow.u_kin_squared_gradient(solved)
    d = np.random.default_rng(3).normal(size=basis.size)
    d /= np.linalg.norm(d)
    h = 1e-3
    plus = flow.solve(basis.field(c + h * d)).objective(mean_flow) ** 2
    minus = flow.solve(basis.field(c - h * d)).objective(mean_flow) ** 2
    fd = (plus - minus) / (2 * h)
    assert g @ d == pytest.approx(fd, rel=2e-3)
    # the objective: u_kin with the mean flow, or relative to it (never larger)
    assert solved.u_kin_relative <= solved.u_kin
    assert solved.u_kin == pytest.approx(float(solved.dataset.attrs["u_kin"]), rel=1e-12)


def test_at_small_rms_the_perturbative_optimum_holds_and_the_ascent_beats_it(perturbative):
    # at rms 0.05 the O(W^2) optimum's nonlinear flow (relative to the net current) is its
    # O(W^2) flow within 2 %; the ascent on the nonlinear flow still finds more (a ratchet
    # W's current drives a flow of the same order, which the O(W^2) theory has no room for)
    r = optimal_convection_hydro(L, GAS, rms=0.05, modes=1, shape=SHAPE, maxiter=1, mean_flow=False)
    assert r.model == "hydro" and r.objective == "u_kin_relative"
    start = r.starts[0]
    assert start["start"] == "the O(W^2) optimum"
    assert start["u_kin_start"] == pytest.approx(perturbative.u_kin * 0.05**2, rel=0.02)
    assert r.u_kin_two_mode == pytest.approx(perturbative.u_kin_two_mode * 0.05**2, rel=0.02)
    assert r.gain >= start["u_kin_start"] / r.u_kin_two_mode * (1 - 1e-9)
    assert r.rms_W == pytest.approx(0.05, rel=1e-12)


def test_the_ascent_never_loses_to_its_starts_and_reports_the_net_current():
    r = optimal_convection_hydro(L, GAS, rms=0.3, modes=1, shape=SHAPE, maxiter=2)
    assert [s["start"] for s in r.starts] == ["the O(W^2) optimum", "the two-mode W"]
    assert all(r.u_kin >= s["u_kin_start"] * (1 - 1e-9) for s in r.starts)
    # the two-mode W is symmetric under x -> -x: no net current; the optimum breaks it
    assert r.gain > 1.0
    assert len(r.mean_flow) == 2 and all(math.isfinite(u) for u in r.mean_flow)
    d = r.to_dict()
    assert d["model"] == "hydro" and d["rms"] == 0.3 and d["hydro_solves"] == r.hydro_solves > 0


def test_the_perturbative_design_has_a_validity_radius():
    v = perturbative_validity(L, GAS, modes=1, shape=SHAPE, rms_range=(0.02, 1.0), tolerance=0.1)
    assert v["level"] == 0.9 and 0.02 < v["rms"] < 1.0
    ratios = dict(sorted(v["ratios"].items()))
    # the ratio (nonlinear flow relative to the net current / O(W^2) flow, of the O(W^2)
    # optimum) is near 1 at 0.02 and leaves the band by 1
    assert ratios[0.02] == pytest.approx(1.0, abs=0.1)
    assert not 0.9 <= ratios[1.0] <= 1 / 0.9
    assert set(v["currents"]) == set(v["ratios"])


def test_bad_input_is_refused_before_any_solve():
    with pytest.raises(GrainflowInputError, match="rms"):
        optimal_convection_hydro(L, GAS, rms=-1.0)
    with pytest.raises(GrainflowInputError, match="2D"):
        optimal_convection_hydro((60.0, 30.0, 30.0), GAS, rms=0.5)
    with pytest.raises(GrainflowInputError, match="gas must be a DeltaModel"):
        optimal_convection_hydro(L, {"alpha": 0.85}, rms=0.5)
    with pytest.raises(GrainflowInputError, match="rms_range"):
        perturbative_validity(L, GAS, rms_range=(1.0, 0.1))
    with pytest.raises(GrainflowInputError, match="rms"):
        hydro_gains(L, GAS, rms=())


def test_the_build_up_time_of_the_two_mode_flow():
    from grainflow.theory.optimal import reference_potential
    from grainflow.theory.optimal.hydro import build_up_time

    W = 0.3 * reference_potential(L, "l2", SHAPE)
    b = build_up_time(W, L, GAS, shape=SHAPE, chunk=50.0, t_max=3000.0)
    # the march from rest reaches 1 - 1/e of the steady (Newton) u_kin, with no net current
    assert b["time"] is not None and 0 < b["time"] < 3000.0
    assert b["u_kin"][0] == 0.0 and max(b["u_kin"]) >= b["fraction"] * b["u_kin_steady"]
    assert abs(b["mean_flow_steady"][0]) < 1e-9 * max(b["u_kin_steady"], 1e-300) + 1e-12
    with pytest.raises(GrainflowInputError, match="fraction"):
        build_up_time(W, L, GAS, shape=SHAPE, fraction=1.5)


def test_cli_optimal_hydro(tmp_path):
    import json

    from typer.testing import CliRunner

    from grainflow.cli import app

    r = CliRunner().invoke(app, ["optimal", "hydro", "--lx", "120", "--ly", "30", "--modes", "1", "--nx", "16",
                                 "--ny", "8", "--rms", "0.3", "--maxiter", "1", "--json",
                                 "--plot", str(tmp_path / "W.png")])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["model"] == "hydro" and d["gain"] > 1 and (tmp_path / "W.png").stat().st_size > 0
    bad = CliRunner().invoke(app, ["optimal", "hydro-gains", "--rms", "x"])
    assert bad.exit_code != 0 and "--rms must be comma-separated numbers" in bad.output

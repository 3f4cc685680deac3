"""The heat flux and normal-stress difference of one mode's response, from sampled MD states
(experiments.fluxes, issue 35)."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.experiments.fluxes import _profiles, measure_fluxes


def test_slab_profiles_are_densities_of_the_sampled_sums():
    from grainflow.md import MDConfig

    config = MDConfig(n_particles=10, lengths=(4.0, 5.0), potential=None, w0=0.0)
    sums = np.zeros((6, 4))
    sums[0] = [10, 20, 30, 40]  # counts over 2 samples, slabs of volume 1 x 5
    sums[5] = sums[0] * 1.5  # kinetic energy: T = (2/D) 1.5 = 1.5
    sums[4] = [1.0, 2.0, 3.0, 4.0]
    p = _profiles({"sums": sums, "samples": 2}, config)
    assert np.allclose(p["n"], [1.0, 2.0, 3.0, 4.0]) and np.allclose(p["T"], 1.5)
    assert np.allclose(p["qx"], [0.1, 0.2, 0.3, 0.4])


def test_the_elastic_gas_carries_no_heat_flux_and_a_resumed_run_samples_nothing(tmp_path, monkeypatch):
    # equilibrium (alpha = 1, delta = 0): f = n(x) F_M at T = 1, so q = 0, P_xx = P_perp and the
    # kinetic P_xx1 = n1 T (the collisional pressure carries the rest of -n0 W): within their errors
    kwargs = dict(density=0.05, mode=2, w0=0.3, alpha=1.0, delta=0.0, realisations=3, duration=600.0,
                  interval=2.0, equilibrate=100.0, seed=4, workers=1, store=tmp_path / "store")
    f = measure_fluxes((120.0, 10.0), **kwargs)
    assert abs(f.q_response) < 3 * f.q_response_err + 1e-12
    assert abs(f.stress_anisotropy) < 3 * f.stress_anisotropy_err
    assert abs(f.j_response) < 3 * f.j_response_err + 1e-12
    assert f.pressure_xx == pytest.approx(f.n_response, abs=4 * math.hypot(f.pressure_xx_err, f.n_response_err))
    assert f.pressure_xx == pytest.approx(-f.density / 1.17, rel=0.05)  # 2D Henderson p_n at n = 0.05
    # the collisional parts (the engine, every collision): no heat flux, and the momentum balance
    # P_xx,kin + P_xx,coll = -n0 W closes
    assert abs(f.q_collisional) < 3 * f.q_collisional_err + 1e-12
    total = f.pressure_xx + f.pressure_xx_collisional
    assert total == pytest.approx(-f.density, abs=4 * math.hypot(f.pressure_xx_err, f.pressure_xx_collisional_err))
    assert len(list((tmp_path / "store" / "plus").glob("realisation_*.npz"))) == 3

    def refuse(*args, **kwargs):
        raise AssertionError("a resumed run sampled again")

    monkeypatch.setattr("grainflow.experiments.fluxes.sample_slabs", refuse)
    again = measure_fluxes((120.0, 10.0), **kwargs)
    assert again.q_response == f.q_response and again.stress_anisotropy == f.stress_anisotropy


@pytest.mark.parametrize("kwargs, match", [({"w0": 0.0}, "w0 = 0"), ({"mode": 40}, "slabs"),
                                           ({"interval": 500.0}, "interval"), ({"realisations": 2}, "realisations")])
def test_measure_fluxes_refuses_bad_input(kwargs, match):
    options = dict(density=0.05, mode=2, duration=100.0, equilibrate=10.0) | kwargs
    with pytest.raises(GrainflowInputError, match=match):
        measure_fluxes((120.0, 10.0), **options)


def test_the_fluxes_command():
    import json

    result = CliRunner().invoke(app, ["fluxes", "--box", "120", "10", "--mode", "2", "--w0", "0.3", "--realisations",
                                      "3", "--duration", "100", "--equilibrate", "20", "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d["mode"] == 2 and math.isfinite(d["q_response"]) and "q_kinetic_streaming" in d["theory"]["enskog"]
    assert d["events"] > 0


def test_transport_fit_recovers_known_coefficients():
    from grainflow.experiments.fluxes import transport_fit

    k = np.array([0.01, 0.02, 0.04, 0.07])
    n1 = np.array([-0.025, -0.0248, -0.0244, -0.024])
    T1 = np.array([-0.01, -0.03, -0.05, -0.06])
    kappa, mu, n0, G_T = 1.0, -2.9, 0.028, 0.0078
    q = k * (kappa * T1 + mu * n1)
    fit = transport_fit(k, n1, T1, q, 0.01 * np.abs(q), n0=n0, dim=2)
    assert fit["kappa"] == pytest.approx(kappa, rel=1e-9) and fit["mu"] == pytest.approx(mu, rel=1e-9)
    assert fit["chi2_per_dof"] < 1e-12 and fit["kappa_err"] > 0
    # the energy balance's cooling slope from q and T1
    q_balance = -(2 / 2) * n0 * G_T * T1 / k
    fit = transport_fit(k, n1, T1, q_balance, 0.01 * np.abs(q_balance), n0=n0, dim=2)
    assert np.allclose(fit["G_T_energy_balance"], G_T, rtol=1e-12)
    with pytest.raises(GrainflowInputError, match="two modes"):
        transport_fit(k[:1], n1[:1], T1[:1], q[:1], q[:1], n0=n0, dim=2)


def test_measured_transport_overrides_the_navier_stokes_gas():
    from grainflow.kinetics import DeltaModel, response

    gas = DeltaModel(0.85, 0.1643, 0.028)
    measured = DeltaModel(0.85, 0.1643, 0.028, mu=1.6 * gas.mu0, kappa=gas.kappa0)
    assert measured.mu0 == 1.6 * gas.mu0 and measured.kappa0 == gas.kappa0
    # gamma is carried by mu0: it grows by about the same factor
    assert measured.gamma / gas.gamma == pytest.approx(1.6, rel=0.04)  # gamma = -(n0 p_T/p_n) mu0/(p_n kappa0 - p_T mu0)
    ns = response([0.02], measured, closure="navier-stokes")
    assert ns.T1[0] < response([0.02], gas, closure="navier-stokes").T1[0] < 0
    with pytest.raises(GrainflowInputError, match="kinetic closure"):
        response([0.02], measured)
    with pytest.raises(GrainflowInputError, match="kappa"):
        DeltaModel(0.85, 0.1643, 0.028, kappa=-1.0)

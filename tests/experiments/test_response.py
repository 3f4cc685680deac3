"""The gas's own linear response (grainflow.gas_response): the theory's formulas, bad input,
the pipeline, and in the elastic control the equilibrium compressibility."""

import math

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.experiments.response import _fit, measure_gas_response, response_theory
from grainflow.theory.kinetics import DeltaModel


def test_the_theory_is_eq_rhobvp_with_the_hydrostatic_temperature():
    k = np.array([0.1, 0.5, 2.0])
    th = response_theory(0.85, 0.1643, 0.2, k, "enskog")
    s = DeltaModel(0.85, 0.1643, 0.2, dim=3, pressure="enskog", transport="enskog").reference_state()
    n = np.asarray(th["n_response"])
    np.testing.assert_allclose(n, -(s.gamma / (1 + s.xi**2 * k**2) + s.rho_shift), rtol=1e-12)
    # first-order pressure balance p_n n1 + p_T T1 = -n0 W
    np.testing.assert_allclose(s.p_n * n + s.p_T * np.asarray(th["T_response"]), -s.n0, rtol=1e-12)
    eq = response_theory(1.0, 0.0, 0.2, k, "ideal")
    assert eq["n_response"] == pytest.approx([-0.2] * 3) and eq["T_response"] == [0.0] * 3


def test_the_fit_recovers_known_numbers():
    k = 2 * math.pi * np.arange(1, 5) / 24.0
    y = -(0.02 / (1 + 5.0**2 * k**2) + 0.08)
    gamma, xi, s, _ = _fit(k, y, np.full(k.size, 1e-6))
    assert gamma == pytest.approx(0.02, rel=1e-4) and xi == pytest.approx(5.0, rel=1e-4) and s == pytest.approx(0.08)
    assert _fit(k[:2], y[:2], np.ones(2))[0] is None


@pytest.mark.parametrize("kwargs,match", [(dict(modes=(1, 1)), "modes"), (dict(modes=(0,)), "modes"),
                                          (dict(modes=(4,), box=12.0), "cells"), (dict(w0=-1.0), "w0"),
                                          (dict(realisations=0), "realisations")])
def test_bad_input_is_refused(kwargs, match):
    args = dict(alpha=0.85, delta=0.1643, density=0.2, box=12.0, duration=10.0)
    args.update(kwargs)
    with pytest.raises(GrainflowInputError, match=match):
        measure_gas_response(**args)


def test_the_pipeline_records_both_sides():
    r = measure_gas_response(alpha=0.85, delta=0.1643, density=0.2, box=12.0, realisations=2, duration=200.0,
                             equilibrate=50.0, workers=1, seed=2)
    d = r.to_dict()
    assert len(d["n_response"]) == 3 and set(d["theory"]) == {"enskog", "enskog-pressure", "ideal"}
    # a weak W: the density response is near the compressibility -n0/p_n ~ -0.09 (Enskog)
    assert all(-0.2 < v < 0.0 for v in d["n_response"])


@pytest.mark.slow
def test_in_equilibrium_the_response_is_the_compressibility():
    r = measure_gas_response(alpha=1.0, delta=0.0, density=0.2, box=12.0, w0=0.3, realisations=4, duration=2e4,
                             equilibrate=200.0, workers=2, seed=5)
    expected = r.theory["enskog"]["n_response"][0]
    for v, e in zip(r.n_response, r.n_response_err, strict=True):
        assert abs(v - expected) < 4 * e + 0.01 * abs(expected), (r.n_response, expected)
    for v, e in zip(r.T_response, r.T_response_err, strict=True):
        assert abs(v) < 4 * e + 1e-3


# --- one mode at +w0 and -w0 (issue 35) ------------------------------------------------------

def test_the_odd_even_split_of_a_synthetic_field():
    # a field with known orders in w0: n_k = a1 w0 + a2 w0^2 + a3 w0^3 at k, b2 w0^2 at 2k,
    # profiles on the cells of a 2D box, the transverse axis constant: the split returns
    # a1 + a3 w0^2 (odd), a2 w0 (even) and b2 (second order), exactly
    import numpy as np

    from grainflow.experiments.response import mode_amplitudes, odd_even
    from grainflow.md.fields import CellFields

    L, M, w0 = (120.0, 6.0), 3, 0.25
    k = 2 * np.pi * M / L[0]
    x = np.arange(120) + 0.5
    a1, a2, a3, b2, n0 = -0.028, 0.004, -0.01, 0.02, 0.028

    def fields(w):
        n = n0 + (a1 * w + a2 * w * w + a3 * w**3) * np.cos(k * x) + b2 * w * w * np.cos(2 * k * x)
        T = 1.0 + 0.05 * w * np.cos(k * x)
        n2 = np.repeat(n[:, None], 6, axis=1)
        e = n2 * np.repeat(T[:, None], 6, axis=1)  # e = n T (2D, no flow)
        return CellFields.from_densities(n2, np.zeros((2, 120, 6)), e, lengths=L)

    plus, minus = mode_amplitudes(fields(w0), k), mode_amplitudes(fields(-w0), k)
    odd, even = odd_even(plus["n_k"], minus["n_k"], w0)
    assert odd[0] == pytest.approx(a1 + a3 * w0**2, rel=1e-12) and even[0] == pytest.approx(a2 * w0, rel=1e-12)
    _, even2 = odd_even(plus["n_2k"], minus["n_2k"], w0)
    assert even2[0] / w0 == pytest.approx(b2, rel=1e-12)
    T_odd, T_even = odd_even(plus["T_k"], minus["T_k"], w0)
    assert T_odd[0] == pytest.approx(0.05, rel=1e-12) and abs(T_even[0]) < 1e-14
    assert plus["n_mean"][0] == pytest.approx(n0, rel=1e-12)


def test_the_ns_response_limits():
    # the elastic gas: the equilibrium compressibility -n0/p_n at every k and T1 = 0; the
    # driven gas: n1 -> -(gamma + s) as k -> 0 and -s at large k, and T1 = 0 at k = 0
    # exactly when the temperature is a function of W only through n (Eq. hydrostatic1)
    import numpy as np

    from grainflow.experiments.response import response_theory_mode

    el = response_theory_mode(1.0, 0.0, 0.028, [0.01, 1.0], dim=2, gas="ideal")
    assert el["n_response"] == pytest.approx([-0.028, -0.028]) and el["T_response"] == [0.0, 0.0]
    t = response_theory_mode(0.85, 0.1643, 0.028, [1e-6, 1e3], dim=2, gas="ideal")
    assert t["n_response"][0] == pytest.approx(-(t["gamma"] + t["shift"]), rel=1e-9)
    assert t["n_response"][1] == pytest.approx(-t["shift"], rel=1e-6)
    assert np.isfinite(t["T_response"]).all()
    with pytest.raises(GrainflowInputError, match="gas"):
        response_theory_mode(0.85, 0.1643, 0.028, [0.1], dim=2, gas="plasma")


def test_measure_response_runs_both_signs_and_the_cli_prints_the_contract(tmp_path):
    import json as _json

    from typer.testing import CliRunner

    from grainflow.cli import app
    from grainflow.experiments.response import measure_response

    r = measure_response((120.0, 10.0), density=0.05, mode=2, w0=0.4, realisations=3, duration=300.0,
                         equilibrate=100.0, seed=3, workers=1, store=tmp_path / "s")
    d = r.to_dict()
    assert d["dim"] == 2 and d["n_particles"] == 60 and d["k"] == pytest.approx(2 * 3.141592653589793 * 2 / 120)
    assert (tmp_path / "s" / "plus").is_dir() and (tmp_path / "s" / "minus").is_dir()
    # the measured density responds with the theory's sign and within a factor 2 of it
    ns = d["theory"]["ideal"]["n_response"]
    assert d["n_response"] < 0 and 0.5 < d["n_response"] / ns < 2, (d["n_response"], ns)
    out = CliRunner().invoke(app, ["response", "--dim", "2", "--box", "120", "10", "--density", "0.05", "--mode", "2",
                                   "--w0", "0.4", "--realisations", "3", "--duration", "300", "--equilibrate", "100",
                                   "--seed", "3", "--store", str(tmp_path / "s"), "--json"])
    assert out.exit_code == 0, out.output
    cli = _json.loads(out.stdout.strip().splitlines()[-1])
    for key in ("k", "n_response", "n_response_err", "T_response", "T_response_err", "theory"):
        assert key in cli, key
    assert cli["n_response"] == d["n_response"]  # the store resumed: the same realisations
    assert cli["fluxes"] is None and "n_response_kinetic" in cli["theory"]["enskog"]
    # --fluxes: the heat flux and stresses of the same mode, the store resumed for the rest
    with_fluxes = CliRunner().invoke(app, ["response", "--dim", "2", "--box", "120", "10", "--density", "0.05",
                                           "--mode", "2", "--w0", "0.4", "--realisations", "3", "--duration", "300",
                                           "--equilibrate", "100", "--seed", "3", "--store", str(tmp_path / "s"),
                                           "--fluxes", "--workers", "1", "--json"])
    assert with_fluxes.exit_code == 0, with_fluxes.output
    f = _json.loads(with_fluxes.stdout.strip().splitlines()[-1])["fluxes"]
    for key in ("q_response", "q_collisional", "stress_anisotropy", "pressure_xx_collisional", "theory"):
        assert key in f, key
    assert (tmp_path / "s" / "fluxes" / "plus").is_dir()
    bad = CliRunner().invoke(app, ["response", "--dim", "3", "--box", "20", "10", "--json"])
    assert bad.exit_code == 2 and "3 lengths" in bad.output


def test_the_elastic_control_is_the_equilibrium_compressibility():
    # alpha = 1, delta = 0: an equilibrium gas, n1_k/W_k = -n0/p_n at its own temperature, with
    # the Enskog (dense) p_n: a test of the whole measurement that does not depend on a theory
    # of the driven gas (here 5 % of the ideal gas's compressibility is excluded volume)
    from grainflow.experiments.response import measure_response

    r = measure_response((120.0, 10.0), density=0.05, mode=2, w0=0.4, alpha=1.0, delta=0.0, realisations=3,
                         duration=300.0, equilibrate=100.0, seed=3, workers=1)
    enskog, ideal = r.theory["enskog"]["n_response"], r.theory["ideal"]["n_response"]
    assert abs(r.n_response - enskog) < 3 * r.n_response_err, (r.n_response, r.n_response_err, enskog)
    assert abs(r.n_response - ideal) > 3 * r.n_response_err
    assert abs(r.T_response) < 3 * r.T_response_err and r.theory["enskog"]["T0"] == r.temperature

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

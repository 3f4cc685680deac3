"""grainflow.estimators, the one estimator module (issue 29): one u_kin sum and one
jackknife for every caller, and errors from the blocks inside each realisation whose
pooled value is the full run's and whose size predicts the spread between realisations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grainflow.estimators import autocorrelation_time, block_mode_amplitude, flow_estimates, jackknife
from grainflow.md import MDConfig
from grainflow.md.ensemble import block_count, run_ensemble
from grainflow.md.fields import CellFields
from grainflow.potentials import two_mode_shape

L = (120.0, 30.0)


@pytest.fixture(scope="module")
def ensemble():
    cfg = MDConfig(n_particles=100, lengths=L, alpha=0.85, delta=0.1643, potential="two-mode", w0=2.0, block=250.0)
    return run_ensemble(cfg, 8, seed=11, equilibrate=300.0, duration=5e3, workers=1, progress=False)


def _arrays(datasets, key):
    return np.array([d[key].values / d.attrs["measured_time"] for d in datasets])


def _shape(ds):
    return two_mode_shape(ds["x"].values, ds["y"].values, L)


def test_jackknife_of_a_mean_is_the_standard_error():
    x = np.random.default_rng(1).normal(size=(12, 3))
    est, err = jackknife(x, lambda v: v.mean(axis=0))
    assert np.allclose(est, x.mean(0)) and np.allclose(err, x.std(0, ddof=1) / math.sqrt(12))
    assert math.isnan(jackknife(x[:2], lambda v: float(v.mean()))[1])  # below JACKKNIFE_MIN


def test_blocks_pool_to_the_full_run_in_both_weights(ensemble):
    ds = ensemble.datasets
    assert all(d.sizes["block"] == block_count(5e3, 250.0) == 20 for d in ds)
    s = _shape(ds[0])
    full = flow_estimates(_synthetic_copy(ds), shape=s, weight="density")  # densities only: no blocks
    assert full["mode_amplitude_error_from"] == "realisations"
    dens = block_mode_amplitude(ds, s, weight="density")
    assert dens["value"] == pytest.approx(full["mode_amplitude"], rel=1e-10)
    est = flow_estimates(ds, shape=s)
    unif = block_mode_amplitude(ds, s, weight="uniform", n0=est["n0"])
    assert unif["value"] == pytest.approx(est["mode_amplitude"], rel=1e-10)
    assert est["mode_amplitude_error_from"] == "blocks" and est["mode_amplitude_err"] == unif["err"]
    assert dens["effective_samples"] <= 8 * 20 and not dens["few_samples"]


def test_the_block_error_of_one_realisation_predicts_the_spread_between_realisations(ensemble):
    # one realisation's 20 blocks give an error; the 8 realisations' values scatter with a
    # standard deviation it must match (chi-square over 8 values: within a factor ~1.7)
    ds = ensemble.datasets
    s = _shape(ds[0])
    single = [block_mode_amplitude([d], s) for d in ds]
    values = np.array([b["value"] for b in single])
    predicted = math.sqrt(np.mean([b["err"] ** 2 for b in single]))
    measured = values.std(ddof=1)
    assert 0.55 < measured / predicted < 1.8, (measured, predicted)


def test_a_shape_beyond_the_stored_modes_gives_no_block_error(ensemble):
    ds = ensemble.datasets
    x, y = np.meshgrid(ds[0]["x"].values, ds[0]["y"].values, indexing="ij")
    wide = (np.sin(2 * math.pi * 5 * x / L[0]), np.zeros_like(y))  # m_x = 5 > BLOCK_MODES
    assert block_mode_amplitude(ds, wide) is None


def test_autocorrelation_time_of_independent_and_correlated_blocks():
    rng = np.random.default_rng(3)
    white = rng.normal(size=(8, 400))
    lag1, tau = autocorrelation_time(white)
    assert abs(lag1) < 0.05 and tau < 1.3
    rho = 0.8
    ar = np.zeros((8, 4000))
    for t in range(1, ar.shape[1]):
        ar[:, t] = rho * ar[:, t - 1] + rng.normal(size=8)
    lag1, tau = autocorrelation_time(ar)
    assert lag1 == pytest.approx(rho, abs=0.03)
    assert tau == pytest.approx((1 + rho) / (1 - rho), rel=0.25)


def test_u_kin_is_one_function_for_both_weights_and_both_inputs(ensemble):
    # the datasets and the same densities given directly make the same numbers; the two
    # weights differ only in what normalises u_kin (N fixed, or sum n inside each jackknife
    # subsample), and MD conserves N in every realisation, so both agree, errors included
    ds = ensemble.datasets[:4]
    est = flow_estimates(ds)
    direct = flow_estimates(_synthetic_copy(ds))
    dens = flow_estimates(ds, weight="density")
    assert est["u_kin_squared"] == direct["u_kin_squared"] == pytest.approx(dens["u_kin_squared"], rel=1e-12)
    assert est["u_kin_squared_err"] == pytest.approx(dens["u_kin_squared_err"], rel=1e-9)
    # a density that changes between realisations (not MD's) makes them differ
    n, j, e = CellFields.from_datasets(ds).densities()
    scaled = CellFields.from_densities(n * np.arange(1, 5)[:, None, None], j, e, lengths=L)
    assert flow_estimates(scaled)["u_kin_squared_err"] != flow_estimates(scaled, weight="density")["u_kin_squared_err"]
    # and the reflection symmetrisation removes noise: the raw u_kin falls
    sym = flow_estimates(ds, symmetrize=True)
    assert sym["symmetrized"] and sym["u_kin_raw"] < est["u_kin_raw"]


def _synthetic_copy(ds):
    """The densities of the datasets as CellFields without their datasets (no blocks)."""
    cells = CellFields.from_datasets(ds)
    n, j, e = cells.densities()
    return CellFields.from_densities(n, j, e, lengths=cells.lengths, W=cells.W)


@pytest.mark.parametrize("lengths, shape", [((480.0, 120.0), (480, 120)), ((90.0, 30.0), (90, 30)),
                                            ((120.0, 30.0), (120, 30)), ((960.0, 240.0), (960, 240))])
def test_the_two_mode_shape_is_band_limited_on_every_box_of_the_figures(lengths, shape):
    # the window test must not mistake round-off for power outside the stored modes (it did
    # at 480 x 120 and 90 x 30, where those boxes then fell back to the realisations' error)
    from grainflow.estimators.blocks import _window_spectrum

    x = (np.arange(shape[0]) + 0.5) * lengths[0] / shape[0]
    y = (np.arange(shape[1]) + 0.5) * lengths[1] / shape[1]
    s = two_mode_shape(x, y, lengths)
    for field in (*s, s[0] ** 2 + s[1] ** 2):
        assert _window_spectrum(field, 2)[1] < 1e-24

"""Flow analysis on synthetic ensembles whose true flow is known: the noise-bias
correction, the mode projection, the reflection symmetrisation, dimensionless numbers."""

import json
import math

import numpy as np
import pytest
import xarray as xr

from grainflow.errors import GrainflowInputError
from grainflow.estimators import ensemble_fields, flow_estimates, reflection_symmetrize
from grainflow.experiments.homogeneous import dimensionless_numbers
from grainflow.theory.kinetics import DeltaModel

LX, LY, H = 40.0, 20.0, 1.0
NX, NY = 40, 20
X, Y = np.meshgrid((np.arange(NX) + 0.5) * H, (np.arange(NY) + 0.5) * H, indexing="ij")
AX, AY = 2 * np.pi * X / LX, 2 * np.pi * Y / LY
SHAPE = (LX * np.sin(AX) * np.cos(AY), -LY * np.cos(AX) * np.sin(AY))
W = -(np.cos(AX) + np.cos(AY))


def synthetic(R, amplitude, noise, n0=0.03, seed=0, W=W):
    """R fake realisations: uniform density n0, momentum density n0 * amplitude * SHAPE
    plus Gaussian noise of standard deviation `noise` per cell and component."""
    rng = np.random.default_rng(seed)
    t = 10.0
    out = []
    for _ in range(R):
        jx = n0 * amplitude * SHAPE[0] + noise * rng.standard_normal((NX, NY))
        jy = n0 * amplitude * SHAPE[1] + noise * rng.standard_normal((NX, NY))
        n = np.full((NX, NY), n0)
        dims = ("x", "y")
        out.append(xr.Dataset(
            {"count_integral": (dims, n * t * H * H), "px_integral": (dims, jx * t * H * H),
             "py_integral": (dims, jy * t * H * H), "kinetic_integral": (dims, n * t * H * H),
             "n": (dims, n), "W": (dims, W)},
            coords={"x": X[:, 0], "y": Y[0]},
            attrs={"config_cell_size": H, "config_mass": 1.0, "config_lengths": json.dumps([LX, LY]),
                   "measured_time": t}))
    return out


def true_ukin(amplitude):
    return abs(amplitude) * math.sqrt(np.mean(SHAPE[0] ** 2 + SHAPE[1] ** 2))


def test_noise_bias_is_removed_and_the_error_is_honest():
    amp, noise, n0 = 5e-5, 4e-4, 0.03
    truth = true_ukin(amp)
    pulls = []
    for seed in range(6):
        est = flow_estimates(synthetic(12, amp, noise, n0, seed), n0=n0, shape=SHAPE, symmetrize=True)
        # the raw estimate is biased high by the variance of the mean: per component
        # (noise/n0)^2 / R, divided by 4 by the average over the two reflections
        raw_expected = math.sqrt(truth**2 + 2 * (noise / n0) ** 2 / (12 * 4))
        assert est["u_kin_raw"] == pytest.approx(raw_expected, rel=0.05)
        assert est["u_kin_raw"] > 1.5 * truth
        pulls.append((est["u_kin"] - truth) / est["u_kin_err"])
        assert est["u_kin_mode"] == pytest.approx(truth, abs=4 * est["u_kin_mode_err"])
        assert est["u_kin_modes"] == pytest.approx(truth, abs=4 * est["u_kin_modes_err"] + 0.02 * truth)
    assert abs(np.mean(pulls)) < 1.5 and np.all(np.abs(pulls) < 4)


def test_no_flow_gives_zero_within_the_noise_floor():
    est = flow_estimates(synthetic(10, 0.0, 2e-4, seed=3), n0=0.03, shape=SHAPE, symmetrize=True)
    assert est["u_kin"] <= 3 * est["u_kin_err"]
    assert abs(est["u_kin_mode"]) <= 4 * est["u_kin_mode_err"]
    assert est["u_kin_raw"] > 5 * est["u_kin"]


def test_the_sign_of_the_mode_amplitude_is_the_sense_of_circulation():
    est = flow_estimates(synthetic(5, -2e-3, 1e-5), n0=0.03, shape=SHAPE, symmetrize=True)
    assert est["u_kin_mode"] == pytest.approx(-true_ukin(2e-3), rel=1e-2)
    assert est["correlation_mode_raw"] == pytest.approx(-1.0, abs=1e-3)
    assert est["correlation_mode"] == pytest.approx(-1.0, abs=1e-3)


def test_reflection_symmetrisation():
    # the two-mode flow shape has the symmetry of W: unchanged
    sx, sy = reflection_symmetrize(*SHAPE, W)
    np.testing.assert_allclose(sx, SHAPE[0], atol=1e-12)
    np.testing.assert_allclose(sy, SHAPE[1], atol=1e-12)
    # a uniform drift is odd under the reflections: removed
    sx, sy = reflection_symmetrize(np.ones((NX, NY)), np.ones((NX, NY)), W)
    np.testing.assert_allclose(sx, 0, atol=1e-12)
    np.testing.assert_allclose(sy, 0, atol=1e-12)
    # a potential without the symmetry: not applicable
    assert reflection_symmetrize(*SHAPE, W + 0.1 * np.sin(AX)) is None


def test_ensemble_fields_mean_and_spread():
    data = synthetic(8, 1e-3, 2e-4, seed=5)
    ef = ensemble_fields(data)
    jx = np.array([d["px_integral"].values / 10.0 for d in data])
    np.testing.assert_allclose(ef["jx"].values, jx.mean(0), rtol=1e-12)
    np.testing.assert_allclose(ef["jx_err"].values, jx.std(0, ddof=1) / math.sqrt(8), rtol=1e-12)
    np.testing.assert_allclose(ef["ux"].values, jx.mean(0) / 0.03, rtol=1e-12)
    with pytest.raises(GrainflowInputError, match="at least two"):
        ensemble_fields(data[:1])
    with pytest.raises(GrainflowInputError, match="at least three"):
        flow_estimates(data[:2])


def test_dimensionless_numbers():
    model = DeltaModel(0.85, 0.1643, 0.028)
    n = np.array([[0.01, 0.03], [0.05, 0.02]])
    d = dimensionless_numbers(1e-3, model=model, length=30.0, density_field=n)
    assert d["reynolds"] == pytest.approx(1e-3 * 30 * 0.028 / model.eta0, rel=1e-12)
    assert d["mach"] == pytest.approx(1e-3 / math.sqrt(2 * model.steady_temperature), rel=1e-12)
    assert d["knudsen"] == pytest.approx(model.mean_free_path / 30, rel=1e-12)
    assert d["density_contrast"] == pytest.approx(0.04 / 0.0275, rel=1e-12)


def test_md_datasets_carry_their_configuration_as_one_json_attribute(tmp_path):
    from grainflow.io import write_netcdf
    from grainflow.md import MDConfig, Simulation, dataset_config

    cfg = MDConfig(n_particles=20, lengths=(20.0, 10.0), alpha=0.9, delta=0.1, potential="two-mode", w0=1.0)
    sim = Simulation(cfg, 3)
    sim.start_measuring()
    sim.run(50.0)
    ds = sim.fields()
    assert json.loads(ds.attrs["config"]) == cfg.to_dict() == dataset_config(ds)
    back = xr.open_dataset(write_netcdf(ds, tmp_path / "f.nc"))
    assert dataset_config(back) == cfg.to_dict()
    del back.attrs["config"]  # a file from before the attribute: the flat copies
    assert dataset_config(back)["lengths"] == [20.0, 10.0] and dataset_config(back)["alpha"] == 0.9

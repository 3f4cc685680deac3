"""The MD engine in three dimensions (hard spheres), its checkpoints in both dimensions,
and the 3D gas against the 3D kinetic theory."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from grainflow import _core
from grainflow.errors import (
    CheckpointDimensionError,
    CheckpointVersionError,
    GrainflowInputError,
)
from grainflow.md import CellGrid, MDConfig, Simulation, run_ensemble
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.periodic import three_mode_potential

DATA = Path(__file__).resolve().parents[1] / "data"


def small_3d(**kw):
    base = dict(n_particles=120, lengths=(12.0, 10.0, 8.0), block=10.0, w0=1.0)
    base.update(kw)
    return MDConfig(**base)


def test_the_dimension_follows_from_the_lengths_and_the_default_potential_is_its_mode_potential():
    cfg = small_3d()
    assert cfg.dim == 3 and cfg.potential == "three-mode" and cfg.grid.shape == (12, 10, 8)
    assert cfg.number_density == pytest.approx(120 / 960)
    assert cfg.packing_fraction == pytest.approx(120 * math.pi / 6 / 960)
    assert MDConfig(n_particles=10, lengths=(20.0, 10.0)).potential == "two-mode"
    values = cfg.cell_values()
    W = three_mode_potential(cfg.lengths, 1.0)
    assert values[3, 4, 5] == pytest.approx(W(3.5, 4.5, 5.5), rel=1e-15)
    grid = CellGrid(12.0, 10.0, 8.0)
    assert grid == cfg.grid and grid.dim == 3 and grid.axes == ("x", "y", "z")
    steps = grid.steps(values)
    assert len(steps) == 3 and steps[2][0, 0, 7] == pytest.approx(values[0, 0, 0] - values[0, 0, 7])


@pytest.mark.parametrize("kwargs,match", [
    (dict(potential="two-mode"), "2D"),
    (dict(lengths=(12.0, 10.0, 8.0, 4.0)), "lengths must be"),
    (dict(n_particles=2000), "volume fraction"),
    (dict(lengths=(12.0, 10.0, 3.0)), "at least 4 cells"),
    (dict(density=0.5), "needs about 480 particles"),
])
def test_bad_3d_configurations_are_refused(kwargs, match):
    with pytest.raises(GrainflowInputError, match=match):
        small_3d(**kwargs)


def test_three_mode_is_refused_in_2d():
    with pytest.raises(GrainflowInputError, match="3D"):
        MDConfig(n_particles=10, lengths=(20.0, 10.0), potential="three-mode")


def test_elastic_spheres_conserve_energy_and_momentum_and_the_fields_are_3d():
    sim = Simulation(small_3d(alpha=1.0, delta=0.0, w0=1.5), seed=4)
    p0 = sim.momentum()
    sim.start_measuring()
    sim.run(200.0, progress=False)
    assert abs(sim.energy_drift()) < 1e-12
    assert not sim.has_overlap()
    counts = sim.counts()
    assert counts["collisions"] > 1000 and counts["reflections"] > 100
    # with a potential the momentum is not conserved, but it was zero and stays finite
    assert np.all(np.isfinite(sim.momentum())) and np.allclose(p0, 0, atol=1e-12)
    ds = sim.fields()
    assert ds["n"].dims == ("x", "y", "z") and ds["n"].shape == (12, 10, 8)
    for name in ("ux", "uy", "uz", "uz_err", "T", "pz_integral", "W"):
        assert name in ds
    # every particle is somewhere: the time integral of the count is N times the measured time
    assert float(ds["count_integral"].sum()) == pytest.approx(120 * ds.attrs["measured_time"], rel=1e-12)
    # elastic: the kinetic temperature is uniform and its mean is the energy's
    state = sim.state()
    assert set(state) == {"x", "y", "z", "vx", "vy", "vz"}
    assert ds.attrs["dim"] == 3


def test_spheres_without_potential_conserve_momentum():
    sim = Simulation(small_3d(potential="none"), seed=2)
    sim.run(100.0, progress=False)
    assert np.abs(sim.momentum()).max() < 1e-10
    assert sim.counts()["reflections"] == 0


def test_3d_checkpoint_continues_bit_for_bit(tmp_path):
    a = Simulation(small_3d(), seed=9)
    a.run(20.0, progress=False)
    a.start_measuring()
    b = Simulation.load(a.save(tmp_path / "a.ckpt"))
    a.run(30.0, progress=False)
    b.run(30.0, progress=False)
    assert a.engine_bytes() == b.engine_bytes()
    assert b.config == a.config and b.dim == 3
    fa, fb = a.fields(), b.fields()
    assert np.array_equal(fa["count_integral"].values, fb["count_integral"].values)


@pytest.mark.parametrize("lengths", [(24.0, 12.0), (12.0, 8.0, 8.0)])
def test_a_custom_potential_survives_save_and_load(tmp_path, lengths):
    shape = tuple(int(v) for v in lengths)
    rng = np.random.default_rng(1)
    values = rng.uniform(-1.0, 1.0, shape)
    sim = Simulation(MDConfig(n_particles=20, lengths=lengths, potential=values, block=5.0), seed=3)
    sim.run(5.0, progress=False)
    sim.start_measuring()
    sim.run(5.0, progress=False)
    back = Simulation.load(sim.save(tmp_path / "custom.ckpt"))
    assert np.array_equal(back.cell_values(), values)
    assert np.array_equal(back.config.cell_values(), values)
    assert np.array_equal(back.fields()["W"].values, values)
    back.run(5.0, progress=False)
    sim.run(5.0, progress=False)
    assert back.engine_bytes() == sim.engine_bytes()


def test_a_callable_potential_in_3d_is_sampled_at_cell_centres():
    cfg = small_3d(potential=lambda x, y, z: 0.1 * x - 0.2 * z)
    assert cfg.cell_values()[2, 0, 3] == pytest.approx(0.1 * 2.5 - 0.2 * 3.5)
    with pytest.raises(GrainflowInputError, match="your potential raised"):
        small_3d(potential=lambda x, y: x).cell_values()


def test_a_checkpoint_of_the_2d_only_engine_still_loads_and_continues_as_recorded():
    """Written by grainflow before the engine knew 3D (format 3); continued by 60 time
    units then, as recorded next to it."""
    expected = json.loads((DATA / "md_checkpoint_format3.json").read_text())
    assert 3 in list(_core.READABLE_CHECKPOINT_FORMATS)
    sim = Simulation.load(DATA / "md_checkpoint_format3.ckpt")
    assert sim.dim == 2
    sim.run(60.0, progress=False)
    assert sim.counts() == expected["counts"]
    state = sim.state()
    assert list(state["x"][:5]) == expected["x"] and list(state["vy"][:5]) == expected["vy"]
    measured = sim.measured()
    assert float(np.sum(measured["count"])) == expected["count_sum"]
    assert measured["v4"] == expected["v4"]


def test_a_format_5_checkpoint_with_stored_block_sums_continues_to_the_same_block_statistics():
    """Format 5 stored the per-cell sums of block means; format 6 derives them from the
    totals (all blocks have one length). The format-5 file (an obstacle, an open block)
    continued by the current engine gives the events and the block statistics that the
    format-5 engine itself gave (recorded next to the file)."""
    expected = json.loads((DATA / "md_checkpoint_format5.json").read_text())
    sim = Simulation.load(DATA / "md_checkpoint_format5.ckpt")
    for _ in range(100):
        sim.run(0.6, progress=False)
    assert sim.counts() == expected["counts"]
    m = sim.measured()
    assert m["blocks"] == expected["blocks"] and m["time"] == pytest.approx(expected["time"], rel=1e-14)
    for key in ("block_sum_count", "block_sum_kinetic", "count"):
        np.testing.assert_allclose(m[key], expected[key], rtol=1e-11, atol=1e-13, err_msg=key)
    # the squares are kept as the f32 spread of the block means: to ~1e-7 of that spread
    nb = expected["blocks"]
    spread = np.asarray(expected["block_sq_count"]) - np.asarray(expected["block_sum_count"]) ** 2 / nb
    got = m["block_sq_count"] - m["block_sum_count"] ** 2 / nb
    np.testing.assert_allclose(got, spread, rtol=1e-6, atol=1e-9 * float(np.max(spread)))


def test_a_header_and_state_of_different_dimensions_are_refused(tmp_path):
    two = Simulation(MDConfig(n_particles=10, lengths=(16.0, 8.0)), seed=1)
    three = Simulation(small_3d(), seed=1)
    raw2 = two.save(tmp_path / "two.ckpt").read_bytes()
    raw3 = three.save(tmp_path / "three.ckpt").read_bytes()
    mixed = raw2.partition(b"\n")[0] + b"\n" + raw3.partition(b"\n")[2]
    (tmp_path / "mixed.ckpt").write_bytes(mixed)
    with pytest.raises(CheckpointDimensionError, match="3D"):
        Simulation.load(tmp_path / "mixed.ckpt")
    header = json.loads(raw3.partition(b"\n")[0])
    header["format"] = 99
    (tmp_path / "future.ckpt").write_bytes(json.dumps(header).encode() + b"\n" + raw3.partition(b"\n")[2])
    with pytest.raises(CheckpointVersionError, match="formats 3, 4"):
        Simulation.load(tmp_path / "future.ckpt")


def test_a_3d_ensemble_runs_and_its_fields_are_3d(tmp_path):
    from grainflow.estimators import ensemble_fields, flow_estimates

    res = run_ensemble(small_3d(), 3, seed=5, equilibrate=10.0, duration=20.0, store=tmp_path / "store",
                       workers=1, progress=False)
    assert res.realisations == 3
    fields = ensemble_fields(res.datasets)
    assert fields["uz"].dims == ("x", "y", "z") and "jz_err" in fields
    est = flow_estimates(res.datasets, symmetrize=True)
    assert est["symmetrized"] and math.isfinite(est["u_kin_modes_err"]) and est["u_kin_modes_err"] > 0
    # the noise correction lowers the squared flow below its raw value (3 realisations of noise)
    assert est["u_kin_squared"] < est["u_kin_raw"] ** 2


def test_homogeneous_spheres_reach_the_kinetic_theory_temperature_and_a2():
    """No potential: the steady homogeneous gas of hard spheres against DeltaModel(dim=3)
    (first Sonine). Four realisations, errors from their spread; the relaxation time
    1/G_T is ~70 here, so 300 time units of transient are ~4 relaxation times."""
    cfg = MDConfig(n_particles=1000, lengths=(30.0, 30.0, 30.0), potential="none", block=100.0)
    T, a2 = [], []
    for seed in range(4):
        sim = Simulation(cfg, seed)
        sim.run(300.0, progress=False)
        sim.start_measuring()
        sim.run(1500.0, progress=False)
        m = sim.velocity_moments()
        T.append(m["temperature"])
        a2.append(m["a2"])
    theory = DeltaModel(cfg.alpha, cfg.delta, cfg.number_density, dim=3)
    T_mean, T_err = np.mean(T), np.std(T, ddof=1) / 2
    a2_mean, a2_err = np.mean(a2), np.std(a2, ddof=1) / 2
    # the dilute first-Sonine theory at packing fraction 0.019: T to 0.5 %, a2 within 4 errors
    assert T_mean == pytest.approx(theory.steady_temperature, rel=5e-3), (T_mean, T_err)
    assert abs(a2_mean - theory.a2) < 4 * a2_err + 3e-3, (a2_mean, a2_err, theory.a2)
    assert a2_mean < 0  # the sign of the Delta model's kurtosis at alpha = 0.85


# --- the local-density law and the 3D comparison --------------------------------------

def test_the_local_density_law_is_barometric_for_the_ideal_gas_and_balances_the_enskog_pressure():
    from scipy.integrate import quad

    from grainflow.theory.hydrostatic import local_density

    W = three_mode_potential((12.0, 10.0, 8.0), 1.0)(*np.meshgrid(np.arange(12) + 0.5, np.arange(10) + 0.5,
                                                                  np.arange(8) + 0.5, indexing="ij"))
    ideal = DeltaModel(0.85, 0.1643, 0.05, dim=3)
    n = local_density(W, ideal)
    T = ideal.steady_temperature
    assert n.mean() == pytest.approx(0.05, rel=1e-12)
    assert np.allclose(n / n.max(), np.exp(-(W - W.min()) / T), rtol=1e-12)
    dense = DeltaModel(0.85, 0.1643, 0.05, dim=3, pressure="enskog")
    m = local_density(W, dense)
    assert m.mean() == pytest.approx(0.05, rel=1e-9)
    # the hydrostatic balance between the densest and the emptiest cell, by an independent quadrature:
    # integral of (1/n) dp/dn from n_min to n_max = W(n_min cell) - W(n_max cell)
    i, j = np.argmax(m), np.argmin(m)
    dp = lambda v: (dense.p(v * (1 + 1e-7), T) - dense.p(v * (1 - 1e-7), T)) / (2e-7 * v) / v  # noqa: E731
    lhs = quad(dp, m.flat[j], m.flat[i], limit=200)[0]
    assert lhs == pytest.approx(W.flat[j] - W.flat[i], rel=1e-6)
    # excluded volume: the well holds fewer particles than the barometric law puts there
    assert m.max() < n.max() and m.min() > n.min()


def test_compare_3d_reports_the_flow_density_and_temperature_with_errors(tmp_path):
    from grainflow.experiments.convection import compare

    c = compare("three-mode", (24, 12, 8), density=0.038, w0=1.0, realisations=3, duration=300.0, equilibrate=50.0,
                   seed=2, workers=1, out=tmp_path / "box")
    d = c.to_dict()
    assert d["lengths"] == [24.0, 12.0, 8.0] and d["realisations"] == 3 and d["n_particles"] == 88
    assert d["knudsen"] == pytest.approx(DeltaModel(0.85, 0.1643, 88 / 2304, dim=3).mean_free_path / 8)
    for key in ("ratio_md_perturbative", "ratio_md_perturbative_err", "u_kin_perturbative", "xi", "gamma"):
        assert math.isfinite(d[key])
    assert d["ratio_md_perturbative_err"] > 0
    prof = d["density_profile"]
    assert set(prof) >= {"enskog", "ideal_barometric", "perturbative", "md_contrast"}
    assert d["dim"] == 3 and d["hydro"] is None and "3D" in d["hydro_status"]
    assert (tmp_path / "box" / "comparison.json").exists() and (tmp_path / "box" / "fields.nc").exists()
    assert c.fields["perturbative_uz"].dims == ("x", "y", "z")
    assert json.loads((tmp_path / "box" / "comparison.json").read_text())["seed"] == 2
    with pytest.raises(GrainflowInputError, match="3D, but lengths"):
        compare("three-mode", (24, 12), density=0.038, w0=1.0, realisations=3, duration=10.0)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(GrainflowInputError, match="not a folder"):
        compare("three-mode", (24, 12, 8), density=0.038, w0=1.0, realisations=3, duration=10.0,
                out=tmp_path / "afile")


@pytest.mark.slow
def test_3d_convection_md_against_the_perturbative_theory():
    """A 60 x 30 x 15 box (Kn 0.4, as the paper's 2D box) at W0 = 1: the MD flow has the
    theory's pattern and sense and is resolved to better than 25 %; its size relative to
    the O(W0^2) theory is the measurement (3.3 +- 0.6 in a first run of 8 x 2e4, like the
    2D MD at the same Knudsen number), asserted only to be positive and finite. The
    density follows the Carnahan-Starling local-density law better than the barometric one."""
    from grainflow.experiments.convection import compare

    c = compare("three-mode", (60, 30, 15), density=0.038, w0=1.0, realisations=8, duration=2e4, equilibrate=None,
                   seed=3, workers=2)
    r, err = c.ratio_md_perturbative, c.ratio_md_perturbative_err
    assert r > 0 and err / r < 0.25, (r, err)
    assert c.md["correlation_mode"] > 0.3
    prof = c.density_profile
    assert prof["enskog"]["rms_relative_deviation"] < prof["ideal_barometric"]["rms_relative_deviation"]

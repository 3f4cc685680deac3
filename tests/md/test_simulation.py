"""The event-driven MD (Rust engine through grainflow.md): conservation laws,
equilibrium statistics, determinism, exact checkpoints, kinetic theory."""

import json
import math
import os

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError, GrainflowWarning
from grainflow.md import MDConfig, Simulation

PAPER = dict(alpha=0.85, delta=0.1643)


def config(**kw):
    base = dict(n_particles=60, lengths=(40.0, 20.0), potential="two-mode", w0=2.0, block=50.0) | PAPER
    return MDConfig(**(base | kw))


def test_elastic_dynamics_conserves_energy_in_a_strong_potential():
    sim = Simulation(config(alpha=1.0, delta=0.0, w0=3.0), seed=2)
    stats = sim.run(6000.0, progress=False)
    assert stats.events > 1_000_000
    assert abs(sim.energy_drift()) < 1e-9
    assert not sim.has_overlap()


@pytest.mark.slow
def test_elastic_energy_conserved_over_ten_million_events():
    sim = Simulation(config(alpha=1.0, delta=0.0, w0=3.0), seed=12)
    events = 0
    while events < 10_000_000:
        events += sim.run(10000.0, progress=False).events
    assert abs(sim.energy_drift()) < 1e-9
    assert not sim.has_overlap()


def test_momentum_is_conserved_without_potential():
    sim = Simulation(config(potential="none"), seed=3)
    sim.run(2000.0, progress=False)
    px, py = sim.momentum()
    assert abs(px) < 1e-10 and abs(py) < 1e-10
    assert sim.counts()["collisions"] > 10_000


def test_same_seed_same_results_different_seed_different():
    a, b, c = (Simulation(config(), seed=s) for s in (7, 7, 8))
    for sim in (a, b, c):
        sim.run(500.0, progress=False)
    assert a.engine_bytes() == b.engine_bytes()
    assert a.engine_bytes() != c.engine_bytes()


def test_checkpoint_continuation_is_bit_for_bit(tmp_path):
    a = Simulation(config(), seed=11)
    a.start_measuring()
    b = Simulation(config(), seed=11)
    b.start_measuring()
    a.run(1200.0, progress=False)
    b.run(600.0, progress=False)
    path = b.save(tmp_path / "ck.bin")
    c = Simulation.load(path)
    c.run(600.0, progress=False)
    assert a.engine_bytes() == c.engine_bytes()
    xa, xc = a.fields(), c.fields()
    np.testing.assert_array_equal(xa.n.values, xc.n.values)


def test_the_baseline_loop_makes_the_same_run_bit_for_bit(tmp_path):
    """The event loop exists for two instruction sets (`engine_isa`); a run forced onto
    the baseline one in a fresh interpreter ends in the very same state."""
    import subprocess
    import sys

    from grainflow.md import engine_isa

    script = (
        "import sys; from grainflow.md import MDConfig, Simulation, engine_isa\n"
        "c = MDConfig(n_particles=60, lengths=(40.0, 20.0), potential='two-mode', w0=2.0, block=50.0,"
        " alpha=0.85, delta=0.1643)\n"
        "s = Simulation(c, seed=11); s.start_measuring(); s.run(600.0, progress=False)\n"
        "open(sys.argv[1], 'wb').write(s.engine_bytes()); print(engine_isa())\n"
    )
    out = tmp_path / "baseline.bin"
    env = os.environ | {"GRAINFLOW_MD_ISA": "baseline"}
    child = subprocess.run([sys.executable, "-c", script, str(out)], env=env, capture_output=True, text=True,
                           check=True, timeout=120)
    assert child.stdout.strip() == "baseline"
    here = Simulation(config(), seed=11)
    here.start_measuring()
    here.run(600.0, progress=False)
    assert engine_isa() in ("baseline", "x86-64-v3")
    assert here.engine_bytes() == out.read_bytes()


def test_an_unknown_instruction_set_request_is_refused_by_name(monkeypatch):
    from grainflow.md import engine_isa

    monkeypatch.setenv("GRAINFLOW_MD_ISA", "avx9000")
    with pytest.raises(GrainflowInputError, match="GRAINFLOW_MD_ISA='avx9000'"):
        Simulation(config(), seed=1)
    with pytest.raises(GrainflowInputError, match="baseline"):
        engine_isa()
    monkeypatch.setenv("GRAINFLOW_MD_ISA", " Auto ")
    assert engine_isa() in ("baseline", "x86-64-v3")
    other = "baseline" if engine_isa() == "x86-64-v3" else "x86-64-v3"
    monkeypatch.setenv("GRAINFLOW_MD_ISA", other)  # too late: the engine chose at its import
    with pytest.warns(GrainflowWarning, match=f"GRAINFLOW_MD_ISA={other}, but the engine runs"):
        engine_isa()


def test_interrupted_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    sim = Simulation(config(), seed=1)
    path = sim.save(tmp_path / "ck.bin")
    before = path.read_bytes()
    sim.run(100.0, progress=False)

    def crash(*args, **kwargs):
        raise KeyboardInterrupt("killed while writing")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        sim.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ck.bin"]  # no temporary file left
    Simulation.load(path)  # still a valid checkpoint


def test_checkpoint_from_another_format_is_rejected(tmp_path):
    sim = Simulation(config(), seed=1)
    path = sim.save(tmp_path / "ck.bin")
    head, _, body = path.read_bytes().partition(b"\n")
    header = json.loads(head)
    header["format"] = 999
    (tmp_path / "old.bin").write_bytes(json.dumps(header).encode() + b"\n" + body)
    with pytest.raises(GrainflowInputError, match="format 999"):
        Simulation.load(tmp_path / "old.bin")
    (tmp_path / "junk.bin").write_bytes(b"hello\nworld")
    with pytest.raises(GrainflowInputError, match="not a grainflow MD checkpoint"):
        Simulation.load(tmp_path / "junk.bin")


def test_fields_are_exact_time_integrals():
    sim = Simulation(config(), seed=4)
    sim.run(200.0, progress=False)
    sim.start_measuring()
    sim.run(1000.0, progress=False)
    ds = sim.fields()
    # the time integral of the number of disks, summed over cells, is N times the measured time
    assert float(ds.count_integral.sum()) == pytest.approx(60 * 1000.0, rel=1e-12)
    assert float((ds.n * 1.0).sum()) == pytest.approx(60, rel=1e-12)
    assert ds.attrs["blocks"] == 20 and np.all(np.isfinite(ds.n_err.values))
    # the disks gather in the well of W = -w0 [cos + cos] (cell (0, 0) region)
    assert float(ds.n[0, 0]) > 3 * float(ds.n[20, 10])


def test_measured_totals_are_the_measured_arrays_summed():
    """The engine's cell sums (what velocity_moments and gas_momentum_integral read
    instead of gigabytes of per-cell arrays for a large box) equal the arrays' sums."""
    sim = Simulation(config(), seed=5)
    sim.start_measuring()
    sim.run(123.0, progress=False)  # an open block
    m, t = sim.measured(), sim.measured_totals()
    assert t["time"] == m["time"] and t["blocks"] == m["blocks"]
    assert t["v2"] == pytest.approx(m["v2"], rel=1e-14) and t["v4"] == pytest.approx(m["v4"], rel=1e-14)
    for key in ("count", "px", "py", "kinetic"):
        assert t[key] == pytest.approx(float(np.sum(m[key])), rel=1e-12, abs=1e-9)
    assert t["count"] == pytest.approx(60 * 123.0, rel=1e-12)
    np.testing.assert_allclose(sim.gas_momentum_integral(), [np.sum(m["px"]), np.sum(m["py"])], rtol=1e-12, atol=1e-9)


def test_memory_is_92_bytes_per_2d_cell_and_one_line_per_disk_record():
    """The state's size by what it scales with (issue 14: a box of 1e6 disks in 4 GB)."""
    cfg = config()
    mem = Simulation(cfg, seed=1).memory()
    cells = int(np.prod(cfg.grid.shape))
    assert mem["cells"] == cells and mem["particles"] == 60
    assert mem["cell_bytes"] == 92 * cells
    # record 64 + bookkeeping 32 + event tree (2 x 64 leaves of 12 bytes for 60 disks)
    assert mem["particle_bytes"] == 60 * (64 + 32) + 2 * 64 * 12
    assert mem["total_bytes"] == mem["cell_bytes"] + mem["particle_bytes"]
    assert cfg.state_bytes() == mem["total_bytes"]
    three = MDConfig(n_particles=50, lengths=(12.0, 10.0, 8.0), potential="three-mode", w0=1.0)
    assert three.state_bytes() == Simulation(three, seed=1).memory()["total_bytes"]
    # extrapolated to 1e6 disks at the paper's density: within 4 GB
    per_disk = 64 + 32 + 2 * 12 * 2**20 / 1e6
    assert 1e6 * (per_disk + 92 * 3600 / 100) < 4e9


def test_a_box_larger_than_the_machine_is_refused_before_any_allocation():
    """2e9 cells would need ~190 GB: a clear error naming the box, not an out-of-memory kill."""
    cfg = MDConfig(n_particles=100, lengths=(100000.0, 20000.0), w0=0.0, potential="none")
    with pytest.raises(GrainflowInputError, match=r"needs \d+\.\d GB of memory, more than this machine"):
        Simulation(cfg, seed=1)


def henderson_beta_mu_ex(n, sigma=1.0):
    """Excess chemical potential (units of T) of hard disks from Henderson's equation
    of state Z = (1 + phi^2/8)/(1 - phi)^2: beta mu_ex = int_0^n (Z - 1)/n' dn' + Z - 1."""
    from scipy.integrate import quad

    Z = lambda p: (1 + p * p / 8) / (1 - p) ** 2  # noqa: E731
    phi = np.pi * np.asarray(n) * sigma**2 / 4
    return np.array([quad(lambda q: (Z(q) - 1) / q, 0, f)[0] + Z(f) - 1 if f > 0 else 0.0
                     for f in np.atleast_1d(phi)])


def hydrostatic_profile(W, T, N, area):
    """Local-density hydrostatics ln n + beta mu_ex(n) + W/T = C, C fixed by the number of disks."""
    from scipy.optimize import brentq

    grid_n = np.geomspace(1e-6, 0.6, 400)
    f = np.log(grid_n) + henderson_beta_mu_ex(grid_n)  # monotonic in n

    def profile(C):
        return np.exp(np.interp(C - W / T, f, np.log(grid_n)))

    C = brentq(lambda c: profile(c).sum() * area - N, -30, 5)
    return profile(C)


def test_elastic_gas_is_maxwellian_quiescent_and_hydrostatic():
    """alpha = 1, Delta = 0 in a potential: Maxwellian velocities, no mean flow, and the
    time-averaged density obeys hydrostatic equilibrium with the hard-disk equation of state
    (Henderson, local density; no free parameter), chi-square over potential bins. The
    ideal-gas law exp(-W/T) fails visibly already at packing 0.02 (excluded volume)."""
    N, seeds = 40, 6
    cfg = MDConfig(n_particles=N, lengths=(40.0, 40.0), alpha=1.0, delta=0.0, potential="two-mode", w0=0.5,
                   block=200.0)
    totals, temps, flows = [], [], []
    for seed in range(seeds):  # independent realisations give honest error bars on binned totals
        sim = Simulation(cfg, seed=seed)
        sim.run(1000.0, progress=False)
        sim.start_measuring()
        sim.run(10000.0, progress=False)
        ds = sim.fields()
        moments = sim.velocity_moments()
        temps.append(moments["temperature"])
        # Maxwellian up to the microcanonical finite-N correction a2 = -2/(D N + 2) (fixed total energy)
        assert moments["a2"] == pytest.approx(-2 / (2 * N + 2), abs=0.015)
        W, n = ds.W.values.ravel(), ds.n.values.ravel()
        bins = np.quantile(W, np.linspace(0, 1, 9))
        which = np.clip(np.searchsorted(bins, W, side="right") - 1, 0, 7)
        totals.append([n[which == b].sum() for b in range(8)])
        # uniform temperature: the kinetic temperature of each potential bin equals the global one
        ke, cnt = ds.kinetic_integral.values.ravel(), ds.count_integral.values.ravel()
        T_bins = np.array([ke[which == b].sum() / cnt[which == b].sum() for b in range(8)])
        assert np.abs(T_bins / moments["temperature"] - 1).max() < 0.05
        flows.append(float((ds.n * ds.ux).sum() / ds.n.sum()))
    totals = np.array(totals)
    mean, err = totals.mean(0), totals.std(0, ddof=1) / math.sqrt(seeds)
    T = float(np.mean(temps))
    hydro = hydrostatic_profile(W, T, N, cfg.cell_size**2)
    ideal = np.exp(-W / T) * N / np.exp(-W / T).sum()

    def chi2(pred):
        binned = np.array([pred[which == b].sum() for b in range(8)])
        return float((((mean - binned) / err) ** 2).sum())

    dof = 7  # 8 bins, the total is fixed
    print(f"chi2 hydrostatic (Henderson) = {chi2(hydro):.1f}, ideal gas = {chi2(ideal):.1f}, dof = {dof}")
    assert chi2(hydro) < dof + 4 * math.sqrt(2 * dof)
    assert chi2(ideal) > 10 * chi2(hydro)
    # no mean flow: the box-averaged velocity vanishes within the realisation-to-realisation errors
    u, u_err = np.mean(flows), np.std(flows, ddof=1) / math.sqrt(seeds)
    assert abs(u) < 4 * u_err


@pytest.mark.parametrize("kwargs,match", [
    (dict(alpha=1.5), "alpha must lie in"),
    (dict(delta=-1.0), "delta must be >= 0"),
    (dict(cell_size=1.5), "does not divide"),
    (dict(cell_size=0.5), "smaller than the particle diameter"),
    (dict(lengths=(3.0, 20.0)), "at least 4 cells"),
    (dict(n_particles=600), "too high for random insertion"),
    (dict(potential="gravity"), "potential must be one of"),
])
def test_bad_configs(kwargs, match):
    with pytest.raises(GrainflowInputError, match=match):
        config(**kwargs)


def test_toml_config_and_unknown_keys(tmp_path):
    p = tmp_path / "run.toml"
    p.write_text('n_particles = 50\nlengths = [30.0, 30.0]\nalpha = 0.9\ndelta = 0.1\npotential = "two-mode"\nw0 = 1.0\n')
    cfg = MDConfig.from_toml(p)
    assert cfg.lengths == (30.0, 30.0) and cfg.alpha == 0.9
    (tmp_path / "bad.toml").write_text("n_particles = 50\nlengths = [30.0, 30.0]\ncolour = 'red'\n")
    with pytest.raises(GrainflowInputError, match="unknown MD configuration keys: colour"):
        MDConfig.from_toml(tmp_path / "bad.toml")
    with pytest.raises(GrainflowInputError, match="duration"):
        Simulation(cfg, 1).run(0.0, progress=False)


@pytest.mark.slow
def test_homogeneous_gas_reaches_the_kinetic_theory_temperature():
    """W = 0 at the paper's parameters (4 seeds x 5e4): T against the Sonine steady
    temperature, a2 against the first-Sonine value, the collision frequency against
    Boltzmann x Enskog contact value. Tolerances from the measured statistics."""
    from grainflow.experiments.homogeneous import homogeneous_comparison

    r = homogeneous_comparison()
    print(r)
    assert abs(r["T_md"] / r["T_theory"] - 1) < 0.01            # a fraction of a percent (measured 0.3 %)
    assert r["a2_md"] < 0 and abs(r["a2_md"] / r["a2_theory"] - 1) < 0.35  # Sonine misses by ~22 %
    nu, err = r["collision_frequency_md"], r["collision_frequency_md_err"]
    # within the Enskog correction: between the Boltzmann and the Enskog values (4 sigma)
    assert r["collision_frequency_boltzmann"] - 4 * err < nu < r["collision_frequency_enskog"] * 1.01 + 4 * err


def test_fixed_interval_sampling_agrees_with_exact_integrals():
    """The paper's sampling every time unit and the exact time integrals estimate the same
    mean density; the exact integrals have the smaller error bars."""
    sim = Simulation(config(block=100.0), seed=9)
    sim.run(200.0, progress=False)
    sim.start_measuring()
    sampled = sim.run_sampled(4000.0, interval=1.0)
    exact = sim.fields()
    assert sampled.attrs["samples"] == 4000 and sampled.kinetic_energy.size == 4000
    # coarse-grain both to 4 x 4 blocks of the 40 x 20 grid, compare within 5 sigma
    coarse = lambda a: a.reshape(4, 10, 4, 5).sum(axis=(1, 3))  # noqa: E731
    diff = coarse(sampled.n.values) - coarse(exact.n.values)
    err = np.sqrt(coarse(exact.n_err.values ** 2) + coarse(sampled.n_err.values ** 2))
    assert np.all(np.abs(diff) < 5 * err + 1e-12)
    assert float(sampled.n.sum()) == pytest.approx(60.0)


def test_trajectory_fingerprints_are_those_recorded():
    """Issue 29: the engine's trajectories, bit for bit, as recorded before its split into
    modules (benchmarks/trajectory_hashes.json; regenerate it only for an intended change)."""
    import importlib.util
    import json as json_lib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "benchmarks"
    spec = importlib.util.spec_from_file_location("trajectory_hashes", root / "trajectory_hashes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    wanted = json_lib.loads((root / "trajectory_hashes.json").read_text())
    for name, config in module.CASES.items():
        found = module.fingerprint(config)
        if found["potential_sha256"] != wanted[name]["potential_sha256"]:
            pytest.skip("this machine's libm gives another cell potential: fingerprints not comparable")
        assert found == wanted[name], name


@pytest.mark.parametrize("lengths, alpha, delta", [((40.0, 40.0), 1.0, 0.0), ((40.0, 40.0), 0.85, 0.1643),
                                                   ((12.0, 12.0, 12.0), 0.85, 0.1643)])
def test_the_collisional_transfer_is_the_enskog_collisional_pressure(lengths, alpha, delta):
    """start_measuring(transfer=True): the engine's line-of-centres sums per slab, over the
    volume and the time, are the collisional normal stresses (the virial), equal on every axis
    and to the Enskog p_c (Henderson / Carnahan-Starling, with the inelastic and kick terms) of
    the homogeneous gas at n = 0.2 (measured 0.2 % in 60 x 60 x 1000); off, they stay zero."""
    import math

    from grainflow.kinetics import enskog_pressure

    D = len(lengths)
    V = math.prod(lengths)
    cfg = MDConfig(n_particles=int(0.2 * V), lengths=lengths, alpha=alpha, delta=delta, potential=None, w0=0.0)
    sim = Simulation(cfg, seed=5)
    sim.run(100.0, progress=False)
    sim.start_measuring(transfer=True)
    sim.run(400.0, progress=False)
    m = sim.measured()
    T, t, n = sim.velocity_moments()["temperature"], m["time"], cfg.n_particles / V
    stresses = [m[f"transfer_stress_{a}"].sum() / (V * t) for a in "xyz"[:D]]
    p_c = enskog_pressure(n, T, alpha=alpha, delta=delta, dim=D) - n * T
    assert m["transfer_heat_x"].size == int(lengths[0])
    for s in stresses:
        assert s == pytest.approx(p_c, rel=0.03)
    off = Simulation(cfg, seed=5)
    off.start_measuring()
    off.run(50.0, progress=False)
    assert not np.any(off.measured()["transfer_stress_x"])

"""Robustness: every bad input gets a clear error (exit status 2, one line, no traceback),
damaged files are detected, nothing hangs (the issue's examples and more: the case list
is `robustness_cases.CASES`; `python tests/robustness_cases.py` prints the count table)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from grainflow.errors import (
    CorruptCheckpointError,
    GrainflowInputError,
    InelasticCollapseError,
    TruncatedCheckpointError,
)
from grainflow.md import MDConfig, Simulation
from robustness_cases import CASES, classify, make_fixtures

GRAINFLOW = str(Path(sys.executable).with_name("grainflow"))


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    return make_fixtures(tmp_path_factory.mktemp("robust"))


@pytest.mark.parametrize("name,argv,expected", CASES, ids=[c[0] for c in CASES])
def test_cli_case(name, argv, expected, fixtures):
    got, out = classify(argv, fixtures, timeout=120)
    assert got == expected, f"{name}: {got}\n{out}"
    if got == "error":
        message = [line for line in out.strip().splitlines() if line.strip()]
        assert message and "Traceback" not in out


def small(**kw):
    return MDConfig(**{"n_particles": 40, "lengths": (20.0, 10.0), "w0": 1.0, "block": 10.0, **kw})


def test_a_checkpoint_with_bytes_overwritten_is_refused(tmp_path):
    sim = Simulation(small(), 3)
    sim.run(20, progress=False)
    path = sim.save(tmp_path / "c.ckpt")
    raw = bytearray(path.read_bytes())
    body_start = raw.index(b"\n") + 1
    middle = body_start + (len(raw) - body_start) // 2
    raw[middle:middle + 64] = bytes([0xAB]) * 64
    path.write_bytes(bytes(raw))
    with pytest.raises(CorruptCheckpointError):  # by the engine's checks or, at the latest, the checksum
        Simulation.load(path)
    path.write_bytes(bytes(raw[:middle]))
    with pytest.raises(TruncatedCheckpointError):
        Simulation.load(path)


def test_an_edited_checkpoint_header_is_refused(tmp_path):
    sim = Simulation(small(), 3)
    sim.run(5, progress=False)
    path = sim.save(tmp_path / "c.ckpt")
    head, body = path.read_bytes().split(b"\n", 1)
    for key, value in (("n_particles", 41), ("alpha", 0.9), ("lengths", [22.0, 10.0])):
        header = json.loads(head)
        header["config"][key] = value
        path.write_bytes(json.dumps(header).encode() + b"\n" + body)
        with pytest.raises(CorruptCheckpointError, match=key):
            Simulation.load(path)
    header = json.loads(head)
    header["seed"] = "x"
    path.write_bytes(json.dumps(header).encode() + b"\n" + body)
    with pytest.raises(CorruptCheckpointError, match="seed"):
        Simulation.load(path)


def test_an_inelastic_collapse_stops_with_a_clear_error():
    sim = Simulation(MDConfig(n_particles=100, lengths=(120.0, 30.0), alpha=0.5, delta=0.0, w0=2.0), 1)
    t0 = time.perf_counter()
    with pytest.raises(InelasticCollapseError, match="inelastic collapse"):
        sim.run(1e5, progress=False)
    assert time.perf_counter() - t0 < 30


def _cli(*args, **kw):
    return subprocess.run([GRAINFLOW, *map(str, args)], capture_output=True, text=True, timeout=300, **kw)


def test_resume_continues_a_run_checkpointed_during_equilibration(tmp_path):
    toml = tmp_path / "run.toml"
    toml.write_text("n_particles = 40\nlengths = [20.0, 10.0]\nw0 = 1.0\nblock = 10.0\n")
    whole = _cli("md", "run", toml, "--equilibrate", 30, "--duration", 50, "--seed", 4, "--out",
                 tmp_path / "whole.nc", "--json")
    assert whole.returncode == 0, whole.stderr
    # the same run interrupted 12 time units into its equilibration (as a checkpoint there
    # would leave it), then resumed by the CLI
    sim = Simulation(MDConfig.from_toml(toml), 4)
    sim.plan = {"equilibrate": 30.0, "duration": 50.0}
    sim.run(12, progress=False)
    sim.save(tmp_path / "c.ckpt")
    resumed = _cli("md", "run", toml, "--duration", 50, "--checkpoint", tmp_path / "c.ckpt", "--resume",
                   "--out", tmp_path / "resumed.nc", "--json")
    assert resumed.returncode == 0, resumed.stderr
    import xarray as xr
    a, b = xr.open_dataset(tmp_path / "whole.nc"), xr.open_dataset(tmp_path / "resumed.nc")
    assert a.attrs["measured_time"] == pytest.approx(50.0) and b.attrs["measured_time"] == pytest.approx(50.0)
    # the dynamics is the same event for event (equal counts); the measuring window starts at
    # 30 = 12 + 18 instead of 30 in one piece, a difference in the last bits of the time
    assert json.loads(whole.stdout)["events"] == json.loads(resumed.stdout)["events"]
    np.testing.assert_allclose(a["n"].values, b["n"].values, rtol=1e-12)
    # finished: resuming again asks for a longer --duration
    again = _cli("md", "run", toml, "--duration", 50, "--checkpoint", tmp_path / "c.ckpt", "--resume")
    assert again.returncode == 2 and "larger --duration" in again.stderr


def test_resume_refuses_a_contradicting_toml_or_seed(tmp_path):
    toml, other = tmp_path / "run.toml", tmp_path / "other.toml"
    toml.write_text("n_particles = 40\nlengths = [20.0, 10.0]\nw0 = 1.0\n")
    other.write_text("n_particles = 40\nlengths = [20.0, 10.0]\nw0 = 1.5\nalpha = 0.8\n")
    ckpt = tmp_path / "c.ckpt"
    first = _cli("md", "run", toml, "--equilibrate", 5, "--duration", 5, "--seed", 2, "--checkpoint", ckpt)
    assert first.returncode == 0, first.stderr
    bad = _cli("md", "run", other, "--duration", 10, "--checkpoint", ckpt, "--resume")
    assert bad.returncode == 2 and "contradicts the checkpoint" in bad.stderr and "alpha" in bad.stderr
    bad_seed = _cli("md", "run", toml, "--duration", 10, "--seed", 3, "--checkpoint", ckpt, "--resume")
    assert bad_seed.returncode == 2 and "seed" in bad_seed.stderr
    ok = _cli("md", "run", toml, "--duration", 10, "--checkpoint", ckpt, "--resume", "--json")
    assert ok.returncode == 0, ok.stderr


def _signal_and_wait(proc: subprocess.Popen, signum: int, timeout: float, failure: str) -> None:
    """Send `signum` and wait for the process to end; fail (and kill it) after `timeout` s."""
    proc.send_signal(signum)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(failure)


def test_ctrl_c_stops_a_long_md_run(tmp_path):
    toml = tmp_path / "run.toml"
    toml.write_text("n_particles = 2000\nlengths = [400.0, 200.0]\nw0 = 1.0\n")
    # as from a terminal: a shell without job control starts background jobs (a CI run in
    # the background, say) with SIGINT ignored, and Python then never installs its handler
    proc = subprocess.Popen([GRAINFLOW, "md", "run", str(toml), "--duration", "1e9", "--equilibrate", "0",
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(4)
    _signal_and_wait(proc, signal.SIGINT, 15, "md run ignored SIGINT")
    assert proc.returncode != 0


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(v) for v in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def test_sigterm_on_an_ensemble_stops_its_workers(tmp_path):
    toml = tmp_path / "run.toml"
    toml.write_text("n_particles = 2000\nlengths = [400.0, 200.0]\nw0 = 1.0\n")
    proc = subprocess.Popen([GRAINFLOW, "md", "ensemble", str(toml), "--store", str(tmp_path / "s"),
                             "--realisations", "2", "--workers", "2", "--duration", "1e9", "--equilibrate", "0",
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    workers = []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.5)
        workers = _children(proc.pid)
    assert workers, "the ensemble started no workers"
    time.sleep(2)
    _signal_and_wait(proc, signal.SIGTERM, 20, "md ensemble ignored SIGTERM")
    time.sleep(1)
    assert not [w for w in workers if _alive(w)], "workers orphaned"


def test_a_damaged_realisation_file_is_named_and_redone(tmp_path):
    from grainflow.md import run_ensemble

    cfg = small()
    store = tmp_path / "store"
    first = run_ensemble(cfg, 3, seed=1, equilibrate=2, duration=5, store=store, workers=1, progress=False)
    victim = sorted(store.glob("*.nc"))[1]
    victim.write_bytes(victim.read_bytes()[:100])
    with pytest.warns(UserWarning, match=victim.name):
        again = run_ensemble(cfg, 3, seed=1, equilibrate=2, duration=5, store=store, workers=1, progress=False)
    assert again.computed == 1
    for a, b in zip(first.datasets, again.datasets, strict=False):
        np.testing.assert_array_equal(a["n"].values, b["n"].values)


def test_a_killed_write_leaves_a_temporary_that_the_next_write_removes(tmp_path):
    from grainflow.io import atomic_write_bytes

    target = tmp_path / "r.json"
    atomic_write_bytes(target, b"old")
    stale = tmp_path / ".r.json.abc123.tmp"
    stale.write_bytes(b"half a write")
    atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"new" and not stale.exists()


def test_hydro_beyond_reach_fails_within_its_time_budget():
    # W0 = 5 on 32 x 16 resolves the barometric density (the up-front check passes) and still
    # stalls: the time budget's progress test stops it (on 16 x 8 it is refused at once)
    from grainflow.hydro import SolverError, steady_state
    from grainflow.theory.kinetics import DeltaModel
    from grainflow.theory.periodic import two_mode_potential

    t0 = time.perf_counter()
    with pytest.raises(SolverError, match="time budget"):
        steady_state(two_mode_potential((120.0, 30.0), 5.0), (120.0, 30.0), DeltaModel(0.85, 0.1643, 0.028),
                     n0=0.028, shape=(32, 16), time_budget=5.0)
    assert time.perf_counter() - t0 < 60


def test_phoresis_refuses_xi_below_its_quadrature_range():
    from grainflow.theory.phoresis import janus_multipoles, velocities

    with pytest.raises(GrainflowInputError, match="xi/R"):
        velocities(janus_multipoles(radius=1.0, W0=1.0, p=1.0), radius=1.0, xi=1e-6, gamma=1.0, eta=1.0)

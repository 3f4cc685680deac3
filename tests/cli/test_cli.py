"""The CLI contracts: --json prints one object with the documented keys, --out
writes NetCDF, --plot writes a figure, bad input gives a message, not a traceback."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.theory.periodic import two_mode_ukin

runner = CliRunner()


def run_json(*args):
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_periodic_two_mode_json_out_and_plot(tmp_path):
    out, png = tmp_path / "flow.nc", tmp_path / "flow.png"
    d = run_json("periodic", "--lx", "120", "--ly", "30", "--nx", "32", "--ny", "16", "--xi", "3",
                 "--gamma", "1", "--eta0", "1", "--w0", "1", "--out", str(out), "--plot", str(png))
    assert {"u_kin", "K_over_m_n0", "u_kin_closed_form"} <= d.keys()
    assert d["u_kin"] == pytest.approx(two_mode_ukin(120, 30, 3, 1, 1, 1), rel=1e-12)
    assert d["u_kin_closed_form"] == pytest.approx(d["u_kin"], rel=1e-12)
    ds = xr.open_dataset(out)
    assert {"W", "rho", "omega", "stream", "ux", "uy"} <= set(ds.data_vars)
    assert ds.attrs["xi"] == 3.0 and ds.attrs["potential"] == "two-mode"
    assert png.stat().st_size > 10_000


def test_periodic_from_potential_files(tmp_path):
    W = np.random.default_rng(0).standard_normal((16, 16))
    W = np.fft.ifft2(np.fft.fft2(W) * (np.abs(np.fft.fftfreq(16, 1 / 16))[:, None] < 3)
                     * (np.abs(np.fft.fftfreq(16, 1 / 16))[None, :] < 3)).real
    np.save(tmp_path / "W.npy", W)
    d = run_json("periodic", "--potential-file", str(tmp_path / "W.npy"), "--lx", "20", "--ly", "10")
    assert "u_kin_closed_form" not in d and d["u_kin"] > 0
    # a NetCDF written by grainflow carries its lengths
    run_json("periodic", "--potential-file", str(tmp_path / "W.npy"), "--lx", "20", "--ly", "10",
             "--out", str(tmp_path / "f.nc"))
    d2 = run_json("periodic", "--potential-file", str(tmp_path / "f.nc"))
    assert d2["u_kin"] == pytest.approx(d["u_kin"], rel=1e-12)


def test_periodic_scan_xi_and_aspect(tmp_path):
    d = run_json("periodic", "scan", "--param", "xi", "--min", "1e-2", "--max", "1e4", "--points", "25",
                 "--nx", "8", "--ny", "8", "--out", str(tmp_path / "s.nc"), "--plot", str(tmp_path / "s.png"))
    assert d["slope_small_xi"] == pytest.approx(2.0, abs=0.01)
    assert d["slope_large_xi"] == pytest.approx(-2.0, abs=0.01)
    assert np.allclose(d["u_kin"], d["u_kin_closed_form"], rtol=1e-10)
    assert (tmp_path / "s.png").exists() and (tmp_path / "s.nc").exists()
    a = run_json("periodic", "scan", "--param", "aspect", "--min", "1", "--max", "4", "--points", "4")
    assert len(a["aspect_ratio"]) == len(a["u_kin"]) == 4 and a["u_kin"][0] < 1e-15


def test_quiescent_cli(tmp_path):
    x = np.arange(64) * 30.0 / 64
    X, Y = np.meshgrid(x, x, indexing="ij")
    np.save(tmp_path / "sq.npy", -(np.cos(2 * np.pi * X / 30) + np.cos(2 * np.pi * Y / 30)))
    d = run_json("quiescent", "--potential-file", str(tmp_path / "sq.npy"), "--lx", "30", "--ly", "30", "--xi", "3")
    assert d["possible"] is False and d["linear_flow_source"] < 1e-12
    assert {"level_set_spread", "collinearity_defect", "case"} <= d.keys()
    xb = np.linspace(-5, 5, 81)
    Xb, Yb = np.meshgrid(xb, xb, indexing="ij")
    np.save(tmp_path / "iso.npy", Xb**2 + Yb**2)
    d = run_json("quiescent", "--potential-file", str(tmp_path / "iso.npy"), "--lx", "10", "--ly", "10", "--bounded")
    assert d["possible"] is True


@pytest.mark.parametrize("args,needle", [
    (["periodic", "--xi", "-1"], "Invalid value for '--xi': must be > 0, got -1"),
    (["periodic", "--lx", "0", "--ly", "30"], "Invalid value for '--lx'"),
    (["periodic", "--lx", "30"], "give both --lx and --ly"),
    (["periodic", "--potential-file", "/nonexistent/W.npy"], "does not exist"),
    (["quiescent", "--potential-file", "/nonexistent/W.npy"], "does not exist"),
])
def test_bad_input_is_a_message_not_a_traceback(args, needle):
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert needle in result.stderr and "Traceback" not in result.output


def test_console_script_is_installed():
    # the `grainflow` script that installation put beside this interpreter, not `python -m`
    script = Path(sys.executable).parent / "grainflow"
    assert script.is_file(), f"no console script at {script}"
    out = subprocess.run([str(script), "periodic", "--nx", "8", "--ny", "8", "--json"],
                         capture_output=True, text=True, check=True)
    assert json.loads(out.stdout)["u_kin"] > 0
    module = subprocess.run([sys.executable, "-m", "grainflow.cli", "version"], capture_output=True, text=True,
                            check=True)
    assert module.stdout.startswith("grainflow ")


def test_kinetics_cli_and_alpha_scan(tmp_path):
    d = run_json("kinetics", "--alpha", "0.85", "--delta", "0.1643", "--density", "0.028")
    for key in ("T_st", "a2", "eta0", "kappa0", "mu0", "G_T", "p_n", "p_T", "xi", "gamma",
                "mean_free_path", "collision_frequency", "is_linearly_stable"):
        assert key in d
    assert d["T_st"] == pytest.approx(1.0, abs=2e-3) and d["is_linearly_stable"] is True
    m = run_json("kinetics", "--approximation", "maxwellian")
    assert m["a2"] == 0.0 and m["mu0"] == 0.0
    s = run_json("kinetics", "--alpha-scan", "0.5:0.95:4", "--plot", str(tmp_path / "k.png"),
                 "--out", str(tmp_path / "k.nc"))
    assert len(s["alpha"]) == len(s["xi"]) == 4 and (tmp_path / "k.png").exists()
    result = runner.invoke(app, ["kinetics", "--delta", "0"])
    assert result.exit_code == 2 and "no homogeneous steady state" in result.stderr


def test_periodic_with_kinetic_coefficients():
    from grainflow.theory.kinetics import DeltaModel
    d = run_json("periodic", "--alpha", "0.85", "--delta", "0.1643", "--density", "0.028", "--w0", "2",
                 "--nx", "32", "--ny", "16")
    model = DeltaModel(0.85, 0.1643, 0.028)
    expected = two_mode_ukin(120, 30, model.xi, model.gamma, model.eta0, 2.0)
    assert d["u_kin"] == pytest.approx(expected, rel=1e-12)
    assert d["u_kin_over_sqrt_T0"] == pytest.approx(expected / model.steady_temperature**0.5, rel=1e-12)
    result = runner.invoke(app, ["periodic", "--alpha", "0.85"])
    assert result.exit_code == 2 and "--density" in result.stderr


def test_phoresis_cli(tmp_path):
    d = run_json("phoresis", "janus", "--xi", "0.85")
    assert {"V", "Omega", "speed"} <= d.keys()
    assert d["V"][0] == 0.0 and d["V"][2] > 0 and d["speed"] == pytest.approx(d["V"][2])
    assert d["quadrature_error"] < 1e-8
    s = run_json("phoresis", "scan", "--example", "janus", "--xi-min", "1e-2", "--xi-max", "1e2", "--points", "9",
                 "--plot", str(tmp_path / "fig2.png"), "--out", str(tmp_path / "fig2.nc"))
    assert len(s["speed"]) == 9 and 0.3 < s["xi_at_max"] < 3 and s["slope_large_xi"] < -1.8
    assert (tmp_path / "fig2.png").stat().st_size > 10_000 and (tmp_path / "fig2.nc").exists()
    a = run_json("phoresis", "scan", "--example", "active", "--points", "5")
    assert a["example"] == "active" and len(a["speed"]) == 5
    # a user potential in a Python file (executed as user code)
    (tmp_path / "pot.py").write_text(
        "import numpy as np\n"
        "def W(r, theta, phi):\n"
        "    return np.exp(-r) * (1 + np.cos(theta))\n")
    u = run_json("phoresis", "velocities", "--potential-file", f"{tmp_path / 'pot.py'}:W", "--xi", "0.85")
    assert u["V"][2] == pytest.approx(d["V"][2], rel=1e-9)
    assert any(pair[0] == [0, 0, 1, 0] for pair in u["pairs_V"])
    result = runner.invoke(app, ["phoresis", "velocities", "--potential-file", f"{tmp_path / 'pot.py'}:nope"])
    assert result.exit_code == 2 and "defines no function" in result.stderr


def test_md_run_cli(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('n_particles = 40\nlengths = [40.0, 20.0]\nalpha = 0.85\ndelta = 0.1643\n'
                   'potential = "two-mode"\nw0 = 2.0\nblock = 50.0\n')
    ck, out = tmp_path / "ck.bin", tmp_path / "run.nc"
    d = run_json("md", "run", str(cfg), "--duration", "500", "--equilibrate", "100", "--seed", "3",
                 "--out", str(out), "--checkpoint", str(ck))
    for key in ("events_per_second", "events", "temperature", "a2", "energy_drift", "wall_seconds"):
        assert key in d
    assert set(d["events"]) == {"collisions", "crossings", "reflections"} and d["events"]["collisions"] > 0
    ds = xr.open_dataset(out)
    assert {"n", "ux", "uy", "T", "n_err"} <= set(ds.data_vars) and ds.attrs["seed"] == 3
    assert ck.exists()
    # --resume measures until the run's measured time reaches --duration: 1000 extends it by 500
    again = run_json("md", "run", str(cfg), "--duration", "1000", "--checkpoint", str(ck), "--resume")
    assert again["time"] == pytest.approx(d["time"] + 500)
    result = runner.invoke(app, ["md", "run", str(tmp_path / "missing.toml")])
    assert result.exit_code == 2 and "does not exist" in result.stderr


def test_the_scans_behind_the_cli_are_library_functions():
    from grainflow.theory.kinetics import DeltaModel, alpha_scan
    from grainflow.theory.phoresis import janus_velocity, speed_scan

    ds = alpha_scan([0.8, 0.9], 0.1643, 0.028)
    assert ds["T_st"].values[1] == DeltaModel(0.9, 0.1643, 0.028).steady_temperature
    scan = speed_scan("janus", np.geomspace(0.1, 10.0, 5))
    assert scan["speed"].values[2] == pytest.approx(janus_velocity(1.0).speed, rel=1e-12)
    assert scan.attrs["xi_at_max_grid"] == 1.0 and 0.84 < scan.attrs["xi_at_max"] < 0.86  # refined on the solver
    assert "slope_small_xi_fit" in scan.attrs  # two decades: fitted too
    with pytest.raises(GrainflowInputError, match="example"):
        speed_scan("nope", [1, 2, 3])


def test_kinetics_response_prints_the_theory_of_the_gas_response():
    import json as _json

    from grainflow.kinetics import DeltaModel, response

    result = CliRunner().invoke(app, ["kinetics", "--response", "0.01,0.1", "--json"])
    assert result.exit_code == 0, result.output
    d = _json.loads(result.stdout)
    r = response([0.01, 0.1], DeltaModel(0.85, 0.1643, 0.028))
    assert d["n1"] == r.n1.tolist() and d["T1_free_streaming"] == r.T1_free_streaming and d["closure"] == "kinetic"
    bad = CliRunner().invoke(app, ["kinetics", "--response", "0.1,x"])
    assert bad.exit_code == 2 and "--response" in bad.output
    # the Navier-Stokes closure, and the kinetic one with measured Sonine coefficients
    ns = _json.loads(CliRunner().invoke(app, ["kinetics", "--response", "0.1", "--closure", "navier-stokes",
                                              "--json"]).stdout)
    assert ns["n1"] == response([0.1], DeltaModel(0.85, 0.1643, 0.028), closure="navier-stokes").n1.tolist()
    md = CliRunner().invoke(app, ["kinetics", "--response", "0.1", "--sonine", "3:-0.026,4:-0.0065", "--json"])
    expected = response([0.1], DeltaModel(0.85, 0.1643, 0.028), sonine={3: -0.026, 4: -0.0065})
    assert _json.loads(md.stdout)["T1"] == expected.T1.tolist()
    wrong = CliRunner().invoke(app, ["kinetics", "--response", "0.1", "--sonine", "3=-0.02"])
    assert wrong.exit_code == 2 and "--sonine" in wrong.output

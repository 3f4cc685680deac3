"""MD against both theories (`grainflow.compare`, `estimators`, `md.relaxation`,
`knudsen_scan`): the estimators on exact fields, their noise correction on synthetic
ensembles, the measured relaxation, the comparison's contract and its refusals."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.compare import compare, spectral_sample
from grainflow.errors import GrainflowInputError
from grainflow.estimators import flow_estimators, theory_energy_density, two_mode_shape
from grainflow.kinetics import DeltaModel
from grainflow.knudsen_scan import extrapolate
from grainflow.md.relaxation import relaxation_time
from grainflow.theory.periodic import two_mode_flow, two_mode_ukin

LX, LY = 40.0, 10.0


def _cells(lx, ly):
    return np.arange(int(lx)) + 0.5, np.arange(int(ly)) + 0.5


def test_mode_amplitude_of_the_closed_form_flow_is_its_prefactor():
    # Eq. (upart): u = P (Lx s_x c_y, -Ly c_x s_y) with P = 2 u_kin / hypot(Lx, Ly); any
    # density weighting returns P, and u_kin with uniform n is the closed form Eq. (ukinpart)
    x, y = _cells(120, 30)
    X, Y = np.meshgrid(x, y, indexing="ij")
    ux, uy = two_mode_flow(X, Y, 120, 30, 3.0, 1.0, 1.0, 1.0)
    pref = 2 * two_mode_ukin(120, 30, 3.0, 1.0, 1.0, 1.0) / math.hypot(120, 30)
    shape = two_mode_shape(x, y, (120, 30))
    rng = np.random.default_rng(0)
    n = 0.5 + rng.random(X.shape)
    est = flow_estimators(n, n * ux, n * uy, n * 1.0, mode_shape=shape, hydro_velocity=(ux, uy))
    assert est["mode_amplitude"] == pytest.approx(pref, rel=1e-12)
    assert est["hydro_field_amplitude"] == pytest.approx(1.0, rel=1e-12)
    assert est["correlation_mode"] == pytest.approx(1.0, rel=1e-12)
    one = np.ones_like(n)
    uniform = flow_estimators(one, ux, uy, theory_energy_density(one, ux, uy, one), mode_shape=shape)
    assert uniform["u_kin"] == pytest.approx(two_mode_ukin(120, 30, 3.0, 1.0, 1.0, 1.0), rel=1e-3)  # cell sums
    # T of a block = its e/n - (block-mean u)^2/2: the flow inside a block (3 x 3 cells
    # here) counts as heat, a small fraction of the flow's kinetic energy
    assert uniform["temperature_range"] < 0.5 * np.max(ux**2 + uy**2) * 0.1


def test_noise_correction_removes_the_bias_of_u_kin():
    # 40 realisations of a known flow plus noise much larger than it per cell: the raw
    # |mean j|^2 is biased high by the noise variance, the corrected one is not
    x, y = _cells(LX, LY)
    shape = two_mode_shape(x, y, (LX, LY))
    ux, uy = 1e-3 * shape[0], 1e-3 * shape[1]
    true = math.sqrt(np.mean(ux**2 + uy**2))
    rng = np.random.default_rng(1)
    R, sigma = 40, 0.1
    n = np.ones((R, *ux.shape))
    jx = ux + sigma * rng.standard_normal(n.shape)
    jy = uy + sigma * rng.standard_normal(n.shape)
    est = flow_estimators(n, jx, jy, n, mode_shape=shape)
    raw = math.sqrt(np.mean(jx.mean(0) ** 2 + jy.mean(0) ** 2))
    assert raw > true * 1.2  # the bias is real
    assert abs(est["u_kin"] - true) < 3 * est["u_kin_err"]
    assert abs(est["mode_amplitude"] - 1e-3) < 3 * est["mode_amplitude_err"]
    assert est["mode_amplitude_err"] == pytest.approx(sigma / math.sqrt(R * np.sum(shape[0]**2 + shape[1]**2)),
                                                      rel=0.3)


def test_spectral_sampling_is_exact_for_a_trigonometric_polynomial():
    nx, ny = 16, 8
    L = (20.0, 10.0)
    xg, yg = np.arange(nx) * L[0] / nx, np.arange(ny) * L[1] / ny
    f = lambda X, Y: 1 + np.cos(2 * np.pi * X / L[0]) * np.sin(4 * np.pi * Y / L[1]) + 0.3 * np.sin(6 * np.pi * X / L[0])  # noqa: E731
    X, Y = np.meshgrid(xg, yg, indexing="ij")
    x, y = _cells(*L)
    Xc, Yc = np.meshgrid(x, y, indexing="ij")
    assert np.allclose(spectral_sample(f(X, Y), L, x, y), f(Xc, Yc), atol=1e-12)


def test_relaxation_time_recovers_a_known_exponential_and_an_oscillating_envelope():
    rng = np.random.default_rng(2)
    t = np.linspace(10, 6000, 300)
    series = [{"time": t, "density_mode": -2 + 1.5 * np.exp(-t / 150) + 0.01 * rng.standard_normal(t.size),
               "temperature": 1 + 0.4 * np.exp(-t / 60) + 0.005 * rng.standard_normal(t.size),
               "flow_mode": 1e-3 * rng.standard_normal(t.size)} for _ in range(3)]
    rel = relaxation_time(series, multiple=2)
    assert rel.tau == pytest.approx(150, rel=0.25)
    fit = rel.fits["density_mode"]
    # settled where 1.5 exp(-t/150) meets the band of 3 sigma of the batch means
    band = 3 * 0.01 / math.sqrt(3 * 5)
    assert fit["t_settle"] == pytest.approx(150 * math.log(1.5 / band), abs=2 * fit["batch_width"])
    assert rel.settled == pytest.approx(fit["t_settle"] + 2 * fit["tau"])
    assert not rel.fits["flow_mode"]["ok"]  # pure noise is not a relaxation
    # a damped oscillation (the sloshing gas): the envelope, not the first fast decay
    for s in series:
        s["flow_mode"] = 1e-3 * np.exp(-t / 400) * np.cos(2 * np.pi * t / 500) + 2e-6 * rng.standard_normal(t.size)
    rel = relaxation_time(series, multiple=2)
    assert rel.fits["flow_mode"]["ok"] and rel.fits["flow_mode"]["tau"] == pytest.approx(400, rel=0.35)


def test_extrapolation_is_exact_on_a_line_and_states_its_form():
    ex = extrapolate([0.4, 0.2, 0.1], [2.0 + 3 * 0.4, 2.0 + 3 * 0.2, 2.0 + 3 * 0.1], [0.1, 0.1, 0.1])
    assert ex.value == pytest.approx(2.0) and ex.slope == pytest.approx(3.0)
    assert "r0 + r1 Kn" in ex.fit and ex.err > 0
    assert extrapolate([0.4], [1.0], [0.1]).value is None


def test_compare_small_box_contract(tmp_path):
    c = compare((LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=300.0,
                equilibrate=None, seed=2, out=tmp_path / "c")
    d = c.to_dict()
    for key in ("lengths", "n_particles", "knudsen", "w0", "alpha", "delta", "density", "equilibrate_used",
                "relaxation_time", "realisations", "duration", "events", "wall_seconds", "md", "perturbative",
                "hydro", "ratio_md_hydro", "ratio_md_hydro_err", "ratio_md_perturbative",
                "ratio_md_perturbative_err"):
        assert key in d, key
    assert d["n_particles"] == 40 and d["density"] == pytest.approx(0.1)
    for side in ("md", "perturbative", "hydro"):
        for key in ("u_kin", "mode_amplitude", "hydro_field_amplitude", "density_contrast", "temperature_range"):
            assert key in d[side], (side, key)
    for key in ("u_kin_err", "mode_amplitude_err", "hydro_field_amplitude_err"):
        assert key in d["md"]
    assert d["hydro"]["hydro_field_amplitude"] == pytest.approx(1.0, rel=1e-9)
    # the perturbative flow sampled on the cells is the closed form's
    model = DeltaModel(0.85, 0.1643, 0.1)
    pref = 2 * two_mode_ukin(LX, LY, model.xi, model.gamma, model.eta0, 1.0) / math.hypot(LX, LY)
    assert d["perturbative"]["mode_amplitude"] == pytest.approx(pref, rel=1e-9)
    assert d["relaxation_time"] > 0 and d["equilibrate_used"] >= d["relaxation_time"]
    assert d["knudsen"] == pytest.approx(model.mean_free_path / LY)
    json.dumps(d, allow_nan=False)  # standard JSON
    assert (tmp_path / "c" / "comparison.json").exists() and (tmp_path / "c" / "fields.nc").exists()
    # resumable: the same call reads the store, the hydro state and reruns nothing
    again = compare((LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=300.0,
                    equilibrate=d["equilibrate_used"], seed=2, out=tmp_path / "c")
    assert again.md["mode_amplitude"] == c.md["mode_amplitude"]
    # the renamed ratio (a rescaling, not a fit): the old names still read, with a warning
    assert "ratio_md_perturbative_rescaled" in d
    assert d["ratio_md_perturbative_fitted"] == d["ratio_md_perturbative_rescaled"]
    with pytest.warns(DeprecationWarning, match="ratio_md_perturbative_rescaled"):
        assert c.ratio_md_perturbative_fitted_err == c.ratio_md_perturbative_rescaled_err


@pytest.mark.parametrize("kwargs, word", [
    (dict(lengths=(40.5, 10.0)), "lx"),
    (dict(w0=3.0), "w0"),
    (dict(realisations=2), "realisations"),
    (dict(equilibrate=-1.0), "equilibrate"),
    (dict(density=None), "density"),
    (dict(potential="gaussian"), "potential"),
    (dict(out="FILE"), "out"),
])
def test_compare_refuses_bad_input_before_running(kwargs, word, tmp_path):
    args = dict(lengths=(LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=100.0)
    args.update(kwargs)
    if args.get("out") == "FILE":  # a file in the way of the output folder
        (tmp_path / "taken").write_text("x")
        args["out"] = tmp_path / "taken"
    with pytest.raises(GrainflowInputError, match=word):
        compare(args.pop("lengths"), **args)


def test_compare_cli_json(tmp_path):
    result = CliRunner().invoke(app, ["compare", "--lx", "40", "--ly", "10", "--density", "0.1", "--w0", "1",
                                      "--realisations", "3", "--duration", "200", "--equilibrate", "200",
                                      "--out", str(tmp_path / "c"), "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d["equilibrate_used"] == 200 and d["relaxation_time"] is None
    bad = CliRunner().invoke(app, ["compare", "--lx", "40.5", "--ly", "10", "--density", "0.1", "--json"])
    assert bad.exit_code == 2 and "lx" in bad.output


def test_reproduce_figK_smoke(tmp_path):
    from grainflow.reproduce import reproduce

    out = tmp_path / "res"
    summary = reproduce("figK", preset="smoke", out=out, progress=False)
    fk = summary["figK"]
    assert len(fk["records"]) == 2
    assert set(fk["extrapolated_ratio_md_hydro"]) == {"2"}
    for key in ("value", "err", "fit"):
        assert key in fk["extrapolated_ratio_md_hydro"]["2"]
        assert key in fk["extrapolated_ratio_md_perturbative"]["2"]
    for ext in (".png", ".pdf"):
        assert (out / f"figK_hydrodynamic_limit{ext}").stat().st_size > 1000
    assert (out / "figK_hydrodynamic_limit.nc").exists()
    assert "Fig. K" in (out / "summary.md").read_text()
    # the theories, whatever the MD noise: the cell estimator reproduces Eq. (ukinpart), the
    # O(W0^2) flow grows with the box at fixed density, and at W0 = 2 the nonlinear flow is
    # well below it (0.43 of it at Ly = 30, grainflow.hydro's measured ratio)
    small, large = sorted(fk["records"], key=lambda r: r["lengths"][1])
    for r in (small, large):
        assert r["perturbative"]["u_kin"] == pytest.approx(r["perturbative"]["u_kin_closed_form"], rel=5e-3)
    assert small["hydro"]["u_kin"] / small["perturbative"]["u_kin"] == pytest.approx(0.434, abs=0.01)
    assert 0.25 < large["hydro"]["u_kin"] / large["perturbative"]["u_kin"] < 0.4  # 0.31 measured
    assert large["perturbative"]["u_kin"] > 3 * small["perturbative"]["u_kin"]
    assert large["knudsen"] == pytest.approx(small["knudsen"] / 2, rel=1e-2)
    json.dumps(json.loads((out / "summary.json").read_text()), allow_nan=False)


def test_response_of_the_perturbative_fields_returns_the_kinetic_xi_and_gamma():
    # Eqs. (rhodef), (hydrostatic1), (heatlin) inverted: the linear fields of the theory
    # must give back the coefficients they were made with
    from grainflow.compare import perturbative_fields
    from grainflow.estimators import response_coefficients

    model = DeltaModel(0.85, 0.1643, 0.028)
    x, y = _cells(480, 120)
    pert = perturbative_fields(model, (480.0, 120.0), 0.5, x, y)
    e = theory_energy_density(pert["n"], pert["ux"], pert["uy"], pert["T"])
    r = response_coefficients(pert["n"], pert["n"] * pert["ux"], pert["n"] * pert["uy"], e, x=x, y=y,
                              lengths=(480, 120), w0=0.5, state=model.reference_state())
    assert r["xi"] == pytest.approx(model.xi, rel=1e-6)
    assert r["gamma"] == pytest.approx(model.gamma, rel=1e-6)
    kx, ky = 2 * np.pi / 480, 2 * np.pi / 120
    assert r["g_kx"] == pytest.approx(model.gamma / (1 + model.xi**2 * kx**2), rel=1e-6)
    assert r["g_ky"] == pytest.approx(model.gamma / (1 + model.xi**2 * ky**2), rel=1e-6)
    # the coefficient-free density route and the temperature route agree for the theory
    assert r["g_difference"] == pytest.approx(r["g_kx"] - r["g_ky"], rel=1e-6)
    assert r["g_difference_temperature"] == pytest.approx(r["g_difference"], rel=1e-6)


def test_extrapolation_with_four_points_is_quadratic():
    kn = np.array([0.05, 0.1, 0.2, 0.4])
    ex = extrapolate(kn, 1.5 + 2 * kn + 10 * kn**2, np.full(4, 0.05))
    assert ex.value == pytest.approx(1.5) and "Kn^2" in ex.fit
    assert ex(0.3) == pytest.approx(1.5 + 0.6 + 0.9)


def test_response_is_exact_for_the_theory_even_where_its_linear_density_is_negative():
    from grainflow.compare import perturbative_fields
    from grainflow.estimators import response_coefficients

    model = DeltaModel(0.85, 0.1643, 0.028)
    x, y = _cells(120, 30)
    pert = perturbative_fields(model, (120.0, 30.0), 2.0, x, y)
    assert pert["n"].min() < 0  # n0 + n1 at W0 = 2
    e = theory_energy_density(pert["n"], pert["ux"], pert["uy"], pert["T"])
    r = response_coefficients(pert["n"], pert["n"] * pert["ux"], pert["n"] * pert["uy"], e, x=x, y=y,
                              lengths=(120, 30), w0=2.0, state=model.reference_state())
    assert r["xi"] == pytest.approx(model.xi, rel=1e-6) and r["gamma"] == pytest.approx(model.gamma, rel=1e-6)


def test_a_hydro_failure_keeps_the_md_results(tmp_path, monkeypatch):
    import grainflow.hydro as hydro

    def fail(*args, **kwargs):
        raise hydro.SolverError("no convergence within newton_maxiter (test)")

    monkeypatch.setattr(hydro, "steady_state", fail)
    c = compare((LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=200.0,
                equilibrate=100.0, seed=1, workers=1)
    d = c.to_dict()
    assert d["hydro"] is None and "no convergence" in d["hydro_status"]
    assert d["ratio_md_hydro"] is None and d["md"]["mode_amplitude"] is not None
    assert d["md"]["hydro_field_amplitude"] is None


def test_xi_and_gamma_from_the_sources_of_two_boxes():
    from grainflow.knudsen_scan import fit_coefficients

    xi, gamma = 55.0, 1.4e-3

    def record(ly, kn):
        kx, ky = 2 * np.pi / (4 * ly), 2 * np.pi / ly
        g = gamma * (1 / (1 + xi**2 * kx**2) - 1 / (1 + xi**2 * ky**2))
        return {"lengths": [4 * ly, ly], "knudsen": kn,
                "md": {"response": {"g_difference": g, "g_difference_err": 1e-2 * g}},
                "perturbative": {"response": {"xi": 69.9, "gamma": 1.368e-3}}}

    fc = fit_coefficients([record(120, 0.1), record(240, 0.05), record(480, 0.025)])
    assert fc["xi"] == pytest.approx(xi, rel=1e-4) and fc["gamma"] == pytest.approx(gamma, rel=1e-4)
    assert fc["xi_err"] > 0 and fc["boxes"] == 3
    assert fit_coefficients([record(120, 0.1)]) is None

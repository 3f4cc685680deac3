"""MD against both theories (`grainflow.compare`, `estimators`, `md.relaxation`,
`knudsen_scan`): the estimators on exact fields, their noise correction on synthetic
ensembles, the measured relaxation, the comparison's contract and its refusals."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.estimators import flow_estimates
from grainflow.experiments.convection import compare
from grainflow.experiments.knudsen import extrapolate
from grainflow.grids import spectral_sample
from grainflow.md.fields import CellFields
from grainflow.md.relaxation import relaxation_time
from grainflow.potentials import two_mode_shape
from grainflow.theory.kinetics import DeltaModel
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
    cells = CellFields.from_theory(n, (ux, uy), np.ones_like(n), lengths=(120, 30))
    est = flow_estimates(cells, shape=shape, weight="density", hydro_shape=(ux, uy))
    assert est["mode_amplitude"] == pytest.approx(pref, rel=1e-12)
    assert est["hydro_field_amplitude"] == pytest.approx(1.0, rel=1e-12)
    assert est["correlation_mode"] == pytest.approx(1.0, rel=1e-12)
    one = np.ones_like(n)
    uniform = flow_estimates(CellFields.from_theory(one, (ux, uy), one, lengths=(120, 30)), shape=shape, weight="density")
    # the uniform weight with n0 = 1 gives the same numbers for a uniform density
    same = flow_estimates(CellFields.from_theory(one, (ux, uy), one, lengths=(120, 30)), shape=shape, n0=1.0)
    assert same["u_kin"] == pytest.approx(uniform["u_kin"], rel=1e-12)
    assert same["mode_amplitude"] == pytest.approx(uniform["mode_amplitude"], rel=1e-12)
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
    est = flow_estimates(CellFields.from_densities(n, np.stack([jx, jy], axis=1), n, lengths=(LX, LY)), shape=shape,
                         weight="density")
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
    c = compare("two-mode", (LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=300.0,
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
    # the equilibration used is the pilots' settling time, rounded up (md.relaxation)
    from grainflow.md.relaxation import rounded_up

    assert d["relaxation_time"] > 0 and d["equilibrate_used"] == rounded_up(d["relaxation"]["settled"])
    assert d["knudsen"] == pytest.approx(model.mean_free_path / LY)
    json.dumps(d, allow_nan=False)  # standard JSON
    assert (tmp_path / "c" / "comparison.json").exists() and (tmp_path / "c" / "fields.nc").exists()
    # resumable: the same call reads the store, the hydro state and reruns nothing
    again = compare("two-mode", (LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=300.0,
                    equilibrate=d["equilibrate_used"], seed=2, out=tmp_path / "c")
    assert again.md["mode_amplitude"] == c.md["mode_amplitude"] and again.events == c.events
    # no old names (version 0.1.0 was never released: no aliases)
    assert "ratio_md_perturbative_rescaled" in d and "ratio_md_perturbative_fitted" not in d
    assert not hasattr(c, "ratio_md_perturbative_fitted")


@pytest.mark.parametrize("kwargs, word", [
    (dict(lengths=(40.5, 10.0)), "lx"),
    (dict(w0=3.0), "w0"),
    (dict(realisations=2), "realisations"),
    (dict(equilibrate=-1.0), "equilibrate"),
    (dict(density=None), "density"),
    (dict(W="gaussian"), "potential"),
    (dict(W="two-mode", w0=None), "w0"),
    (dict(W=np.zeros((4, 4)), w0=None), "no flow"),
    (dict(W=lambda x, y: x, w0=1.0), "w0"),
    (dict(out="FILE"), "out"),
])
def test_compare_refuses_bad_input_before_running(kwargs, word, tmp_path):
    args = dict(lengths=(LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=100.0)
    args.update(kwargs)
    if args.get("out") == "FILE":  # a file in the way of the output folder
        (tmp_path / "taken").write_text("x")
        args["out"] = tmp_path / "taken"
    with pytest.raises(GrainflowInputError, match=word):
        compare(args.pop("W", "two-mode"), args.pop("lengths"), **args)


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


def _theory_response(model, lengths, w0, negative=False):
    from grainflow.experiments.convection import _response, perturbative_fields, resolve_potential
    from grainflow.md import MDConfig

    config = MDConfig(n_particles=100, lengths=lengths, potential="two-mode", w0=w0)
    pert = perturbative_fields(model, resolve_potential("two-mode", lengths, w0=w0), config)
    if negative:
        assert pert["n"].min() < 0  # n0 + n1 at W0 = 2
    cells = CellFields.from_theory(pert["n"], pert["u"], pert["T"], lengths=lengths)
    return _response(cells, w0, model.reference_state())


def test_response_of_the_perturbative_fields_returns_the_kinetic_xi_and_gamma():
    # Eqs. (rhodef), (hydrostatic1), (heatlin) inverted: the linear fields of the theory
    # must give back the coefficients they were made with

    model = DeltaModel(0.85, 0.1643, 0.028)
    x, y = _cells(480, 120)
    r = _theory_response(model, (480.0, 120.0), 0.5)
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

    model = DeltaModel(0.85, 0.1643, 0.028)
    x, y = _cells(120, 30)
    r = _theory_response(model, (120.0, 30.0), 2.0, negative=True)
    assert r["xi"] == pytest.approx(model.xi, rel=1e-6) and r["gamma"] == pytest.approx(model.gamma, rel=1e-6)


def test_a_hydro_failure_keeps_the_md_results(tmp_path, monkeypatch):
    import grainflow.hydro as hydro

    def fail(*args, **kwargs):
        raise hydro.SolverError("no convergence within newton_maxiter (test)")

    monkeypatch.setattr(hydro, "steady_state", fail)
    c = compare("two-mode", (LX, LY), alpha=0.85, delta=0.1643, density=0.1, w0=1.0, realisations=3, duration=200.0,
                equilibrate=100.0, seed=1, workers=1)
    d = c.to_dict()
    assert d["hydro"] is None and "no convergence" in d["hydro_status"]
    assert d["ratio_md_hydro"] is None and d["md"]["mode_amplitude"] is not None
    assert d["md"]["hydro_field_amplitude"] is None


def test_xi_and_gamma_from_the_sources_of_two_boxes():
    from grainflow.experiments.knudsen import fit_coefficients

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


def test_compare_takes_a_users_potential_file_in_2d_and_3d(tmp_path):
    # issue 34: one code path for any W. The two-mode W written to a NetCDF file on the grid
    # x_i = i L/n is the same potential (its trigonometric interpolant is exact): the same
    # theory, to round-off, as the named W, and MD projected on the theory's own flow
    import xarray as xr

    from grainflow.potentials import three_mode_potential, two_mode_potential

    x, y = np.arange(16) * LX / 16, np.arange(8) * LY / 8
    X, Y = np.meshgrid(x, y, indexing="ij")
    path = tmp_path / "W.nc"
    xr.Dataset({"W": (("x", "y"), two_mode_potential((LX, LY), 1.0)(X, Y))}, coords={"x": x, "y": y}).to_netcdf(path)
    args = dict(density=0.1, realisations=3, duration=150.0, equilibrate=50.0, seed=4, workers=1)
    named = compare("two-mode", (LX, LY), w0=1.0, **args)
    user = compare(str(path), (LX, LY), **args)
    assert user.potential["kind"] == "file" and user.potential["label"] == str(path)
    assert user.u_kin_perturbative == pytest.approx(named.u_kin_perturbative, rel=1e-9)
    assert user.potential["max_abs"] == pytest.approx(named.potential["max_abs"], rel=1e-12)
    # the theory projected on its own flow: the perturbative amplitude times the flow's
    # n0-weighted norm is the theory's u_kin along itself
    assert user.perturbative["correlation_mode"] == pytest.approx(1.0, rel=1e-9)
    assert math.isfinite(user.ratio_md_perturbative) and user.ratio_md_perturbative_err > 0
    assert user.hydro is not None and user.hydro["hydro_field_amplitude"] == pytest.approx(1.0, rel=1e-9)
    assert named.md["response"] and "response" not in user.md  # the response is the two-mode W's
    with pytest.raises(GrainflowInputError, match="not lengths"):
        compare(str(path), (2 * LX, LY), **args)
    # 3D: an .npy file of the three-mode W on a coarser grid than the MD cells
    L3 = (12.0, 8.0, 8.0)
    g = [np.arange(n) * L / n for n, L in zip((6, 4, 4), L3, strict=True)]
    np.save(tmp_path / "W3.npy", three_mode_potential(L3, 1.0)(*np.meshgrid(*g, indexing="ij")))
    c3 = compare(str(tmp_path / "W3.npy"), L3, density=0.05, realisations=3, duration=60.0, equilibrate=20.0, seed=1,
                 workers=1)
    named3 = compare("three-mode", L3, w0=1.0, density=0.05, realisations=3, duration=60.0, equilibrate=20.0,
                     seed=1, workers=1)
    assert c3.dim == 3 and c3.hydro is None and c3.u_kin_perturbative == pytest.approx(named3.u_kin_perturbative,
                                                                                       rel=1e-9)
    # the 3D pattern is the theory's own flow for both: the same ratio definition
    assert c3.perturbative["mode_amplitude"] == pytest.approx(named3.perturbative["mode_amplitude"], rel=1e-6)


def test_compare_cli_takes_a_potential_file(tmp_path):
    from grainflow.potentials import two_mode_potential

    x, y = np.arange(8) * LX / 8, np.arange(4) * LY / 4
    np.save(tmp_path / "W.npy", two_mode_potential((LX, LY), 1.0)(*np.meshgrid(x, y, indexing="ij")))
    result = CliRunner().invoke(app, ["compare", "--potential", str(tmp_path / "W.npy"), "--lx", "40", "--ly", "10",
                                      "--density", "0.1", "--realisations", "3", "--duration", "100",
                                      "--equilibrate", "50", "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout.strip().splitlines()[-1])
    assert d["potential"]["kind"] == "file" and d["w0"] is None and math.isfinite(d["ratio_md_perturbative"])
    bad = CliRunner().invoke(app, ["compare", "--potential", str(tmp_path / "missing.npy"), "--json"])
    assert bad.exit_code == 2 and "missing.npy" in bad.output


def test_an_array_potential_on_the_cell_centres_or_the_nodes(tmp_path):
    # the same W given at the MD cell centres (grid="cells", or a NetCDF whose coordinates start
    # at h/2) and on the nodes x_i = i L/n makes the same cell values and the same theory
    import xarray as xr

    from grainflow.experiments.convection import perturbative_fields, resolve_potential
    from grainflow.md import MDConfig
    from grainflow.potentials import two_mode_potential

    L = (LX, LY)
    W = two_mode_potential(L, 1.0)
    xc, yc = np.arange(40) + 0.5, np.arange(10) + 0.5
    xn, yn = np.arange(40) * 1.0, np.arange(10) * 1.0
    on_cells = W(*np.meshgrid(xc, yc, indexing="ij"))
    on_nodes = W(*np.meshgrid(xn, yn, indexing="ij"))
    named = MDConfig(n_particles=40, lengths=L, potential="two-mode", w0=1.0).cell_values()
    gas = DeltaModel(0.85, 0.1643, 0.1)
    u_named = perturbative_fields(gas, resolve_potential("two-mode", L, w0=1.0),
                                  MDConfig(n_particles=40, lengths=L, potential="two-mode", w0=1.0))["u_kin_closed_form"]
    path = tmp_path / "cells.nc"
    xr.Dataset({"W": (("x", "y"), on_cells)}, coords={"x": xc, "y": yc}).to_netcdf(path)
    for given, grid in ((on_cells, "cells"), (on_nodes, "nodes"), (on_nodes, None), (str(path), None)):
        pot = resolve_potential(given, L, grid=grid)
        cfg = MDConfig(n_particles=40, lengths=L, **pot.md_options)
        assert np.allclose(cfg.cell_values(), named, rtol=0, atol=1e-12), grid
        assert perturbative_fields(gas, pot, cfg)["u_kin_closed_form"] == pytest.approx(u_named, rel=1e-9)
    # the cell values read as nodes are W shifted by half a cell: a different potential
    wrong = MDConfig(n_particles=40, lengths=L, **resolve_potential(on_cells, L).md_options).cell_values()
    assert not np.allclose(wrong, named, atol=1e-3)
    with pytest.raises(GrainflowInputError, match="cell centres, not the nodes|not the nodes"):
        resolve_potential(str(path), L, grid="nodes")
    with pytest.raises(GrainflowInputError, match="grid must be"):
        resolve_potential(on_cells, L, grid="corners")

"""`grainflow reproduce` end to end on the seconds-long `smoke` preset: the summary's
contract (keys, equal-length lists), PNG + PDF + NetCDF, resuming from the stores."""

import json

import pytest
from test_report import check_page
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.reproduce import ASPECT_RATIOS, reproduce

FIG1_LISTS = ("aspect_ratios", "u_kin_md", "u_kin_md_err", "u_kin_theory", "reynolds", "mach", "knudsen",
              "density_contrast")


def test_fig1_and_figC_smoke(tmp_path):
    out = tmp_path / "res"
    summary = reproduce("fig1", preset="smoke", out=out, progress=False)
    f1 = summary["fig1"]
    assert all(len(f1[k]) == len(ASPECT_RATIOS) for k in FIG1_LISTS)
    assert f1["aspect_ratios"] == sorted(ASPECT_RATIOS)
    assert f1["events"] > 0 and f1["wall_seconds"] > 0
    # theory in absolute units: zero in the square box, growing with Lx/Ly
    assert f1["u_kin_theory"][0] == 0.0
    assert all(a < b for a, b in zip(f1["u_kin_theory"][1:], f1["u_kin_theory"][2:], strict=False))
    assert all(e > 0 for e in f1["u_kin_md_err"])
    assert all(0.9 < T < 1.1 for T in f1["temperature_md"])  # the driven gas at T ~ T_init
    for ext in (".png", ".pdf"):
        assert (out / f"fig1_ukin_vs_aspect{ext}").stat().st_size > 1000
    assert (out / "fig1_ukin_vs_aspect.nc").exists()
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["fig1"]["u_kin_md"] == f1["u_kin_md"]
    assert "Fig. 1" in (out / "summary.md").read_text()
    # a second figure reuses the stored ensembles (nothing is simulated again) and the
    # summary keeps fig1
    again = reproduce("figC", preset="smoke", out=out, progress=False)
    assert again["fig1"]["u_kin_md"] == f1["u_kin_md"]
    assert again["figC"]["u_kin_md"] == pytest.approx(f1["u_kin_md"][0])
    assert (out / "figC_flow_square_box.pdf").exists()
    # the nonlinear-hydrodynamics column (off in smoke by default; on in quick and paper):
    # deterministic, so checked against the values measured at the MD's densities
    with_hydro = reproduce("fig1", preset="smoke", out=out, progress=False, hydro=True)["fig1"]
    assert with_hydro["u_kin_md"] == f1["u_kin_md"]
    h = with_hydro["u_kin_hydro"]
    assert all(status == "converged" for status in with_hydro["hydro_status"])
    assert h[-1] == pytest.approx(3.0274e-4, rel=1e-4) and h[1] == pytest.approx(4.8263e-5, rel=1e-4)
    assert h[0] < 1e-2 * h[-1]  # the square box: no O(W^2) flow, only a higher-order one
    assert all(u < t for u, t in zip(h[1:], with_hydro["u_kin_theory"][1:], strict=False))  # below the O(W0^2) theory
    assert "Nonlinear hydrodynamics" in (out / "summary.md").read_text()
    page = check_page(out)  # index.html: every figure, every number as in summary.json
    assert page.sections == ["fig1", "figC"]


def test_reproduce_cli_and_bad_input(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["reproduce", "figA", "--preset", "smoke", "--out", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d["figA"]["slope_small_xi"] == pytest.approx(2.0, abs=0.01)
    assert d["figA"]["slope_large_xi"] == pytest.approx(-2.0, abs=0.01)
    result = runner.invoke(app, ["reproduce", "fig9"])
    assert result.exit_code == 2
    with pytest.raises(GrainflowInputError, match="preset"):
        reproduce("fig1", preset="fast", out=tmp_path, progress=False)
    result = runner.invoke(app, ["reproduce", "fig1", "--preset", "smoke", "--out", str(tmp_path),
                                 "--scheduler", "tcp://127.0.0.1:9"])
    assert result.exit_code == 2 and "cannot reach the Dask scheduler" in result.output


def test_fig2md_smoke(tmp_path):
    """The fig2md pipeline: summary key `fig2md` is a list of measurement records, with the
    figure and the polar fields written."""
    summary = reproduce("fig2md", preset="smoke", out=tmp_path, progress=False, workers=1)
    records = summary["fig2md"]
    assert isinstance(records, list) and len(records) == 1
    rec = records[0]
    assert rec["boundary"] == "no-slip" and len(rec["velocity"]) == 3 and rec["velocity_theory"][2] > 0
    assert (tmp_path / "fig2md_phoresis_janus_md.png").stat().st_size > 1000
    assert (tmp_path / "fig2md" / "fields_n0.1_no-slip.nc").exists()
    assert (tmp_path / "fig2md" / "profiles_n0.1_no-slip.nc").exists()
    assert (tmp_path / "fig2md_profiles.png").stat().st_size > 1000
    for key in ("velocity_theory_unbounded", "velocity_fields", "velocity_fields_err", "gas"):
        assert key in rec, key
    assert "Fig. 2 in MD" in (tmp_path / "summary.md").read_text()
    assert check_page(tmp_path).sections == ["fig2md"]
    json.dumps(summary, allow_nan=False)


FIGR_LISTS = ("modes", "k", "k_lambda", "n_response", "n_response_err", "T_response", "T_response_err",
              "n_theory_ideal", "T_theory_ideal", "n_theory_enskog", "T_theory_enskog", "ratio_n_md_enskog",
              "ratio_n_md_enskog_err", "ratio_T_md_enskog", "ratio_T_md_enskog_err", "hydrostatic", "hydrostatic_err",
              "n_even", "n_even_err", "T_even", "T_even_err", "n_second", "n_second_err", "temperature_md",
              "temperature_md_err", "duration", "equilibrate", "seed", "events")


def test_figR_smoke(tmp_path, monkeypatch):
    """Fig. R through the CLI on the smoke preset: the summary entry's lists (one value per
    mode, sorted by k), the theory beside MD, the files; a rerun resumes every store and
    simulates nothing."""
    import xarray as xr

    from grainflow.reproduce.presets import RESPONSE_PRESETS

    rp = RESPONSE_PRESETS["smoke"]
    result = CliRunner().invoke(app, ["reproduce", "figR", "--preset", "smoke", "--out", str(tmp_path),
                                      "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    f = json.loads(result.stdout)["figR"]
    assert all(len(f[k]) == len(rp.modes) for k in FIGR_LISTS), {k: len(f[k]) for k in FIGR_LISTS}
    assert f["modes"] == sorted(rp.modes) and f["k_lambda"] == sorted(f["k_lambda"])
    assert f["seed"] == [rp.seed(m) for m in f["modes"]] and f["equilibrate"] == [rp.equilibrate] * len(rp.modes)
    assert f["duration"] == [rp.max_duration] * len(rp.modes)
    assert all(n < 0 for n in f["n_theory_enskog"] + f["n_theory_ideal"])  # W raises: fewer grains
    assert f["n_free_streaming"] < 0 and f["T_free_streaming"] == pytest.approx(-0.0528, abs=1e-3)  # = a2
    assert all(0.5 < h < 1.5 for h in f["hydrostatic"])  # noise, but the balance's order
    assert f["events_total"] == sum(f["events"]) > 0
    for ext in (".png", ".pdf"):
        assert (tmp_path / f"figR_response{ext}").stat().st_size > 1000
    table = xr.open_dataset(tmp_path / "figR" / "response.nc")
    assert table["mode"].values.tolist() == f["modes"]
    assert table["n_response"].values.tolist() == pytest.approx(f["n_response"])
    for m in rp.modes:
        assert (tmp_path / "figR" / f"M{m}.json").exists()
        assert len(list((tmp_path / "figR" / f"M{m}" / "plus").glob("realization_*.nc"))) == rp.realisations
    assert "Fig. R" in (tmp_path / "summary.md").read_text()
    page = check_page(tmp_path)
    assert page.sections == ["figR"] and "figR/response.nc" in page.links
    stored = {p: p.stat().st_mtime_ns for p in (tmp_path / "figR").rglob("realization_*.nc")}

    def refuse(*args, **kwargs):
        raise AssertionError("a resumed figR simulated again")

    monkeypatch.setattr("grainflow.md.ensemble._default_executor", refuse)
    again = reproduce("figR", preset="smoke", out=tmp_path, progress=False, workers=1)["figR"]
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "figR").rglob("realization_*.nc")} == stored
    assert again["n_response"] == f["n_response"] and again["hydrostatic"] == f["hydrostatic"]
    json.dumps(again, allow_nan=False)


def test_the_response_presets_repeat_the_example():
    """The quick preset's schedule is examples/response_scan.py's: the durations, seeds and
    equilibrations of its records (runs/response2d/M*.json), so its stores are the same ensembles."""
    from grainflow.reproduce.presets import RESPONSE_PRESETS

    quick = RESPONSE_PRESETS["quick"]
    assert quick.lengths == (2654.0, 30.0) and quick.density == 0.028 and quick.w0 == 0.2
    assert quick.realisations == 4 and quick.equilibrate is None  # measure_response's rule: max(1000, 3 tau)
    assert quick.modes == (33, 25, 19, 14, 10, 7, 5, 3)
    assert [quick.duration(m) for m in quick.modes] == [12000.0, 20000.0, 35000.0, 65000.0] + [1e5] * 4
    assert [quick.seed(m) for m in quick.modes] == [68, 60, 54, 49, 45, 42, 40, 38]
    assert [round(3 * quick.tau(m), 2) for m in (7, 5, 3)] == [1126.13, 2207.21, 6131.15]  # the records' equilibrations
    paper = RESPONSE_PRESETS["paper"]
    assert set(paper.modes) > set(quick.modes) and min(paper.modes) == 1 and max(paper.modes) == 33
    assert paper.duration(33) == 12000.0 and paper.duration(5) == 508000.0 and paper.duration(1) == 1e6


def test_a_preset_with_another_duration_gets_its_own_stores(tmp_path, monkeypatch):
    """Rerunning into an old results folder after a preset's duration changed (as the
    quick preset's did) runs new ensembles beside the old ones, not an error."""
    import dataclasses

    from grainflow.reproduce import PRESETS
    out = tmp_path / "res"
    first = reproduce("fig1", preset="smoke", out=out, progress=False)["fig1"]
    monkeypatch.setitem(PRESETS, "smoke", dataclasses.replace(PRESETS["smoke"], duration=1000.0))
    second = reproduce("fig1", preset="smoke", out=out, progress=False)["fig1"]
    assert second["duration"] == 1000.0 and second["u_kin_md"] != first["u_kin_md"]
    stores = sorted(p.name for p in (out / "md").iterdir())
    assert "ensemble_Lx120_Ly30_T2000" in stores and "ensemble_Lx120_Ly30_T1000" in stores

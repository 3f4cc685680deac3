"""experiments.optimal_md (issue 37, part 2): the MD-in-the-loop search on a tiny box: the loop
runs, stores every evaluation, resumes without re-running MD, and verifies on fresh seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.experiments.optimal_md import fourier_potential, optimal_md
from grainflow.theory.optimal import fourier_basis

L = (40.0, 10.0)
SMALL = dict(rms=0.5, modes=1, density=0.1, generations=1, popsize=2, realisations=3, duration=150.0,
             equilibrate=50.0, max_equilibrate=100.0, seed=5, workers=1, build_up_shape=(16, 8))


def test_fourier_potential_is_the_basis_field():
    b = fourier_basis(L, 1, shape=(16, 8))
    c = np.random.default_rng(0).normal(size=b.size)
    x, y = np.meshgrid(np.arange(16) * L[0] / 16, np.arange(8) * L[1] / 8, indexing="ij")
    assert np.allclose(fourier_potential(L, b.m, b.kind, c)(x, y), b.field(c), atol=1e-12)


def test_the_starts_are_measured_stored_and_resumed(tmp_path):
    b = fourier_basis(L, 1, shape=(32, 8))
    start = np.random.default_rng(1).normal(size=b.size)
    out = tmp_path / "opt"
    args = {**SMALL, "generations": 0, "verify": False}
    r = optimal_md(L, out=out, start_coefficients=start, **args)
    assert [e["label"] for e in r.evaluations] == ["the two-mode W", "the hydrodynamic optimum"]
    assert all(e["build_up"] is None or e["build_up"] > 0 for e in r.evaluations)
    assert r.evaluations[1]["coefficients"] == pytest.approx(list(start / np.linalg.norm(start)))
    stamp = (out / "evaluations.json").stat().st_mtime_ns
    again = optimal_md(L, out=out, start_coefficients=start, **args)
    assert [e["u_kin"] for e in again.evaluations] == [e["u_kin"] for e in r.evaluations]
    assert (out / "evaluations.json").stat().st_mtime_ns == stamp


@pytest.mark.slow
def test_the_loop_runs_resumes_and_verifies(tmp_path):
    b = fourier_basis(L, 1, shape=(32, 8))
    start = np.random.default_rng(1).normal(size=b.size)
    out = tmp_path / "opt"
    r = optimal_md(L, out=out, start_coefficients=start, **SMALL)
    d = r.to_dict()
    # two starts + one generation of two candidates, each stored with its error and build-up
    assert len(d["history"]) == 4
    assert all(h["u_kin_err"] is not None and h["equilibrate"] >= 50.0 for h in d["history"])
    assert d["winner"]["u_kin"] - 2 * d["winner"]["u_kin_err"] == max(
        e["u_kin"] - 2 * e["u_kin_err"] for e in r.evaluations)
    v = d["verification"]["box"]
    assert v["seed"] != d["winner"]["seed"] and v["winner"]["realisations"] == 6
    assert (out / "optimal_md.json").exists() and (out / "evaluations.json").exists()
    # a rerun replays CMA-ES from the store: the same evaluations, no new MD
    stamp = (out / "evaluations.json").stat().st_mtime_ns
    again = optimal_md(L, out=out, start_coefficients=start, **SMALL)
    assert [e["u_kin"] for e in again.evaluations] == [e["u_kin"] for e in r.evaluations]
    assert (out / "evaluations.json").stat().st_mtime_ns == stamp
    # other settings in the same folder are refused
    with pytest.raises(GrainflowInputError, match="other settings"):
        optimal_md(L, out=out, start_coefficients=start, **{**SMALL, "duration": 300.0})
    assert json.loads((out / "optimal_md.json").read_text())["rms"] == 0.5


def test_bad_input_is_refused_before_md(tmp_path):
    with pytest.raises(GrainflowInputError, match="out is required"):
        optimal_md(L, **SMALL)
    with pytest.raises(GrainflowInputError, match="lengths"):
        optimal_md((40.0, 10.0, 10.0), out=tmp_path / "x", **SMALL)
    with pytest.raises(GrainflowInputError, match="start_coefficients"):
        optimal_md(L, out=tmp_path / "y", start_coefficients=[1.0, 2.0], **SMALL)


def _verified(lengths, c):
    from grainflow.experiments.optimal_md import OptimalMD

    run = {"equilibrate": 10.0, "duration": 20.0, "realisations": 3, "seed": 9, "u_kin": 2.0, "u_kin_err": 0.1}
    box = {"winner": run, "two_mode": {**run, "u_kin": 1.0, "seed": 10}, "gain": 2.0, "gain_err": 0.2}
    return OptimalMD(lengths, 0.5, 1, [], {"coefficients": list(c)}, {}, {"box": box},
                     {"density": 0.1}, 0.0)


def test_the_shipped_winner_is_the_potential_at_the_cell_centres(tmp_path):
    from grainflow.experiments.optimal_md import ship_winner
    from grainflow.io import load_potential

    b = fourier_basis(L, 1, shape=(8, 8))
    c = np.random.default_rng(2).normal(size=b.size)
    c /= np.linalg.norm(c)
    npy, js = ship_winner(_verified(L, c), tmp_path)
    assert npy.name == "W_40x10.npy" and js.name == "W_40x10.json"
    W = np.load(npy)
    x, y = np.meshgrid(np.arange(40) + 0.5, np.arange(10) + 0.5, indexing="ij")
    assert np.allclose(W, fourier_potential(L, b.m, b.kind, 0.5 * c)(x, y), atol=1e-12)
    assert np.sqrt(np.mean(W**2)) == pytest.approx(0.5, rel=1e-9)   # the rms on the cells: exact
    protocol = json.loads(js.read_text())
    assert protocol["potential_grid"] == "cells" and protocol["gain"] == 2.0 and protocol["seed"] == 9
    assert "--potential-grid cells" in protocol["command"]
    assert load_potential(npy)[0].shape == (40, 10)
    bare = _verified(L, c)
    bare.verification = None
    with pytest.raises(GrainflowInputError, match="no fresh-seed verification"):
        ship_winner(bare, tmp_path)

"""reproduce.plotting.plot_optimal_md (issue 37): the fresh-seed verification drawn from an
optimal_md folder; a folder without one is refused by name."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from grainflow.errors import GrainflowInputError
from grainflow.reproduce.plotting import _coarse_grained, plot_optimal_md


def _fields(folder, U):
    x, y = np.arange(32) + 0.5, np.arange(16) + 0.5
    shape = (32, 16)
    n = np.full(shape, 0.03)
    ds = xr.Dataset({"W": (("x", "y"), np.cos(2 * np.pi * x / 32)[:, None] * np.ones(shape)),
                     "md_n": (("x", "y"), n), "md_jx": (("x", "y"), U * n), "md_jy": (("x", "y"), 0 * n),
                     "hydro_ux": (("x", "y"), np.full(shape, U)), "hydro_uy": (("x", "y"), np.zeros(shape))},
                    coords={"x": x, "y": y})
    folder.mkdir(parents=True)
    ds.to_netcdf(folder / "fields.nc")
    (folder / "comparison.json").write_text(json.dumps({"md": {"u_kin": U, "u_kin_err": 0.1 * U}}))


def test_the_verification_is_drawn(tmp_path):
    _fields(tmp_path / "verify_box_winner", 0.02)
    _fields(tmp_path / "verify_box_two_mode", 0.001)
    out = plot_optimal_md(tmp_path, tmp_path / "v.png")
    assert out.stat().st_size > 10_000
    assert _coarse_grained(np.arange(16.0).reshape(4, 4), 2).tolist() == [[2.5, 4.5], [10.5, 12.5]]
    with pytest.raises(GrainflowInputError, match="no fresh-seed verification"):
        plot_optimal_md(tmp_path / "none", tmp_path / "w.png")

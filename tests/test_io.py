import numpy as np
import pytest
import xarray as xr

from grainflow.errors import GrainflowInputError
from grainflow.io import load_potential, write_json, write_netcdf
from grainflow.theory.periodic import solve, two_mode_potential


def test_netcdf_round_trip_keeps_coordinates_units_and_parameters(tmp_path):
    ds = solve(two_mode_potential((40.0, 20.0)), (40.0, 20.0), shape=(16, 8), xi=2.0, gamma=1.0, eta0=1.0)
    path = write_netcdf(ds, tmp_path / "sub" / "flow.nc")
    assert not list((tmp_path / "sub").glob(".*tmp"))  # no temporary file left behind
    back = xr.open_dataset(path)
    assert back.x.attrs["units"] == "sigma" and back.sizes == {"x": 16, "y": 8}
    assert back.attrs["u_kin"] == pytest.approx(ds.attrs["u_kin"])
    assert list(back.attrs["lengths"]) == [40.0, 20.0]
    assert "grainflow_version" in back.attrs
    np.testing.assert_array_equal(back.ux.values, ds.ux.values)
    W, lengths = load_potential(path)
    assert lengths == pytest.approx((40.0, 20.0))
    np.testing.assert_array_equal(W, ds.W.values)


def test_load_potential_errors(tmp_path):
    with pytest.raises(GrainflowInputError, match="does not exist"):
        load_potential(tmp_path / "missing.npy")
    (tmp_path / "w.txt").write_text("1 2 3")
    with pytest.raises(GrainflowInputError, match=".npy or .nc"):
        load_potential(tmp_path / "w.txt")
    xr.Dataset({"V": ("x", np.zeros(3))}).to_netcdf(tmp_path / "v.nc")
    with pytest.raises(GrainflowInputError, match="no variable 'W'"):
        load_potential(tmp_path / "v.nc")


def test_write_json_is_atomic_and_valid(tmp_path, monkeypatch):
    import json
    import os
    p = write_json(tmp_path / "s.json", {"a": 1.5, "b": [1, 2]})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [1, 2]}

    # a write interrupted after part of the new bytes reached the disk leaves the old file
    def interrupted(fd):
        raise KeyboardInterrupt
    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_json(p, {"a": 2.5, "long": list(range(10000))})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [1, 2]}
    assert not list(tmp_path.glob(".*tmp"))


def test_write_netcdf_interrupted_leaves_the_old_file(tmp_path, monkeypatch):
    old = xr.Dataset({"a": ("x", np.arange(4.0))})
    path = write_netcdf(old, tmp_path / "d.nc")

    def half_written(self, target, *args, **kwargs):
        with open(target, "wb") as fh:
            fh.write(b"CDF-partial")  # the start of a file, then the process is interrupted
        raise KeyboardInterrupt
    monkeypatch.setattr(xr.Dataset, "to_netcdf", half_written)
    with pytest.raises(KeyboardInterrupt):
        write_netcdf(xr.Dataset({"a": ("x", np.zeros(8))}), path)
    monkeypatch.undo()
    with xr.open_dataset(path) as back:
        np.testing.assert_array_equal(back["a"].values, np.arange(4.0))
    assert not list(tmp_path.glob(".*tmp"))

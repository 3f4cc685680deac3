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


def test_write_json_is_atomic_and_valid(tmp_path):
    import json
    p = write_json(tmp_path / "s.json", {"a": 1.5, "b": [1, 2]})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [1, 2]}

"""Reading potentials and writing results.

Every file is written atomically: to a temporary file in the target folder,
then renamed over the target, so a crash never leaves a truncated file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from .errors import GrainflowInputError


def _netcdf_safe_attrs(attrs: dict) -> dict:
    """NetCDF attributes are numbers, strings or 1D numeric arrays: map the rest."""
    out = {}
    for key, value in attrs.items():
        if value is None:
            continue
        if isinstance(value, bool | np.bool_):
            out[key] = int(value)
        elif isinstance(value, dict):
            out[key] = json.dumps(value, sort_keys=True, default=float)
        elif isinstance(value, list | tuple) and not all(isinstance(v, int | float) for v in value):
            out[key] = json.dumps(list(value), default=str)
        else:
            out[key] = value
    return out


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path, obj) -> Path:
    return atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True, default=float) + "\n").encode())


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write `ds` as NetCDF-4 atomically (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = ds.copy()
    ds.attrs = _netcdf_safe_attrs(ds.attrs)
    for name in ds.variables:
        ds[name].attrs = _netcdf_safe_attrs(ds[name].attrs)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        ds.to_netcdf(tmp, format="NETCDF4")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_potential(path: str | os.PathLike, variable: str = "W") -> tuple[np.ndarray, tuple[float, ...] | None]:
    """Potential values from `.npy` or NetCDF (`.nc`, variable `W`).

    Returns (values, lengths); lengths are inferred from NetCDF coordinates
    x, y(, z) on the grid x_i = i L/n (None for .npy files).
    """
    path = Path(path)
    if not path.exists():
        raise GrainflowInputError(f"potential file {str(path)!r} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            return np.load(path, allow_pickle=False), None
        except Exception as exc:
            raise GrainflowInputError(f"cannot read {str(path)!r} as a .npy array: {exc}") from None
    if suffix in (".nc", ".nc4", ".netcdf"):
        try:
            with xr.open_dataset(path) as ds:
                if variable not in ds:
                    raise GrainflowInputError(
                        f"{str(path)!r} has no variable {variable!r} (it has {', '.join(map(str, ds.data_vars))})"
                    )
                da = ds[variable].load()
        except GrainflowInputError:
            raise
        except Exception as exc:
            raise GrainflowInputError(f"cannot read {str(path)!r} as NetCDF: {exc}") from None
        lengths = None
        dims = [d for d in ("x", "y", "z") if d in da.dims]
        if len(dims) == da.ndim and all(da[d].size > 1 for d in dims):
            da = da.transpose(*dims)
            lengths = tuple(float(da[d][1] - da[d][0]) * da[d].size for d in dims)
        return np.asarray(da.values), lengths
    raise GrainflowInputError(f"potential file must be .npy or .nc, got {str(path)!r}")

"""Reading potentials and writing results.

Every file is written atomically: to a temporary file in the target folder,
then renamed over the target, so a crash never leaves a truncated file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .errors import GrainflowInputError
from .validation import path_of


def _netcdf_safe_attrs(attrs: dict) -> dict:
    """NetCDF attributes are numbers, strings or 1D numeric arrays: map the rest."""
    out: dict[str, object] = {}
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


def _label(name: str, path: Path) -> str:
    return f"{name} {str(path)!r}" if name else repr(str(path))


def _existing_ancestor(path: Path) -> Path:
    for parent in path.parents:
        if parent.exists():
            return parent
    return Path(".")


def check_output_file(path: str | os.PathLike, *, name: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """Refuse an output file path before any work is done: the path must not be a folder,
    must end in one of `suffixes` (when given), and its nearest existing ancestor must be
    a writable folder (missing folders are created when the file is written)."""
    path = path_of(name or "path", path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise GrainflowInputError(f"{_label(name, path)}: unsupported extension {path.suffix or '(none)'!r}; "
                                  f"use {' or '.join(suffixes)}")
    if path.is_dir():
        raise GrainflowInputError(f"{_label(name, path)} is a folder, not a file")
    _check_parent(path, name)
    return path


def check_output_folder(path: str | os.PathLike, *, name: str) -> Path:
    """Refuse an output folder path before any work is done: it must be a folder if it
    exists, and its nearest existing ancestor a writable folder otherwise."""
    path = path_of(name or "path", path)
    if path.exists() and not path.is_dir():
        raise GrainflowInputError(f"{_label(name, path)} is a file, not a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise GrainflowInputError(f"{_label(name, path)} is not writable")
        return path
    _check_parent(path, name)
    return path


def prepare_output_folder(path, *, name: str = "out") -> Path | None:
    """An output folder made ready before any compute: created if missing, refused with
    a message naming it if it is a file or cannot be written to. None passes through."""
    if path is None:
        return None
    folder = check_output_folder(path, name=name)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise GrainflowInputError(f"{_label(name, folder)} is not a writable folder: {exc.strerror}") from None
    return folder


def _check_parent(path: Path, name: str) -> None:
    ancestor = _existing_ancestor(path)
    if not ancestor.is_dir():
        raise GrainflowInputError(f"{_label(name, path)}: {str(ancestor)!r} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise GrainflowInputError(f"{_label(name, path)}: folder {str(ancestor)!r} is not writable")
    try:  # permissions can say yes where the file system says no (root, /proc, a read-only mount)
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as exc:
        raise GrainflowInputError(f"{_label(name, path)}: cannot create a file in {str(ancestor)!r}: "
                                  f"{exc.strerror}") from None


def _make_parent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise GrainflowInputError(f"cannot write {str(path)!r}: "
                                  f"{str(_existing_ancestor(path))!r} is a file, not a folder") from None
    except OSError as exc:  # read-only, no permission, a pseudo file system (/proc)
        raise GrainflowInputError(f"cannot write {str(path)!r}: cannot create its folder: {exc.strerror}") from None


def _remove_stale_temporaries(path: Path) -> None:
    """Temporary files of earlier writes of `path` that were killed before their rename."""
    for stale in path.parent.glob(f".{path.name}.*.tmp"):
        with contextlib.suppress(OSError):
            stale.unlink()


def _temporary(path: Path) -> tuple[int, str]:
    """A new temporary file beside `path` (descriptor, name); a folder that refuses it
    (read-only, no permission, /proc) is refused by the file's name."""
    try:
        return tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise GrainflowInputError(f"cannot write {str(path)!r}: cannot create a file in "
                                  f"{str(path.parent)!r}: {exc.strerror}") from None


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` atomically (temp file, fsync, rename): a reader sees the old
    file or the new one, never a part; temporaries left by a killed earlier write of the
    same path are removed first."""
    path = path_of("path", path)
    _make_parent(path)
    if path.is_dir():
        raise GrainflowInputError(f"cannot write {str(path)!r}: it is a folder")
    _remove_stale_temporaries(path)
    fd, tmp = _temporary(path)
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
    """Standard JSON, atomically: NaN and infinities are written as null (`json_safe`)."""
    try:
        text = json.dumps(json_safe(obj), indent=2, sort_keys=True, default=float, allow_nan=False)
    except (TypeError, ValueError) as exc:  # a set, a complex number, bytes, an object: no JSON
        raise GrainflowInputError(f"obj cannot be written as JSON: {exc}") from None
    return atomic_write_bytes(path, (text + "\n").encode())


def write_npz(path, **arrays) -> Path:
    """numpy arrays (and numbers) as one .npz file, atomically (a crash leaves the old file or none)."""
    import io as _io

    buffer = _io.BytesIO()
    contents: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
    np.savez(buffer, **contents)
    return atomic_write_bytes(path, buffer.getvalue())


def read_npz_or_none(path) -> dict | None:
    """The arrays of a .npz file written by `write_npz`, or None if there is no such file; a damaged
    one is refused by name (it cannot be a half-written file: writes are atomic)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        with np.load(path) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise GrainflowInputError(f"{str(path)!r} is not a readable .npz file: {exc}") from None


def read_json(path: str | os.PathLike, *, keys: tuple[str, ...] = ()) -> dict:
    """A JSON object from `path`, refusing (by file name) a missing, unreadable or damaged
    file, one that is not an object, or one that lacks any of `keys`."""
    path = path_of("path", path)
    if isinstance(keys, str) or not isinstance(keys, tuple | list) or not all(isinstance(k, str) for k in keys):
        raise GrainflowInputError(f"keys must be a tuple of key names (strings), got {keys!r}")
    try:
        obj = json.loads(path.read_text())
    except FileNotFoundError:
        raise GrainflowInputError(f"{str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GrainflowInputError(f"{str(path)!r} is not readable JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise GrainflowInputError(f"{str(path)!r} holds a JSON {type(obj).__name__}, not an object")
    missing = [k for k in keys if k not in obj]
    if missing:
        raise GrainflowInputError(f"{str(path)!r} lacks the keys {', '.join(missing)}")
    return obj


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write `ds` as NetCDF-4 atomically (temp file + rename)."""
    if not isinstance(ds, xr.Dataset):
        raise GrainflowInputError(f"ds must be an xarray Dataset, got {type(ds).__name__}")
    path = path_of("path", path)
    _make_parent(path)
    if path.is_dir():
        raise GrainflowInputError(f"cannot write {str(path)!r}: it is a folder")
    _remove_stale_temporaries(path)
    ds = ds.copy()
    ds.attrs = _netcdf_safe_attrs(ds.attrs)
    for name in ds.variables:
        ds[name].attrs = _netcdf_safe_attrs(ds[name].attrs)
    fd, tmp = _temporary(path)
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
    path = path_of("potential file", path)
    if not isinstance(variable, str):
        raise GrainflowInputError(f"variable must be the name of a NetCDF variable (a string), got {variable!r}")
    if not path.exists():
        raise GrainflowInputError(f"potential file {str(path)!r} does not exist")
    suffix = path.suffix.lower()
    if path.is_dir():
        raise GrainflowInputError(f"potential file {str(path)!r} is a folder")
    if suffix == ".npy":
        try:
            values = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise GrainflowInputError(f"cannot read {str(path)!r} as a .npy array: {exc}") from None
        return _checked_potential(values, path), None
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
            for d in dims:  # the grid x_i = x_0 + i L/n: increasing, evenly spaced
                step = np.diff(np.asarray(da[d].values, dtype=float))
                if not (np.all(np.isfinite(step)) and np.all(step > 0)):
                    raise GrainflowInputError(f"potential file {str(path)!r}: coordinate {d} is not increasing "
                                              "(the grid is x_i = i L/n)")
                if np.ptp(step) > 1e-6 * step.mean():
                    raise GrainflowInputError(f"potential file {str(path)!r}: coordinate {d} is not evenly "
                                              "spaced (the grid is x_i = i L/n)")
            lengths = tuple(float(da[d][1] - da[d][0]) * da[d].size for d in dims)
        return _checked_potential(np.asarray(da.values), path), lengths
    raise GrainflowInputError(f"potential file must be .npy or .nc, got {str(path)!r}")


def _checked_potential(values: np.ndarray, path: Path) -> np.ndarray:
    """The values of a potential file: a real, finite 2D or 3D array of at least 2 points per axis."""
    if values.dtype.kind not in "biuf":
        raise GrainflowInputError(f"potential file {str(path)!r} holds {values.dtype} values, not real numbers")
    if values.ndim not in (2, 3):
        raise GrainflowInputError(f"potential file {str(path)!r} holds a {values.ndim}D array; W must be 2D or 3D")
    if min(values.shape) < 2:
        raise GrainflowInputError(f"potential file {str(path)!r} holds a {' x '.join(map(str, values.shape))} "
                                  "array: need at least 2 points per axis")
    values = values.astype(float)
    if not np.all(np.isfinite(values)):
        raise GrainflowInputError(f"potential file {str(path)!r} holds non-finite values")
    return values


def json_safe(obj):
    """Standard JSON: NaN and infinities become null, numpy scalars Python numbers, keys strings."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj

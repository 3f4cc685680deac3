"""What every command shares: option callbacks that refuse bad values at parse time,
the printing of results (a table, or one JSON object with --json), error and warning
routing, the Dask executor, and the potential options."""

from __future__ import annotations

import contextlib
import json
import math
import sys
import warnings
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from ..errors import GrainflowError, GrainflowInputError, GrainflowWarning

console = Console(stderr=True)

def checked(check):
    """A typer callback running a library check at parse time (before any work), so that
    a bad value is refused with exit status 2 and a message naming the option."""
    def callback(value):
        if value is None:
            return value
        try:
            return check(value)
        except GrainflowInputError as exc:
            raise typer.BadParameter(str(exc)) from None
    return callback


def number(*, minimum: float | None = None, strict: bool = False):
    """Callback: a finite number, at least (or above, `strict`) `minimum` when given."""
    def check(value):
        if isinstance(value, float) and not math.isfinite(value):
            raise GrainflowInputError(f"must be a finite number, got {value}")
        if minimum is not None and (value < minimum or (strict and value == minimum)):
            raise GrainflowInputError(f"must be {'>' if strict else '>='} {minimum:g}, got {value:g}")
        return value
    return checked(check)


def file_option(suffixes: tuple[str, ...] | None = None):
    """Callback: an output file path that can be written (click names the option)."""
    from ..io import check_output_file
    return checked(lambda p: check_output_file(p, name="", suffixes=suffixes))


def folder_option():
    """Callback: an output folder that exists or can be made (click names the option)."""
    from ..io import check_output_folder
    return checked(lambda p: check_output_folder(p, name=""))


def input_file(path: Path) -> Path:
    if not path.exists():
        raise GrainflowInputError(f"{str(path)!r} does not exist")
    if not path.is_file():
        raise GrainflowInputError(f"{str(path)!r} is a folder, not a file")
    return path


FINITE = number()
NONNEGATIVE = number(minimum=0.0)
POSITIVE = number(minimum=0.0, strict=True)
AT_LEAST_ONE = number(minimum=1)


def _non_finite_keys(obj, prefix: str = "") -> list[str]:
    if isinstance(obj, dict):
        return [k for key, v in obj.items() for k in _non_finite_keys(v, f"{prefix}{key}.")]
    if isinstance(obj, list | tuple):
        return [k for v in obj for k in _non_finite_keys(v, prefix)][:1]
    if isinstance(obj, float) and not math.isfinite(obj):
        return [prefix.rstrip(".")]
    return []


def fail(message: str) -> None:
    console.print(f"[bold red]error:[/] {message}", soft_wrap=True)
    raise typer.Exit(code=2)


def emit(result: dict, as_json: bool, title: str) -> None:
    # a number that is not finite is never reported as a result with exit status 0
    bad = _non_finite_keys(result)
    if bad:
        fail(f"the result is not finite ({', '.join(bad)}): the computation is outside its range of validity")
    if as_json:
        sys.stdout.write(json.dumps(result, default=float, allow_nan=False) + "\n")
        return
    table = Table(title=title, show_header=False)
    for key, value in result.items():
        if isinstance(value, float):
            value = f"{value:.6g}"
        elif isinstance(value, list) and len(value) > 8:
            value = f"[{len(value)} values]"
        table.add_row(key, str(value))
    Console().print(table)


def guarded(func):
    """Turn input errors into a one-line message and route warnings to stderr."""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", GrainflowWarning)
            out = func()
        for w in caught:
            console.print(f"[yellow]warning:[/] {w.message}", soft_wrap=True)
        return out
    except GrainflowError as exc:
        fail(str(exc))
    except OSError as exc:  # a file the user named could not be read or written
        where = f"{exc.filename!r}: " if exc.filename else ""
        fail(f"{where}{exc.strerror or exc}")


@contextlib.contextmanager
def dask_executor(scheduler: str | None):
    """The executor of a Dask scheduler (closed afterwards), or None: the local process pool."""
    if scheduler is None:
        yield None
        return
    from ..md.ensemble import connect
    client = connect(scheduler)
    try:
        yield client.get_executor()
    finally:
        client.close()


def potential_values(potential, potential_file, lengths, shape, w0):
    """(W array, lengths, is_two_mode) from the CLI potential options."""
    from ..grids import sample_potential
    from ..io import load_potential
    from ..theory.periodic import two_mode_potential

    if potential_file is not None:
        values, file_lengths = load_potential(potential_file)
        if lengths is not None and file_lengths is not None and not np.allclose(lengths, file_lengths, rtol=1e-9):
            raise GrainflowInputError(
                f"--lx/--ly/--lz {' x '.join(f'{v:g}' for v in lengths)} contradict the coordinates of "
                f"{str(potential_file)!r} ({' x '.join(f'{v:g}' for v in file_lengths)}): omit them for a NetCDF file")
        if lengths is None:
            if file_lengths is None:
                raise GrainflowInputError("give --lx and --ly (and --lz) for a .npy potential file")
            lengths = file_lengths
        return w0 * np.asarray(values, dtype=float), tuple(lengths), False
    if lengths is None or len(lengths) != 2:
        raise GrainflowInputError("the two-mode potential needs --lx and --ly (2D)")
    return sample_potential(two_mode_potential(lengths, w0), lengths, shape), tuple(lengths), True


def box_lengths(lx, ly, lz):
    if lx is None and ly is None:
        return None
    if lx is None or ly is None:
        raise GrainflowInputError("give both --lx and --ly")
    return (lx, ly) if lz is None else (lx, ly, lz)


LX = Annotated[Optional[float], typer.Option("--lx", help="box length Lx (sigma)", callback=POSITIVE)]
LY = Annotated[Optional[float], typer.Option("--ly", help="box length Ly (sigma)", callback=POSITIVE)]
LZ = Annotated[Optional[float], typer.Option("--lz", help="box length Lz (3D potential files)", callback=POSITIVE)]
JSON = Annotated[bool, typer.Option("--json", help="print one JSON object on stdout")]
OUT = Annotated[Optional[Path], typer.Option("--out", help="write the result as NetCDF (.nc)",
                                             callback=file_option((".nc",)))]
PLOT = Annotated[Optional[Path], typer.Option("--plot", help="write a figure (.png, .pdf or .svg)",
                                              callback=file_option((".png", ".pdf", ".svg")))]
NX = Annotated[int, typer.Option(help="grid points along x", min=2)]
NY = Annotated[int, typer.Option(help="grid points along y", min=2)]
GAMMA = Annotated[float, typer.Option(help="factor gamma, Eq. (gamma)", callback=FINITE)]
ETA0 = Annotated[float, typer.Option(help="shear viscosity eta0", callback=POSITIVE)]
W0 = Annotated[float, typer.Option(help="potential amplitude W0 (scales a potential file too)", callback=FINITE)]
POTENTIAL_FILE = Annotated[Optional[Path], typer.Option(help="potential W from ..npy or .nc (variable W)")]



def parse_range(text: str, name: str = "--alpha-scan", *, log: bool = False) -> np.ndarray:
    """START:STOP:COUNT -> COUNT values from START to STOP (both finite; COUNT an integer
    >= 2; log-spaced, and then 0 < START, STOP, with `log`)."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise GrainflowInputError(f"{name} must be START:STOP:COUNT with numbers START, STOP and an integer "
                                  f"COUNT, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise GrainflowInputError(f"{name}: START and STOP must be finite, got {text!r}")
    if n < 2:
        raise GrainflowInputError(f"{name}: COUNT must be at least 2, got {n}")
    if log:
        if not (lo > 0 and hi > 0):
            raise GrainflowInputError(f"{name}: a log-spaced range needs START, STOP > 0, got {text!r}")
        return np.geomspace(lo, hi, n)
    return np.linspace(lo, hi, n)



RADIUS = Annotated[float, typer.Option(help="intruder radius R")]
ETA = Annotated[float, typer.Option(help="shear viscosity eta of the bath")]


def load_user_function(spec: str):
    """`path/to/file.py:func` -> the function. The file is executed as ordinary Python code."""
    import importlib.util

    path, _, name = spec.rpartition(":")
    if not path or not name:
        raise GrainflowInputError(f"--potential-file must be FILE.py:FUNCTION, got {spec!r}")
    if not Path(path).is_file():
        raise GrainflowInputError(f"potential file {path!r} does not exist")
    module_spec = importlib.util.spec_from_file_location("grainflow_user_potential", path)
    if module_spec is None or module_spec.loader is None:
        raise GrainflowInputError(f"{path!r} cannot be loaded as a Python file")
    module = importlib.util.module_from_spec(module_spec)
    try:
        module_spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # a user's sys.exit() is a failed load, not a result
        raise GrainflowInputError(f"executing {path!r} failed: {exc!r}") from None
    func = getattr(module, name, None)
    if not callable(func):
        raise GrainflowInputError(f"{path!r} defines no function {name!r}")
    return _guarded_user_function(func, f"{path}:{name}")


def _guarded_user_function(func, label: str):
    """The user's function, with a sys.exit() inside it turned into an error that names it
    (else the command would exit 0 with no output)."""
    import functools

    @functools.wraps(func)
    def call(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except SystemExit as exc:
            raise GrainflowInputError(f"the potential {label} called sys.exit({exc.code!r})") from None
    return call




def write_dataset(result: dict, ds, out: Path | None) -> None:
    """--out: write `ds` as NetCDF (atomically) and name the file in the result."""
    if out is not None:
        from ..io import write_netcdf
        write_netcdf(ds, out)
        result["out"] = str(out)


def draw(result: dict, plot: Path | None, drawer) -> None:
    """--plot: `drawer(path)` writes the figure; name the file in the result."""
    if plot is not None:
        drawer(plot)
        result["plot"] = str(plot)


def kinetic_state(alpha, delta, density, dim: int = 2):
    """--alpha --delta --density: the Delta model's reference state (all three or none)."""
    given = [v is not None for v in (alpha, delta, density)]
    if not any(given):
        return None
    if not all(given):
        raise GrainflowInputError("give all of --alpha, --delta and --density (or none)")
    from ..theory.kinetics import DeltaModel
    return DeltaModel(alpha, delta, density, dim=dim).reference_state()

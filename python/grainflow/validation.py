"""Argument checks shared by every module (they raise `GrainflowInputError`)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from .errors import GrainflowInputError


def real(name: str, value) -> float:
    """`value` as a float: a real number (int, float, numpy scalar), never a bool, a string,
    None, a complex number or an array (each refused by `name`)."""
    if value is None or isinstance(value, bool | np.bool_ | str | bytes):
        raise GrainflowInputError(f"{name} must be a number, got {value!r}")
    if isinstance(value, complex | np.complexfloating):
        raise GrainflowInputError(f"{name} must be a real number, got {value!r}")
    if np.ndim(value) != 0:
        raise GrainflowInputError(f"{name} must be a single number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise GrainflowInputError(f"{name} must be a number, got {value!r}") from None


def finite(name: str, value) -> float:
    """`value` as a finite float (any sign)."""
    v = real(name, value)
    if not math.isfinite(v):
        raise GrainflowInputError(f"{name} must be finite, got {value!r}")
    return v


def positive(name: str, value) -> float:
    """`value` as a float, which must be finite and > 0."""
    v = real(name, value)
    if not math.isfinite(v) or v <= 0.0:
        raise GrainflowInputError(f"{name} must be finite and positive, got {value!r}")
    return v


def nonnegative(name: str, value) -> float:
    """`value` as a float, finite and >= 0."""
    v = real(name, value)
    if not math.isfinite(v) or v < 0.0:
        raise GrainflowInputError(f"{name} must be >= 0 and finite, got {value!r}")
    return v


def in_range(name: str, value, low: float, high: float, *, low_open: bool = False, high_open: bool = False,
             why: str = "") -> float:
    """`value` as a finite float in [low, high] (an end excluded when `*_open`)."""
    v = finite(name, value)
    if (v < low or (low_open and v == low)) or (v > high or (high_open and v == high)):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise GrainflowInputError(f"{name} must lie in {interval}{why}, got {value!r}")
    return v


def integer(name: str, value, *, minimum: int | None = None, maximum: int | None = None, why: str = "") -> int:
    """`value` as an int: an integer (Python or numpy), never a bool, a float or a string."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise GrainflowInputError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise GrainflowInputError(f"{name} must be >= {minimum}{why}, got {v}")
    if maximum is not None and v > maximum:
        raise GrainflowInputError(f"{name} must be <= {maximum}{why}, got {v}")
    return v


#: seeds are 64-bit unsigned integers (the engine's and numpy's SeedSequence entropy)
SEED_LIMIT = 2**64


def seed_value(name: str, value) -> int:
    """A seed: an integer in [0, 2^64)."""
    return integer(name, value, minimum=0, maximum=SEED_LIMIT - 1, why=" (a 64-bit unsigned seed)")


def boolean(name: str, value) -> bool:
    """`value` as a bool: True or False only (a string such as "no" or a number is refused)."""
    if not isinstance(value, bool | np.bool_):
        raise GrainflowInputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def choice(name: str, value, options) -> str:
    """`value`, which must be one of `options` (strings)."""
    options = tuple(options)
    if not isinstance(value, str) or value not in options:
        raise GrainflowInputError(f"{name} must be one of {', '.join(repr(o) for o in options)}, got {value!r}")
    return value


def shape_of(name: str, shape, *, ndim=(2, 3), minimum: int = 2) -> tuple[int, ...]:
    """A grid shape: a sequence of 2 or 3 integers >= `minimum` (16.9 is refused, not truncated)."""
    if isinstance(shape, str | bytes) or not isinstance(shape, Sequence | np.ndarray):
        raise GrainflowInputError(f"{name} must be a sequence of integers (nx, ny[, nz]), got {shape!r}")
    values = tuple(integer(f"{name}[{i}]", n, minimum=minimum) for i, n in enumerate(shape))
    if len(values) not in ndim:
        raise GrainflowInputError(f"{name} must have {' or '.join(map(str, ndim))} entries, got {shape!r}")
    return values


def increasing(name: str, values, *, positive_values: bool = True) -> np.ndarray:
    """A non-empty, strictly increasing sequence of finite (positive) numbers."""
    arr = numbers(name, values, positive if positive_values else finite)
    if np.any(np.diff(arr) <= 0):
        raise GrainflowInputError(f"{name} must be strictly increasing, got {values!r}")
    return arr


def numbers(name: str, values, check=None, *, scalar: bool = False, minimum_size: int = 1) -> np.ndarray:
    """`values` as a 1-D float array: a sequence or array of real numbers (a single number
    too when `scalar`), each passing `check` (a scalar check of this module: `finite` by
    default, `positive`, `nonnegative`, ...; refused by `name[i]`). A string, a mapping, a
    nested or ragged sequence, a complex, boolean or None entry and fewer than
    `minimum_size` entries (an empty scan) are refused."""
    check = finite if check is None else check
    if values is None or isinstance(values, str | bytes | Mapping):
        raise GrainflowInputError(f"{name} must be a sequence of numbers, got {values!r}")
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError):  # ragged
        raise GrainflowInputError(f"{name} must be a flat sequence of numbers, got {values!r}") from None
    if arr.ndim == 0:
        if not scalar:
            raise GrainflowInputError(f"{name} must be a sequence of numbers, got {values!r}")
        arr = arr.reshape(1)
        values = [values]
    if arr.ndim != 1:
        raise GrainflowInputError(f"{name} must be a one-dimensional sequence of numbers, got shape {arr.shape}")
    if arr.size < minimum_size:
        raise GrainflowInputError(f"{name} is empty" if arr.size == 0 else
                                  f"{name} needs at least {minimum_size} values, got {arr.size}")
    accepted: dict[Callable, Callable[[np.ndarray], np.ndarray]] = {
        finite: np.isfinite, positive: lambda a: np.isfinite(a) & (a > 0),
        nonnegative: lambda a: np.isfinite(a) & (a >= 0)}
    fast = accepted.get(check)
    if fast is not None and isinstance(values, np.ndarray) and arr.dtype.kind in "iuf":
        out = arr.astype(float)  # a numeric array: all at once, naming the first bad entry
        bad = np.flatnonzero(~fast(out))
        if bad.size:
            check(f"{name}[{int(bad[0])}]", arr[bad[0]])
        return out
    # a list or tuple entry by entry (np.asarray would make True a 1.0 and 1 + 0j a float)
    items = arr if isinstance(values, np.ndarray) else list(values)
    return np.array([check(f"{name}[{i}]", v) for i, v in enumerate(items)], dtype=float)


def callback(name: str, value):
    """`value`, which must be None or callable (a progress or result hook)."""
    if value is not None and not callable(value):
        raise GrainflowInputError(f"{name} must be a callable or None, got {value!r}")
    return value


def path_of(name: str, value) -> Path:
    """`value` as a Path: a non-empty string or an os.PathLike (a number, a list, None are refused)."""
    if isinstance(value, bytes):
        value = os.fsdecode(value)
    if not isinstance(value, str | os.PathLike):
        raise GrainflowInputError(f"{name} must be a file path (a string or a Path), got {value!r}")
    if os.fspath(value) == "":  # Path("") is the current folder
        raise GrainflowInputError(f"{name} must be a file path, got an empty string")
    return Path(value)


def memory_budget() -> int:
    """Bytes a single array-heavy computation may ask for: GRAINFLOW_MEMORY_LIMIT (bytes)
    if set, otherwise half of the machine's physical memory."""
    import os
    env = os.environ.get("GRAINFLOW_MEMORY_LIMIT")
    if env:
        return int(float(env))
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 8 * 2**30


def check_memory(name: str, n_bytes: float, what: str) -> None:
    """Refuse before allocating when `what` needs more than `memory_budget()`."""
    budget = memory_budget()
    if n_bytes > budget:
        raise GrainflowInputError(f"{name}: {what} needs ~{n_bytes / 2**30:.3g} GiB, more than the "
                                  f"{budget / 2**30:.3g} GiB allowed (half the memory, or GRAINFLOW_MEMORY_LIMIT)")


def lengths_for(name: str, lengths, dim: int | None = None) -> tuple[float, ...]:
    """Box side lengths: a sequence of 2 or 3 positive numbers (of length `dim` if given)."""
    if isinstance(lengths, (str, bytes)) or not isinstance(lengths, Sequence | np.ndarray):
        raise GrainflowInputError(
            f"{name} must be a sequence (Lx, Ly[, Lz]) of box lengths, got {lengths!r}"
        )
    values = tuple(positive(f"{name}[{i}]", v) for i, v in enumerate(lengths))
    if len(values) not in (2, 3):
        raise GrainflowInputError(f"{name} must have 2 or 3 entries, got {len(values)}")
    if dim is not None and len(values) != dim:
        raise GrainflowInputError(
            f"{name} has {len(values)} entries but the potential is {dim}-dimensional"
        )
    return values


def field_array(name: str, values, *, ndim: Sequence[int] = (2, 3), min_points: int = 2) -> np.ndarray:
    """A finite real float array of one of the allowed dimensionalities."""
    try:
        arr = np.asarray(values)
    except Exception as exc:  # pragma: no cover - numpy raises many types here
        raise GrainflowInputError(f"{name} cannot be converted to an array: {exc}") from None
    if np.iscomplexobj(arr):
        if np.any(arr.imag != 0):
            raise GrainflowInputError(f"{name} must be real-valued")
        arr = arr.real
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise GrainflowInputError(f"{name} must be a numeric array, got dtype {arr.dtype}")
    if arr.ndim not in ndim:
        allowed = " or ".join(str(d) for d in ndim)
        raise GrainflowInputError(
            f"{name} must be a {allowed}-dimensional array (axis 0 = x), got shape {arr.shape}"
        )
    if min(arr.shape) < min_points:
        raise GrainflowInputError(
            f"{name} needs at least {min_points} grid points along every axis, got shape {arr.shape}"
        )
    arr = arr.astype(float, copy=False)
    bad = ~np.isfinite(arr)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise GrainflowInputError(
            f"{name} has {int(bad.sum())} non-finite value(s), the first at index {first}"
        )
    return arr


def ensemble_run(realisations, duration, equilibrate, seed) -> float:
    """The common arguments of an MD comparison: realisations an integer >= 3 (errors come
    from their spread and a jackknife), duration > 0 (returned as a float), equilibrate
    None (measured) or >= 0, seed a non-negative integer."""
    integer("realisations", realisations, minimum=3, why=" (errors come from their spread and a jackknife)")
    duration = positive("duration", duration)
    if equilibrate is not None:
        nonnegative("equilibrate (or None: measured)", equilibrate)
    seed_value("seed", seed)
    return duration

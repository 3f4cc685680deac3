"""A number printed to its error: the one rule of the report (index.html) and summary.md.

    format_with_error(3.581, 0.3817)      -> "3.58 +- 0.38"
    format_with_error(0.002491, 0.000268) -> "0.00249 +- 0.00027"
    format_with_error(2.491e-6, 2.68e-7)  -> "(2.49 +- 0.27)e-6"
    format_with_error(3.581, None)        -> "3.581"
"""

from __future__ import annotations

import math
from typing import Any

#: plain decimals while 10^SMALLEST <= max(|value|, error) < 10^LARGEST, else one shared exponent
SMALLEST, LARGEST = -3, 5
#: significant digits of a value printed without a usable error
SIGNIFICANT = 4


def _number(x: Any) -> float | None:
    """x as a float, None if it is no number (None, a string, a bool)."""
    if x is None or isinstance(x, bool):
        return None
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def format_value(value: Any) -> str:
    """A value without an error: SIGNIFICANT (4) significant digits ("3.581", "2.491e-06");
    "-" for None and NaN, "inf" / "-inf" for infinities."""
    v = _number(value)
    if v is None or math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{SIGNIFICANT}g}"


def _error_text(error: float | None) -> str:
    """An error beside no usable value, or one that sets no decimal place: two significant
    digits, "-" (none: None, NaN or negative), "0" (exact) or "inf"."""
    if error is None or math.isnan(error) or error < 0:
        return "-"
    if math.isinf(error):
        return "inf"
    return "0" if error == 0 else f"{error:.2g}"


def _fixed(x: float, decimals: int) -> str:
    text = f"{x:.{max(decimals, 0)}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text  # no "-0.00"


def rounded(value: Any, error: Any) -> tuple[str, str, int | None]:
    """The rule, in parts: (value digits, error digits, shared exponent or None).

    With a usable error (finite and > 0): the error is rounded to two significant digits
    (re-counted after rounding, so 0.0996 gives 0.10, not 0.100) and the value to the
    same decimal place. The pair is written in plain decimals while the larger of |value|
    and the error lies in [1e-3, 1e5), else as mantissas of one shared exponent, that of
    the larger of the two (2.491e-6 +- 2.68e-7: ("2.49", "0.27", -6)).

    Without one: the value with 4 significant digits (`format_value`) and the error as
    "-" (None, NaN or negative: no standard error), "0" (exact) or "inf"; exponent None.
    A value of None, NaN or inf is printed by `format_value` ("-", "inf") and its error
    alone with two significant digits.
    """
    v, e = _number(value), _number(error)
    if v is None or not math.isfinite(v) or e is None or not math.isfinite(e) or e <= 0:
        return format_value(value), _error_text(e), None
    place = math.floor(math.log10(e)) - 1  # the decimal place of the error's second digit
    e = round(e, -place)
    place = math.floor(math.log10(e)) - 1  # 0.0996 -> 0.10: two digits again
    e, v = round(e, -place), round(v, -place)
    top = math.floor(math.log10(max(abs(v), e)))
    if SMALLEST <= top < LARGEST:
        return _fixed(v, -place), _fixed(e, -place), None
    scale = 10.0 ** top
    return _fixed(v / scale, top - place), _fixed(e / scale, top - place), top


def format_with_error(value: Any, error: Any) -> str:
    """value +- error to the error (the rule of `rounded`): "3.58 +- 0.38",
    "0.00249 +- 0.00027", "(2.49 +- 0.27)e-6", "-12.3 +- 1.1", "0.01 +- 0.38".

    Without a usable error: "3.581" (None, NaN or a negative error: the value alone, 4
    significant digits), "3.581 +- 0" (an exact value), "3.581 +- inf". "-" for a value
    of None or NaN.
    """
    v, e, exponent = rounded(value, error)
    if v == "-":
        return "-"
    if exponent is not None:
        return f"({v} +- {e})e{exponent}"
    return v if e == "-" else f"{v} +- {e}"


def value_and_error(value: Any, error: Any) -> tuple[str, str]:
    """The same rule for a table with the value and its error in separate cells:
    ("3.58", "0.38"), ("2.49e-6", "0.27e-6") (the shared exponent on both), ("3.581", "-")."""
    v, e, exponent = rounded(value, error)
    if exponent is None:
        return v, e
    return f"{v}e{exponent}", f"{e}e{exponent}"


__all__ = ["format_value", "format_with_error", "rounded", "value_and_error"]

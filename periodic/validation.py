"""Argument checks shared by every layer of the studio (the one place they are written).

Each check returns the value converted to its canonical type, or raises
:class:`periodic.errors.InvalidArgumentError` naming the argument -- the library's own
argument name, never a command-line flag (only ``studio`` knows flags).  The pattern is
SciPy's ``_are_validate_args``: validate first, in one function, then compute.
"""

from __future__ import annotations

import numbers

import numpy as np

from periodic.errors import InvalidArgumentError

__all__ = ["real_number", "integer", "positive_integer", "positive_number", "nonnegative_number", "finite_array", "boolean", "instance"]


def integer(name: str, value, minimum: int | None = None) -> int:
    """``value`` as an ``int`` (booleans and non-integral numbers rejected), at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidArgumentError(name, f"must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise InvalidArgumentError(name, f"must be at least {minimum}, got {value}")
    return int(value)


def positive_integer(name: str, value) -> int:
    """``value`` as an ``int`` >= 1."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InvalidArgumentError(name, f"must be a positive integer, got {value!r}")
    return int(value)


def _real(name: str, value, what: str) -> float:
    if isinstance(value, bool):
        raise InvalidArgumentError(name, f"must be {what}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, f"must be {what}, got {value!r}") from None
    if not np.isfinite(v):
        raise InvalidArgumentError(name, f"must be {what}, got {value!r}")
    return v


def real_number(name: str, value) -> float:
    """``value`` as a finite ``float``."""
    return _real(name, value, "a finite number")


def positive_number(name: str, value) -> float:
    """``value`` as a finite ``float`` > 0."""
    v = _real(name, value, "a positive number")
    if v <= 0:
        raise InvalidArgumentError(name, f"must be a positive number, got {value!r}")
    return v


def nonnegative_number(name: str, value) -> float:
    """``value`` as a finite ``float`` >= 0."""
    v = _real(name, value, "a non-negative number")
    if v < 0:
        raise InvalidArgumentError(name, f"must be a non-negative number, got {value!r}")
    return v


def finite_array(name: str, value) -> np.ndarray:
    """``value`` as a real float array with no NaN or inf."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, "must be a real numeric array") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or inf")
    return arr


def boolean(name: str, value) -> bool:
    """``value`` as a ``bool``: a bool, or one of the strings true/false/yes/no/1/0."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in ("true", "yes", "1", "false", "no", "0"):
        return value.strip().lower() in ("true", "yes", "1")
    raise InvalidArgumentError(name, f"must be true or false, got {value!r}")


def instance(name: str, value, types, what: str):
    """``value`` unchanged if it is an instance of ``types``; otherwise an error naming ``what``."""
    if not isinstance(value, types):
        raise InvalidArgumentError(name, f"must be {what}, got {type(value).__name__}")
    return value

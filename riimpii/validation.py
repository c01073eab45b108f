"""Small checks shared by every constructor that validates user input.

Each raises :class:`~riimpii.errors.ProblemError` (or the class passed as ``error``)
with a one-line message ``"<field>: <reason>"``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from riimpii.errors import ProblemError


def finite_array(
    value: Any,
    field: str,
    shape: tuple[int | None, ...] | None = None,
    error: type[Exception] = ProblemError,
) -> np.ndarray:
    """Return ``value`` as a float64 array, checking it is numeric, finite and shaped.

    ``shape`` may hold ``None`` for a free dimension, e.g. ``(None, 3)``.
    """
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise error(f"{field}: expected numbers, got {type(value).__name__}")
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{field}: expected a number, got a boolean")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{field}: expected numbers, got {_describe(value)}") from None
    if _contains_bool(value):
        raise error(f"{field}: expected numbers, got a boolean")
    if shape is not None:
        if array.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
        ):
            want_text = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise error(f"{field}: expected shape {want_text}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise error(f"{field}: must be finite (no NaN or infinity)")
    return array


def finite_number(
    value: Any, field: str, error: type[Exception] = ProblemError
) -> float:
    """Return ``value`` as a finite float."""
    return float(finite_array(value, field, shape=(), error=error))


def positive(value: Any, field: str, error: type[Exception] = ProblemError) -> float:
    """Return ``value`` as a finite float > 0."""
    number = finite_number(value, field, error)
    if number <= 0:
        raise error(f"{field}: must be > 0, got {number:g}")
    return number


def non_negative(value: Any, field: str, error: type[Exception] = ProblemError) -> float:
    """Return ``value`` as a finite float >= 0."""
    number = finite_number(value, field, error)
    if number < 0:
        raise error(f"{field}: must be >= 0, got {number:g}")
    return number


def integer(value: Any, field: str, error: type[Exception] = ProblemError) -> int:
    """Return ``value`` as an int; floats with a fractional part and booleans fail."""
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{field}: expected an integer, got a boolean")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and np.isfinite(value) and float(value).is_integer():
        return int(value)
    raise error(f"{field}: expected an integer, got {_describe(value)}")


def mapping(value: Any, field: str, error: type[Exception] = ProblemError) -> Mapping:
    """Check ``value`` is a JSON object."""
    if not isinstance(value, Mapping):
        raise error(f"{field}: expected an object, got {_describe(value)}")
    return value


def check_keys(
    data: Mapping,
    field: str,
    allowed: Iterable[str],
    required: Iterable[str] = (),
    error: type[Exception] = ProblemError,
) -> None:
    """Reject unknown keys and report the first missing required one."""
    allowed = set(allowed) | set(required)
    prefix = f"{field}." if field else ""
    for key in data:
        if key not in allowed:
            raise error(f"{prefix}{key}: unknown field (allowed: {', '.join(sorted(allowed))})")
    for key in required:
        if key not in data:
            raise error(f"{prefix}{key}: required field is missing")


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _contains_bool(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, (list, tuple)):
        return any(_contains_bool(item) for item in value)
    return False

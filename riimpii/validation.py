"""Small checks shared by every constructor that validates user input.

Each raises :class:`~riimpii.errors.ProblemError` (or the class passed as ``error``)
with a one-line message ``"<field>: <reason>"``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from riimpii.errors import ProblemError

MAX_COORDINATE = 1e9
"""Largest absolute coordinate, metres (25 times the Earth's circumference): any distance
between two points and its square stay far from overflow."""
MAX_CLOCK = 1e9
"""Largest absolute time on the mission clock, seconds (about 32 years, far beyond any
vehicle's endurance); a double still resolves 1e-7 s there."""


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
    except OverflowError:
        raise error(f"{field}: must be finite (a number overflows a float)") from None
    found = _non_number(value)
    if found is not None:
        raise error(f"{field}: expected numbers, got {found}")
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


def at_most(number: float, limit: float, field: str, unit: str = "",
            error: type[Exception] = ProblemError) -> float:
    """Return ``number``, checking it is <= ``limit`` (``unit``, e.g. ``" m"``, follows the limit)."""
    if number > limit:
        raise error(f"{field}: must be <= {limit:g}{unit}, got {number:g}")
    return number


def within(array: np.ndarray, limit: float, field: str, unit: str = "", symmetric: bool = True,
           error: type[Exception] = ProblemError) -> np.ndarray:
    """Return ``array``, checking every ``abs(entry)`` (``symmetric``) or entry <= ``limit``.

    The error names the first entry beyond: ``nodes[3][1]: must lie within ±1e+09 m,
    got 1e+160`` (``symmetric``) or ``node_prize[2]: must be <= 1e+12, got 1e+13``.
    """
    beyond = np.argwhere((np.abs(array) if symmetric else array) > limit)
    if len(beyond):
        index = tuple(beyond[0])
        where = "".join(f"[{i}]" for i in index)
        bound = f"lie within ±{limit:g}" if symmetric else f"be <= {limit:g}"
        raise error(f"{field}{where}: must {bound}{unit}, got {array[index]:g}")
    return array


def coordinates(value: Any, field: str, shape: tuple[int | None, ...] | None = None,
                error: type[Exception] = ProblemError) -> np.ndarray:
    """:func:`finite_array` of positions in metres, each within ± ``MAX_COORDINATE``."""
    return within(finite_array(value, field, shape, error), MAX_COORDINATE, field, " m", error=error)


def clock_time(value: Any, field: str, error: type[Exception] = ProblemError) -> float:
    """A finite time on the mission clock, seconds, within ± ``MAX_CLOCK``."""
    return float(within(np.float64(finite_number(value, field, error)), MAX_CLOCK, field, " s", error=error))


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


def unique(names: Iterable[str], field: str, error: type[Exception] = ProblemError) -> None:
    """Reject a name given twice: a list of backends runs each one once."""
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise error(f"{field}: {name!r} is given twice")
        seen.add(name)


def instances(items: Iterable[Any], kind: type, field: str,
              error: type[Exception] = ProblemError) -> tuple:
    """Return ``items`` as a tuple, checking each is a ``kind``.

    The error names the first other item: ``vortices[1]: expected a LambVortex, got dict``.
    """
    items = tuple(items)
    name = kind.__name__
    article = "an" if name[:1].upper() in "AEIOU" else "a"
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise error(f"{field}[{i}]: expected {article} {name}, got {type(item).__name__}")
    return items


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _non_number(value: Any) -> str | None:
    """The first boolean or string among nested lists, described; ``None`` when there is none.

    ``np.asarray(..., dtype=float)`` turns ``True`` into 1.0 and ``"23.5"`` into 23.5;
    neither is a JSON number, so both are refused wherever a number is expected.
    """
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    if isinstance(value, (str, bytes)):
        return f"the string {_describe(value)}"
    if isinstance(value, np.ndarray) and value.dtype.kind in "US":
        return f"strings ({value.dtype})"
    if isinstance(value, (list, tuple)):
        for item in value:
            found = _non_number(item)
            if found is not None:
                return found
    return None

"""Typed, documented backend options.

Each backend declares its options as a frozen dataclass whose fields are made with
:func:`option`, which records a one-line doc and the allowed range. :func:`resolve_options`
turns what the user gave (Python values, or ``KEY=VALUE`` strings from the command line)
into that dataclass: an unknown name or a value out of range raises
:class:`~riimpii.errors.OptionError`; nothing is silently ignored.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Mapping
from typing import Any, Literal

from riimpii.errors import OptionError


def option(
    default: Any,
    doc: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
) -> Any:
    """A dataclass field carrying its documentation and range (``low <= value <= high``)."""
    return dataclasses.field(
        default=default, metadata={"doc": doc, "low": low, "high": high, "low_open": low_open}
    )


@dataclasses.dataclass(frozen=True)
class NoOptions:
    """A backend without options."""


@functools.cache
def option_types(options_class: type) -> Mapping[str, Any]:
    """Each option's type, resolved once per class (``typing.get_type_hints`` evaluates the
    annotations' strings anew on every call, a cost a mission's hundreds of solves would repeat)."""
    return typing.get_type_hints(options_class)


def option_docs(options_class: type) -> list[tuple[str, str, Any, str]]:
    """(name, type, default, doc) for every option, for ``riimpii backends`` and the docs."""
    hints = option_types(options_class)
    return [
        (f.name, _type_name(hints[f.name]), f.default, f.metadata.get("doc", ""))
        for f in dataclasses.fields(options_class)
    ]


def resolve_options(
    options_class: type, given: Mapping[str, Any], backend: str, from_strings: bool = False
) -> Any:
    """Build ``options_class`` from ``given``, converting and checking every value."""
    fields = {f.name: f for f in dataclasses.fields(options_class)}
    hints = option_types(options_class)
    values = {}
    for name, value in given.items():
        if name not in fields:
            known = ", ".join(fields) or "none"
            raise OptionError(f"{name}: unknown option for backend '{backend}' (options: {known})")
        kind = hints[name]
        value = _convert(value, kind, name, from_strings)
        _check_range(value, fields[name].metadata, name)
        values[name] = value
    return options_class(**values)


def _convert(value: Any, kind: Any, name: str, from_strings: bool) -> Any:
    origin = typing.get_origin(kind)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        members = [k for k in typing.get_args(kind) if k is not type(None)]
        if value is None or (from_strings and value in ("none", "None", "null")):
            return None
        return _convert(value, members[0], name, from_strings)
    if origin is Literal:
        choices = typing.get_args(kind)
        if from_strings and isinstance(value, str):
            value = next((c for c in choices if str(c) == value), value)
        if value not in choices:
            raise OptionError(f"{name}: must be one of {', '.join(map(str, choices))}, got {value!r}")
        return value
    if kind is bool:
        if from_strings and isinstance(value, str):
            lowered = value.lower()
            if lowered in ("true", "1", "yes", "on"):
                return True
            if lowered in ("false", "0", "no", "off"):
                return False
        if isinstance(value, bool):
            return value
        raise OptionError(f"{name}: expected true or false, got {value!r}")
    if kind is int:
        if from_strings and isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                raise OptionError(f"{name}: expected an integer, got {value!r}") from None
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise OptionError(f"{name}: expected an integer, got {value!r}")
    if kind is float:
        if from_strings and isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise OptionError(f"{name}: expected a number, got {value!r}") from None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise OptionError(f"{name}: must be finite, got {value!r}")
            return float(value)
        raise OptionError(f"{name}: expected a number, got {value!r}")
    if kind is str:
        if isinstance(value, str):
            return value
        raise OptionError(f"{name}: expected a string, got {value!r}")
    raise OptionError(f"{name}: cannot be set here")


def _check_range(value: Any, metadata: Mapping[str, Any], name: str) -> None:
    if value is None or isinstance(value, (bool, str)):
        return
    low, high = metadata.get("low"), metadata.get("high")
    shown = str(value) if isinstance(value, int) else f"{value:g}"  # an integer in full
    if low is not None:
        if metadata.get("low_open") and not value > low:
            raise OptionError(f"{name}: must be > {low:g}, got {shown}")
        if value < low:
            raise OptionError(f"{name}: must be >= {low:g}, got {shown}")
    if high is not None and value > high:
        raise OptionError(f"{name}: must be <= {high:g}, got {shown}")


def _type_name(kind: Any) -> str:
    if typing.get_origin(kind) is Literal:
        return " | ".join(repr(c) for c in typing.get_args(kind))
    return getattr(kind, "__name__", str(kind).replace("typing.", ""))

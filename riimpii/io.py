"""Reading and writing riimpii's JSON files: strict parsing, atomic writes.

Python's ``json`` accepts ``NaN`` and ``Infinity``; riimpii's files must not contain
them (FORMATS.md), so they are rejected when read and never written. Every file is
written to a temporary name in the same folder and renamed, so a reader never sees a
half-written file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from riimpii.errors import DataError
from riimpii.result import json_safe


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed (JSON numbers must be finite)")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} overflows (JSON numbers must be finite)")
    return value


def loads(text: str, source: str = "input") -> Any:
    """Parse JSON text strictly; errors name the source and the position."""
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except json.JSONDecodeError as error:
        raise DataError(
            f"{source}: invalid JSON at line {error.lineno} column {error.colno}: {error.msg}"
        ) from None
    except ValueError as error:
        raise DataError(f"{source}: {error}") from None
    except RecursionError:
        raise DataError(f"{source}: JSON nested too deeply") from None


def read_text(path: str | Path) -> str:
    """Read a UTF-8 text file; a missing or unreadable file is a one-line DataError."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: cannot read: {error}") from None


def read_json(path: str | Path) -> Any:
    """Read a JSON file strictly."""
    return loads(read_text(path), str(path))


def dumps(data: Any, indent: int | None = 2) -> str:
    """Serialise to JSON with plain types; NaN and infinity are refused."""
    return json.dumps(json_safe(data), indent=indent, allow_nan=False)


def write_json(path: str | Path, data: Any, indent: int | None = 2) -> Path:
    """Write JSON atomically (temporary file in the same folder, then rename)."""
    return write_text(path, dumps(data, indent) + "\n")


def write_text(path: str | Path, text: str | bytes) -> Path:
    """Write a file atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as error:
        raise DataError(f"{path}: cannot write: {error.strerror or error}") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(text.encode("utf-8") if isinstance(text, str) else text)
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise DataError(f"{path}: cannot write: {error.strerror or error}") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def __getattr__(name: str) -> Any:
    # Problem files live in riimpii.problems.files; these names stay reachable here.
    if name in ("load_problem", "save_problem", "problem_from_dict"):
        from riimpii.problems import files

        return getattr(files, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""Reading and writing riimpii's files: strict parsing, bounded reads, atomic writes.

Python's ``json`` accepts ``NaN``, ``Infinity``, repeated keys and integers too large
for a float; riimpii's files must not contain them (FORMATS.md), so they are rejected
when read and never written. A UTF-8 byte-order mark is skipped. Only regular files
(after following symbolic links) are read, and none larger than :data:`MAX_TEXT_BYTES`
(JSON and text) or :data:`MAX_DATA_BYTES` (NetCDF, masks, images), so a path naming
``/dev/zero`` or a FIFO is refused instead of filling memory or waiting forever.

Every regular file is written to a temporary name in the same folder, flushed to disk
and renamed, so a reader never sees a half-written file; a symbolic link is written
through at its target, and a character device or FIFO (``/dev/null``, a pipe) is
written to directly rather than replaced.
"""

from __future__ import annotations

import json
import math
import os
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

from riimpii.errors import DataError
from riimpii.result import json_safe

MAX_TEXT_BYTES = 256 * 2**20
"""The largest JSON or text file read, bytes (256 MiB). A route problem of 10,000 nodes
with coordinates is under 1 MiB; a dense ``travel_time`` matrix fits up to about 4,000
nodes (16 million numbers)."""

MAX_DATA_BYTES = 2**30
"""The largest data file a problem names, bytes (1 GiB): NetCDF current fields, land
masks (``.npy``) and chart images, which are read whole into memory."""

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "another kind of file")


def _mebibytes(size: int) -> str:
    return f"{size / 2**20:.4g} MiB"


def _check_regular(info: os.stat_result, prefix: str, limit: int) -> None:
    if not stat.S_ISREG(info.st_mode):
        raise DataError(f"{prefix}: not a regular file ({_kind(info.st_mode)})")
    if info.st_size > limit:
        raise DataError(f"{prefix}: {info.st_size:,} bytes, over the {_mebibytes(limit)} limit "
                        "on input files")


def check_input_file(path: str | os.PathLike, prefix: str | None = None,
                     limit: int = MAX_DATA_BYTES) -> Path:
    """Check that ``path`` names a regular file of at most ``limit`` bytes; return it.

    For readers that take a path (NetCDF, ``np.load``, images). Symbolic links are
    followed. The message is ``"<prefix>: <reason>"``, ``prefix`` defaulting to
    ``"<path>: cannot read"``: callers pass their own, naming the field.
    """
    path = Path(path)
    prefix = prefix or f"{os.fspath(path)}: cannot read"
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise DataError(f"{prefix}: no such file") from None
    except OSError as error:
        raise DataError(f"{prefix}: {error.strerror or error}") from None
    _check_regular(info, prefix, limit)
    return path


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed (JSON numbers must be finite)")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} overflows (JSON numbers must be finite)")
    return value


_FLOAT_DIGITS = len(str(int(sys.float_info.max)))  # 309: the widest integer a float holds


def _finite_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > _FLOAT_DIGITS or (digits == _FLOAT_DIGITS and abs(int(text)) > sys.float_info.max):
        raise ValueError(f"an integer of {digits} digits overflows (JSON numbers must be finite)")
    return int(text)


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    data: dict[str, Any] = {}
    for key, value in pairs:
        if key in data:
            raise ValueError(f"{key}: key given twice in one object")
        data[key] = value
    return data


def loads(text: str, source: str = "input") -> Any:
    """Parse JSON text strictly; errors name the source and the position (or the key)."""
    try:
        return json.loads(text.removeprefix("\ufeff"), parse_constant=_reject_constant,
                          parse_float=_finite_float, parse_int=_finite_int,
                          object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as error:
        raise DataError(
            f"{source}: invalid JSON at line {error.lineno} column {error.colno}: {error.msg}"
        ) from None
    except ValueError as error:
        raise DataError(f"{source}: {error}") from None
    except RecursionError:
        raise DataError(f"{source}: JSON nested too deeply") from None


def read_bytes(path: str | os.PathLike, limit: int = MAX_TEXT_BYTES) -> bytes:
    """Read a regular file of at most ``limit`` bytes; anything else is a one-line DataError.

    The file is opened without blocking (a FIFO would otherwise wait for a writer) and
    checked on the open descriptor, so a path swapped after the check is caught too.
    """
    path = Path(path)
    prefix = f"{os.fspath(path)}: cannot read"
    try:
        _check_regular(os.stat(path), prefix, limit)
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise DataError(f"{os.fspath(path)}: no such file") from None
    except OSError as error:
        raise DataError(f"{prefix}: {error.strerror or error}") from None
    with os.fdopen(handle, "rb") as stream:
        _check_regular(os.fstat(handle), prefix, limit)
        try:
            data = stream.read(limit + 1)
        except OSError as error:
            raise DataError(f"{prefix}: {error.strerror or error}") from None
    if len(data) > limit:
        raise DataError(f"{prefix}: more than {limit:,} bytes, over the {_mebibytes(limit)} limit "
                        "on input files")
    return data


def read_text(path: str | os.PathLike, limit: int = MAX_TEXT_BYTES) -> str:
    """Read a UTF-8 text file (see :func:`read_bytes`), skipping a byte-order mark."""
    data = read_bytes(path, limit)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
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
    """Write a file atomically; return ``path``.

    A regular file (or a new one) is written to a temporary name in its folder, flushed
    to disk and renamed over the target. A symbolic link is followed and its target
    replaced that way, so the link stays. A character device or FIFO (``/dev/null``, a
    named pipe) is opened and written directly, so the node stays; any other kind of
    file is refused.
    """
    path = Path(path)
    data = text.encode("utf-8") if isinstance(text, str) else text
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except OSError as error:
        raise DataError(f"{path}: cannot write: {error.strerror or error}") from None
    if info is not None and (stat.S_ISCHR(info.st_mode) or stat.S_ISFIFO(info.st_mode)):
        try:
            with open(path, "wb") as stream:
                stream.write(data)
        except OSError as error:
            raise DataError(f"{path}: cannot write: {error.strerror or error}") from None
        return path
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise DataError(f"{path}: cannot write: not a regular file ({_kind(info.st_mode)})")
    _replace_atomically(Path(os.path.realpath(path)), data, str(path))
    return path


def _replace_atomically(target: Path, data: bytes, shown: str) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    except OSError as error:
        raise DataError(f"{shown}: cannot write: {error.strerror or error}") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, target)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise DataError(f"{shown}: cannot write: {error.strerror or error}") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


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

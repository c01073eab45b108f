"""Paths that are no regular file of a readable size, for the tests of every reader.

Each is made at a given path: a symbolic link to ``/dev/zero`` (a read would never
end), a FIFO (a read would wait for a writer), a folder, and a sparse file one byte
over the limit. ``REASONS`` is the end of the one-line error each gets.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from riimpii.io import MAX_TEXT_BYTES


def sparse(path: Path, size: int) -> Path:
    """A file of ``size`` bytes that occupies no disk blocks."""
    with open(path, "wb") as stream:
        stream.truncate(size)
    return path


SPECIAL = ("dev_zero_link", "fifo", "folder", "oversized")
REASONS = {
    "dev_zero_link": "not a regular file (a character device)",
    "fifo": "not a regular file (a FIFO)",
    "folder": "not a regular file (a folder)",
    "oversized": "over the 256 MiB limit on input files",
}


def special(kind: str, path: Path, fifo: Callable[[Path], Path], size: int = MAX_TEXT_BYTES + 1) -> Path:
    """Make ``path`` a node of ``kind`` (one of ``SPECIAL``); ``fifo`` is the conftest fixture."""
    if kind == "dev_zero_link":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        fifo(path)
    elif kind == "folder":
        path.mkdir()
    else:
        sparse(path, size)
    return path

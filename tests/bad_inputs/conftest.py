"""Helpers of the bad-input catalogue: run the command line, check a clean failure.

A clean failure is exit status 2, one line ``riimpii: error: <field>: <reason>`` on
standard error, nothing on standard output, and no file left in the output folder
(outputs are written to a temporary name and renamed, so a failed command leaves none).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ..cli_helpers import RECTANGLE, TAIL_CURRENT, run, write

ROUTE = RECTANGLE
"""A 30 m × 40 m rectangle (``cli_helpers.RECTANGLE``)."""

LEG = TAIL_CURRENT
"""A 6 km leg east through a 0.5 m/s tail current (``cli_helpers.TAIL_CURRENT``)."""


def merged(base: dict, changes: dict) -> dict:
    """``base`` with ``changes``: a ``vehicle`` object updates the vehicle's fields, others replace."""
    out = {**base, **changes}
    if isinstance(changes.get("vehicle"), dict) and "vehicle" in base:
        out["vehicle"] = {**base["vehicle"], **changes["vehicle"]}
    return out


class Cli:
    """Runs ``riimpii`` in-process in a temporary folder and checks clean failures."""

    def __init__(self, folder: Path, capsys: pytest.CaptureFixture) -> None:
        self.folder, self.capsys = folder, capsys

    def write(self, name: str, data) -> Path:
        """Write ``data`` (text, or JSON of an object) to ``name`` in the folder."""
        return write(self.folder / name, data)

    def problem(self, kind: str, changes: dict, name: str = "problem.json") -> Path:
        """The rectangle (``kind="route"``) or the leg (``"leg"``) with ``changes``, as a file."""
        return self.write(name, merged(ROUTE if kind == "route" else LEG, changes))

    def run(self, *argv) -> tuple[int, str, str]:
        return run(self.capsys, *argv)

    def fails_cleanly(self, prefix: str, *argv) -> None:
        """The command exits 2 with one line starting ``riimpii: error: <prefix>``, writes nothing."""
        before = set(self.folder.rglob("*"))
        status, out, err = self.run(*argv)
        assert status == 2, (status, err)
        assert out == ""
        assert err.endswith("\n") and err.count("\n") == 1, err
        assert err.startswith(f"riimpii: error: {prefix}"), err
        assert set(self.folder.rglob("*")) == before, "the failed command left a file"


@pytest.fixture
def cli(tmp_path, capsys) -> Cli:
    return Cli(tmp_path, capsys)

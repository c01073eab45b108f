"""Helpers of the bad-input catalogue: run the command line, check a clean failure.

A clean failure is exit status 2, one line ``riimpii: error: <field>: <reason>`` on
standard error, nothing on standard output, and no file left in the output folder
(outputs are written to a temporary name and renamed, so a failed command leaves none).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from riimpii.cli import main

ROUTE = {
    "kind": "route",
    "nodes": [[0, 0, 10], [30, 0, 10], [30, 40, 10], [0, 40, 10]],
    "start": 0,
    "end": 2,
    "budget": 40.0,
    "speed": 2.0,
    "edges": [[0, 1], [1, 2], [2, 3], [3, 0], [1, 3]],
    "node_prize": [1, 2, 3, 4],
    "edge_prize": [[0, 1, 10], [1, 2, 5]],
}
"""A 30 m × 40 m rectangle (the one of ``tests/test_cli.py``)."""

LEG = {
    "kind": "trajectory",
    "start": [0, 0, 20],
    "goal": [6000, 0, 20],
    "vehicle": {"speed": 2.0, "max_surge": 2.6, "max_sway": 0.5, "max_yaw_rate": 0.26,
                "min_depth": 0.0, "max_depth": 100.0},
    "current": {"type": "linear", "offset": [0.5, 0.0]},
    "bounds": {"low": [-1000, -3000, 0], "high": [7000, 3000, 100]},
    "n_control": 4,
}
"""A 6 km leg east through a 0.5 m/s tail current."""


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
        path = self.folder / name
        path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
        return path

    def problem(self, kind: str, changes: dict, name: str = "problem.json") -> Path:
        """The rectangle (``kind="route"``) or the leg (``"leg"``) with ``changes``, as a file."""
        return self.write(name, merged(ROUTE if kind == "route" else LEG, changes))

    def run(self, *argv) -> tuple[int, str, str]:
        self.capsys.readouterr()
        status = main([str(a) for a in argv])
        out, err = self.capsys.readouterr()
        return status, out, err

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

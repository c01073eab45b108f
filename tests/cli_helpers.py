"""The command line run in-process, its one-line errors, and two hand-computed problems.

Shared by the command-line tests (``tests/test_cli.py``), the bad-input catalogue
(``tests/bad_inputs``), the run store and the benchmark tests.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from riimpii.cli import main

# A 30 m x 40 m rectangle at 10 m depth: sides 30 and 40 m, diagonals 50 m (3-4-5).
# At 2 m/s: 0-1 and 2-3 take 15 s, 1-2 and 3-0 take 20 s, the diagonals 25 s.
#
#   3 (0, 40) ---- 2 (30, 40)
#   |                 |
#   0 (0, 0)  ---- 1 (30, 0)

RECTANGLE = {
    "kind": "route",
    "nodes": [[0, 0, 10], [30, 0, 10], [30, 40, 10], [0, 40, 10]],
    "start": 0,
    "end": 2,
    "budget": 40.0,
    "speed": 2.0,
    "edges": [[0, 1], [1, 2], [2, 3], [3, 0], [1, 3]],  # no 0-2 diagonal
    "node_prize": [1, 2, 3, 4],
    "edge_prize": [[0, 1, 10], [1, 2, 5]],
    "edge_prize_default": 0.5,
}
"""The rectangle as a route problem file: prizes on the nodes, tasks on 0-1 and 1-2."""

TAIL_CURRENT = {
    "kind": "trajectory",
    "start": [0, 0, 20],
    "goal": [6000, 0, 20],
    "vehicle": {"speed": 2.0, "max_surge": 2.6, "max_sway": 0.5, "max_yaw_rate": 0.26,
                "min_depth": 0.0, "max_depth": 100.0},
    "current": {"type": "linear", "offset": [0.5, 0.0], "gradient": [[0.0, 0.0], [0.0, 0.0]]},
    "land": None,
    "obstacles": [],
    "bounds": {"low": [-1000, -3000, 0], "high": [7000, 3000, 100]},
    "n_control": 4,
}
"""A 6 km leg east through a uniform 0.5 m/s tail current, as a trajectory problem file."""


def run(capsys: pytest.CaptureFixture, *argv: object) -> tuple[int, str, str]:
    """Run the command line in-process: (exit status, stdout, stderr)."""
    capsys.readouterr()
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def write(path: Path, data: object) -> Path:
    """Write ``data`` (text, or any other value as JSON) to ``path``."""
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return path


def assert_one_line_error(status: int, err: str, *names: str) -> str:
    """Check a clean failure: exit status 2 and one line ``riimpii: error: ...`` naming
    each of ``names``; return that line."""
    assert status == 2
    assert "Traceback" not in err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith("riimpii: error:"), err
    for name in names:
        assert name in lines[0], (name, err)
    return lines[0]

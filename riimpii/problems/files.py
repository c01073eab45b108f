"""Problem files: a problem's JSON form read and written, dispatching on its ``kind``.

:func:`load_problem` also reads the orienteering benchmark formats of
:mod:`riimpii.problems.op_format` (OPLib ``.oplib`` and Tsiligirides/Chao ``.txt``), so
a published instance is a problem file as it is; :func:`load_solution` reads a solution,
a result, or an OPLib ``.sol`` route.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from riimpii.errors import DataError, ProblemError
from riimpii.io import loads, read_json, read_text, write_json
from riimpii.problems import op_format
from riimpii.problems.base import Problem
from riimpii.problems.route import RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem

PROBLEM_KINDS: dict[str, type[Problem]] = {"route": RouteProblem, "trajectory": TrajectoryProblem}


def problem_from_dict(data: Any, base_dir: str | Path | None = None) -> Problem:
    """Build a problem from its JSON form, dispatching on ``kind``."""
    if not isinstance(data, Mapping):
        raise ProblemError(f"problem: expected a JSON object, got {type(data).__name__}")
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in PROBLEM_KINDS:
        raise ProblemError(f"kind: must be one of {', '.join(PROBLEM_KINDS)}, got {kind!r}")
    return PROBLEM_KINDS[kind].from_dict(data, base_dir=base_dir)


PROBLEM_FORMATS = ("json", "oplib", "op-text")
"""What :func:`load_problem` reads: a riimpii problem (JSON), an OPLib instance, a
Tsiligirides/Chao instance (KU Leuven text)."""


def load_problem(path: str | Path) -> Problem:
    """Read a problem file: riimpii JSON, OPLib (``.oplib``) or Tsiligirides/Chao (``.txt``).

    ``.json`` and ``.oplib`` files are read as their suffix says; any other file (a
    ``.txt`` instance, say) is recognised by its content (:func:`problem_format`). Relative paths
    inside a JSON problem resolve against its folder. The benchmark instances become
    ``objective="prize"`` route problems with speed 1 (see :mod:`riimpii.problems.op_format`).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        return problem_from_dict(read_json(path), base_dir=path.parent)
    if suffix == ".oplib":
        return op_format.read_oplib(path)
    text = read_text(path)
    kind = problem_format(text)
    if kind == "json":
        return problem_from_dict(loads(text, str(path)), base_dir=path.parent)
    return op_format.read_oplib(path) if kind == "oplib" else op_format.read_op_instance(path)


def problem_format(text: str) -> str:
    """The format of a problem file's text, one of :data:`PROBLEM_FORMATS`.

    JSON starts with ``{`` (after white space and a byte-order mark); a TSPLIB-style
    file (OPLib) starts with a ``KEYWORD : value`` line; anything else is read as
    Tsiligirides/Chao text, whose reader names the line that does not fit.
    """
    head = text.lstrip("\ufeff \t\r\n")
    if head.startswith("{"):
        return "json"
    first = head.split("\n", 1)[0]
    keyword, colon, _ = first.partition(":")
    if colon and keyword.strip().replace("_", "").isalpha():
        return "oplib"
    return "op-text"


def load_solution(path: str | Path) -> Any:
    """A solution from a file: a solution or result JSON, or an OPLib solution (``.sol``).

    A result (an object with ``status`` and ``solution``) gives its solution; an OPLib
    ``.sol`` file (EA4OP's format, :func:`~riimpii.problems.op_format.read_oplib_solution`)
    gives ``{"route": [...]}``, the 0-based closed tour through the depot. Raises
    :class:`~riimpii.errors.DataError` for a result that holds no solution.
    """
    path = Path(path)
    if path.suffix.lower() == ".sol":
        return {"route": op_format.read_oplib_solution(path)["route"]}
    data = read_json(path)
    if isinstance(data, dict) and "solution" in data and "status" in data:
        if data["solution"] is None:
            raise DataError(f"{path}: the result holds no solution (status {data['status']})")
        return data["solution"]
    return data


def save_problem(problem: Problem, path: str | Path) -> Path:
    """Write a problem file atomically."""
    return write_json(path, problem.to_dict())

"""Problem files: a problem's JSON form read and written, dispatching on its ``kind``."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from riimpii.errors import ProblemError
from riimpii.io import read_json, write_json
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


def load_problem(path: str | Path) -> Problem:
    """Read a problem file; relative paths inside it resolve against its folder."""
    path = Path(path)
    return problem_from_dict(read_json(path), base_dir=path.parent)


def save_problem(problem: Problem, path: str | Path) -> Path:
    """Write a problem file atomically."""
    return write_json(path, problem.to_dict())

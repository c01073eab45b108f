"""The common face of riimpii's problems.

A problem is immutable and validated when built. ``evaluate(solution)`` is the single
source of truth for time, prize, cost and every violation; ``evaluate_batch`` is its
vectorised twin for population-based search and agrees with it exactly.
``to_dict``/``from_dict`` give the JSON form of FORMATS.md.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np


class BatchEvaluation(NamedTuple):
    """Per-individual arrays from ``evaluate_batch``; index i is individual i.

    ``cost`` is the minimisation form every search uses (lower is better);
    ``violation`` is the total weighted constraint violation (0 when feasible);
    ``objective`` is in the problem's own sense (see each problem).
    """

    cost: np.ndarray
    violation: np.ndarray
    feasible: np.ndarray
    objective: np.ndarray
    time: np.ndarray


class Problem(ABC):
    """Base class of :class:`~riimpii.RouteProblem` and :class:`~riimpii.TrajectoryProblem`."""

    kind: ClassVar[str]

    @abstractmethod
    def evaluate(self, solution: Any) -> dict[str, Any]:
        """Evaluate one solution: the FORMATS.md ``evaluation`` object."""

    @abstractmethod
    def evaluate_batch(self, population: Any) -> BatchEvaluation:
        """Evaluate many solutions at once."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The JSON form of FORMATS.md."""

    @classmethod
    @abstractmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: str | Path | None = None) -> Problem:
        """Build and validate from the JSON form; ``base_dir`` resolves relative file paths."""

"""The one result object every backend returns through :func:`riimpii.solve`."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

STATUSES = ("optimal", "feasible", "infeasible", "unknown")
"""``optimal``: proven optimal; ``feasible``: a feasible solution, not proven optimal;
``infeasible``: proven that no feasible solution exists; ``unknown``: no feasible
solution found and nothing proven (a best-effort solution may still be attached)."""

SOLUTION_PRESENT = ("optimal", "feasible")

STOP_REASONS = (
    "converged",
    "max_iter",
    "max_evals",
    "time_limit",
    "stall",
    "callback",
    "interrupted",
    "error",
)
"""Why the search stopped: ``converged`` (it ended by its own rule: proof, local
optimum, nothing left to try); ``max_iter``, ``max_evals``, ``time_limit``, ``stall``
(a budget or the stall rule); ``callback`` (the callback raised ``StopIteration``);
``interrupted`` (Ctrl-C, or the native solver's own interrupt); ``error`` (the native
solver failed, or answered a status its backend does not map: the status is then
``unknown``, or ``feasible`` when a feasible solution came back; ``raw["native_status"]``
holds the solver's own status)."""


@dataclasses.dataclass(frozen=True)
class Result:
    """Outcome of one solve.

    ``evaluation`` is recomputed by the problem's ``evaluate`` from ``solution``; it
    never comes from the backend. ``objective`` is in the problem's own sense (prize
    to maximise for ``"prize"`` routes; Eq. 7 cost for ``"paper"`` routes; travel
    time in seconds for trajectories). ``bound`` and ``gap`` are set only where a
    backend proves them. ``seed`` is what replays the run: the integer given, or the
    entropy drawn when none was given (with the spawn key when a spawned
    ``SeedSequence`` was passed).
    """

    status: str
    stop_reason: str
    backend: str
    problem_kind: str
    solution: Mapping[str, Any] | None
    evaluation: Mapping[str, Any] | None
    objective: float | None
    seed: int | Mapping[str, Any] | None = None
    wall_time: float = 0.0
    n_evals: int = 0
    bound: float | None = None
    gap: float | None = None
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    history: tuple[Mapping[str, float], ...] = ()
    raw: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status: must be one of {STATUSES}, got {self.status!r}")
        if self.stop_reason not in STOP_REASONS:
            raise ValueError(f"stop_reason: must be one of {STOP_REASONS}, got {self.stop_reason!r}")
        if self.status == "optimal" and self.bound is None:
            raise ValueError("status: 'optimal' needs a proven bound")

    def __bool__(self) -> bool:
        """True when a feasible solution is present."""
        return self.status in SOLUTION_PRESENT

    @property
    def feasible(self) -> bool:
        return bool(self.evaluation and self.evaluation.get("feasible"))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of FORMATS.md (plus ``problem_kind``, ``options``, ``history``, ``raw``)."""
        data = {
            "status": self.status,
            "stop_reason": self.stop_reason,
            "backend": self.backend,
            "problem_kind": self.problem_kind,
            "seed": self.seed,
            "wall_time": self.wall_time,
            "n_evals": self.n_evals,
            "solution": self.solution,
            "evaluation": self.evaluation,
            "objective": self.objective,
            "bound": self.bound,
            "gap": self.gap,
            "options": dict(self.options),
            "history": [dict(h) for h in self.history],
            "raw": dict(self.raw),
        }
        return json_safe(data)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Result:
        """Rebuild from :meth:`to_dict` output."""
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in names}
        values["history"] = tuple(values.get("history", ()))
        return cls(**values)

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [
            f"backend      {self.backend} ({self.problem_kind})",
            f"status       {self.status} (stopped: {self.stop_reason})",
        ]
        if self.objective is not None:
            lines.append(f"objective    {self.objective:.6g}")
        if self.bound is not None:
            gap = "" if self.gap is None else f"  gap {100 * self.gap:.3g} %"
            lines.append(f"bound        {self.bound:.6g}{gap}")
        if self.evaluation:
            ev = self.evaluation
            lines.append(f"feasible     {ev.get('feasible')}")
            for key in ("prize", "tasks", "time", "length"):
                if key in ev:
                    lines.append(f"{key:<12} {ev[key]:.6g}")
            broken = {k: v for k, v in ev.get("violations", {}).items() if v}
            if broken:
                lines.append("violations   " + ", ".join(f"{k}={v:.3g}" for k, v in broken.items()))
        lines.append(f"evaluations  {self.n_evals}   wall time {self.wall_time:.3f} s   seed {self.seed}")
        return "\n".join(lines)


def json_safe(value: Any) -> Any:
    """Convert numpy scalars/arrays and tuples to plain JSON types; NaN/inf become None."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return json_safe(value.tolist())
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value

"""What a mission did: every leg, every plan, the prize and the clock (FORMATS.md report)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from riimpii.result import json_safe

MISSION_STATUSES = ("completed", "over_budget", "infeasible")
"""``completed``: reached the end within the budget; ``over_budget``: reached it late,
because even the fastest known way home could not make it (the note says when and by
how much); ``infeasible``: no way from the start reaches the end in time, so the vehicle
does not leave, or every way on from a waypoint breaks a limit in the sensed ocean, so
it stops there (the note says why)."""


ATTEMPT_KEYS = ("step", "backend", "status", "feasible", "planned_feasible", "time", "violation")
"""One OPP plan of a leg: the fallback ``step`` that made it (``riimpii.mission.loop.FALLBACK_STEPS``),
the trajectory ``backend`` and its ``status``; ``feasible``: it keeps every limit tightened
by the planning margins (``MissionSettings.sway_margin``); ``planned_feasible``: it keeps
the vehicle's own limits; its planned ``time`` (s) and Eq. 10 ``violation``, both in the
sensed ocean with the vehicle's own limits. No compute time is kept per plan, so a
report stays reproducible from its seed. A fallback that failed has status ``"error"``
and its one-line message under ``"error"``."""


@dataclasses.dataclass(frozen=True)
class LegRecord:
    """One flown leg. Times in seconds; ``samples`` are ``[x, y, z, t]`` in the true ocean.

    The vehicle waits ``wait`` seconds at the leg's first waypoint for its planners
    (``tamp_compute`` + ``opp_compute`` when compute time is counted) and departs at
    ``start_time``; ``opp_compute`` includes plans of this leg dropped by a re-route.
    ``feasible`` and ``violations`` are the leg flown in the true ocean;
    ``planned_feasible`` is the same path in the ocean as sensed at departure, so a leg
    with ``planned_feasible`` and not ``feasible`` broke a limit only because the ocean
    changed under it. ``attempts`` are the OPP plans tried for the leg, in order
    (:data:`ATTEMPT_KEYS`; one unless the first broke a limit). ``samples_lonlat``:
    ``[[lon, lat], ...]`` of the samples, for a scenario given in lon/lat (else ``None``,
    and left out of the dict).
    """

    start: int
    goal: int
    start_time: float
    expected_time: float
    planned_time: float
    flown_time: float
    wait: float
    tamp_compute: float
    opp_compute: float
    opp_status: str
    feasible: bool
    cost: float
    violations: Mapping[str, float]
    prize: float
    kept_up: bool
    samples: Sequence[Sequence[float]]
    planned_feasible: bool = True
    attempts: Sequence[Mapping[str, Any]] = ()
    samples_lonlat: Sequence[Sequence[float]] | None = None

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["from"], data["to"] = data.pop("start"), data.pop("goal")
        if data["samples_lonlat"] is None:
            del data["samples_lonlat"]
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LegRecord:
        values = dict(data)
        values["start"], values["goal"] = values.pop("from"), values.pop("to")
        return cls(**values)


@dataclasses.dataclass(frozen=True)
class PlanRecord:
    """One TAMP plan: when, from where, why, and the route it chose.

    A re-route because no OPP plan of the next leg kept every limit names the edge it
    closed (``closed``, ``[i, j]``; never flown or planned again in the mission) and the
    plans tried for it (``attempts``, as ``LegRecord.attempts``). ``status`` is TAMP's,
    or ``"reserve"`` when the plan is the fastest known way home (TAMP found no route
    that fits, or the re-routes at this waypoint were spent on routes that do not fit).
    """

    time: float
    node: int
    reason: str
    status: str
    route: Sequence[int]
    expected_time: float
    compute: float
    closed: Sequence[int] | None = None
    attempts: Sequence[Mapping[str, Any]] = ()


@dataclasses.dataclass(frozen=True)
class MissionReport:
    """The outcome of one mission and everything needed to check or replay it."""

    status: str
    note: str
    seed: Any
    tamp: str
    opp: str
    budget: float
    elapsed: float
    legs: tuple[LegRecord, ...]
    plans: tuple[PlanRecord, ...]
    route: tuple[int, ...]
    settings: Mapping[str, Any]
    scenario: Mapping[str, Any]

    @property
    def residual(self) -> float:
        return self.budget - self.elapsed

    @property
    def prize(self) -> float:
        """Sum of the task weights of the flown task edges (each once)."""
        return float(sum(leg.prize for leg in self.legs))

    @property
    def tasks_completed(self) -> int:
        return sum(1 for leg in self.legs if leg.prize > 0)

    @property
    def replans(self) -> int:
        """TAMP plans after the first."""
        return max(len(self.plans) - 1, 0)

    @property
    def compute_time(self) -> float:
        return float(sum(leg.tamp_compute + leg.opp_compute for leg in self.legs))

    @property
    def cost(self) -> float:
        """Eq. 11 with Φ1 = Φ2 = 1 and times relative to the budget:
        ``|T − T_total|/T_total + 1/max(prize, 1) + Σ T_compute / T_total``."""
        return (abs(self.elapsed - self.budget) / self.budget + 1.0 / max(self.prize, 1.0)
                + self.compute_time / self.budget)

    @property
    def feasible(self) -> bool:
        return self.status == "completed" and all(leg.feasible for leg in self.legs)

    def to_dict(self) -> dict[str, Any]:
        return json_safe({
            "status": self.status,
            "note": self.note,
            "seed": self.seed,
            "tamp": self.tamp,
            "opp": self.opp,
            "budget": self.budget,
            "elapsed": self.elapsed,
            "residual": self.residual,
            "prize": self.prize,
            "tasks_completed": self.tasks_completed,
            "replans": self.replans,
            "cost": self.cost,
            "compute_time": self.compute_time,
            "feasible": self.feasible,
            "route": list(self.route),
            "legs": [leg.to_dict() for leg in self.legs],
            "plans": [dataclasses.asdict(plan) for plan in self.plans],
            "settings": dict(self.settings),
            "scenario": dict(self.scenario),
        })

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MissionReport:
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in names}
        values["legs"] = tuple(LegRecord.from_dict(leg) for leg in data["legs"])
        values["plans"] = tuple(PlanRecord(**plan) for plan in data["plans"])
        values["route"] = tuple(data["route"])
        return cls(**values)

    def summary(self) -> str:
        """A readable table of the legs and the totals."""
        lines = [
            f"mission  {self.status}  TAMP {self.tamp}  OPP {self.opp}  seed {self.seed}",
            f"{'leg':>9} {'start':>7} {'expected':>9} {'planned':>8} {'flown':>8} "
            f"{'compute':>8} {'prize':>6}  ok",
        ]
        for leg in self.legs:
            ok = "yes" if leg.feasible else "NO " + ",".join(k for k, v in leg.violations.items() if v)
            if not leg.feasible and leg.planned_feasible:
                ok += " (the true ocean differed from the sensed one)"
            lines.append(
                f"{leg.start:>4}->{leg.goal:<4} {leg.start_time:7.0f} {leg.expected_time:9.0f} "
                f"{leg.planned_time:8.0f} {leg.flown_time:8.0f} {leg.tamp_compute + leg.opp_compute:8.2f} "
                f"{leg.prize:6.1f}  {ok}"
            )
        lines.append(
            f"elapsed {self.elapsed:.0f} s of {self.budget:.0f} s (residual {self.residual:.0f} s), "
            f"prize {self.prize:.1f} from {self.tasks_completed} tasks, {self.replans} re-plans, "
            f"compute {self.compute_time:.2f} s, cost {self.cost:.4f}"
        )
        if self.note:
            lines.append(self.note)
        return "\n".join(lines)

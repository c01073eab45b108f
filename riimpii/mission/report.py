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


def planning_wait(tamp_compute: float, opp_compute: float, previous_flown: float | None,
                  concurrent: bool = False) -> float:
    """Seconds the vehicle waits at a waypoint for its planners before a leg (Eq. 11).

    In turn (``concurrent=False``): TAMP's and OPP's compute, one after the other.
    Concurrently: OPP plans the leg while the vehicle flies the one before
    (``previous_flown`` s; ``None`` for the first leg, planned before departure), so
    only the part of its compute beyond that flight is waited for; TAMP, which re-plans
    on arrival, is always waited for.
    """
    if not concurrent or previous_flown is None:
        return tamp_compute + opp_compute
    return tamp_compute + max(0.0, opp_compute - previous_flown)


REPLAN_KEYS = ("time", "position", "reason", "compute")
"""One in-leg re-plan: the clock ``time`` (s) and ``position`` ``[x, y, z]`` (m) of the
vehicle when it re-planned the rest of the leg, the ``reason`` (what changed in the
sensed ocean, and what the re-plan decided when it did not take a new remainder) and the
planners' ``compute`` time (s). The vehicle flies on while the OPP re-plans, so that time
is neither waited for nor in the leg's ``opp_compute`` (what it waited for at the leg's
first waypoint)."""


@dataclasses.dataclass(frozen=True)
class LegRecord:
    """One flown leg. Times in seconds; ``samples`` are ``[x, y, z, t]`` in the true ocean.

    The vehicle waits ``wait`` seconds at the leg's first waypoint for its planners
    (:func:`planning_wait` of ``tamp_compute`` and ``opp_compute`` when compute time is
    counted, else 0) and any ``hold``, and departs at ``start_time``; ``opp_compute`` includes plans of
    this leg dropped by a re-route. ``kept_up``: ``opp_compute`` is at most the previous
    leg's flown time (always true for the first leg), so OPP planning this leg during the
    previous one would have been ready on arrival.
    ``feasible`` and ``violations`` are the leg flown in the true ocean;
    ``planned_feasible`` is the same path in the ocean as sensed at departure, so a leg
    with ``planned_feasible`` and not ``feasible`` broke a limit only because the ocean
    changed under it. ``attempts`` are the OPP plans tried for the leg, in order
    (:data:`ATTEMPT_KEYS`; one unless the first broke a limit). ``replans``: the in-leg
    re-plans (:data:`REPLAN_KEYS`, ``riimpii.mission.online``), in order; with any, the
    leg's samples, time and violations are those of the whole path flown (each plan up
    to where the next took over), and a leg the vehicle turned back on ends at its first
    waypoint (``goal`` = ``start``), one it stopped on short of ``goal``. ``samples_lonlat``:
    ``[[lon, lat], ...]`` of the samples, for a scenario given in lon/lat (else ``None``,
    and left out of the dict). ``hold``: the part of ``wait`` the vehicle held at the
    waypoint for a scheduled current-map update (``MissionSettings.update_hold``);
    the compute made before the hold is in ``tamp_compute`` and ``opp_compute``.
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
    replans: Sequence[Mapping[str, Any]] = ()
    hold: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["replans"] = [dict(entry) for entry in self.replans]
        data["from"], data["to"] = data.pop("start"), data.pop("goal")
        if data["samples_lonlat"] is None:
            del data["samples_lonlat"]
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LegRecord:
        values = dict(data)
        values["start"], values["goal"] = values.pop("from"), values.pop("to")
        values["replans"] = tuple(dict(entry) for entry in values.get("replans", ()))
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
    def flown_time(self) -> float:
        """Σ of the legs' flown times, s: the mission's time under way (no waiting)."""
        return float(sum(leg.flown_time for leg in self.legs))

    @property
    def charged_compute(self) -> float:
        """Σ T_compute of Eq. 11, s: the planning time the vehicle waits for, leg by leg
        (:func:`planning_wait`, with the mission's ``concurrent_planning`` setting),
        whether or not the clock counted it (``count_compute``)."""
        concurrent = bool(self.settings.get("concurrent_planning", False))
        total, previous = 0.0, None
        for leg in self.legs:
            total += planning_wait(leg.tamp_compute, leg.opp_compute, previous, concurrent)
            previous = leg.flown_time
        return total

    @property
    def kept_up(self) -> int:
        """Legs whose OPP planning took no longer than the leg flown before it (the first
        leg counts as kept up): with ``concurrent_planning`` those left the vehicle no
        OPP time to wait for."""
        return sum(1 for leg in self.legs if leg.kept_up)

    @property
    def cost(self) -> float:
        """C_M of Eq. 11 with Φ1 = Φ2 = 1 and the times divided by T_total:
        ``|Σ T_flown − T_total|/T_total + 1/max(prize, 1) + Σ T_compute/T_total``, with
        ``Σ T_flown`` the time under way (:attr:`flown_time`) and ``Σ T_compute`` the
        planning time waited for (:attr:`charged_compute`), so compute time raises C_M
        whether or not it delayed the legs (docs/model.md)."""
        return (abs(self.flown_time - self.budget) / self.budget + 1.0 / max(self.prize, 1.0)
                + self.charged_compute / self.budget)

    @property
    def paper_cost(self) -> float:
        """C_M on the paper's scale: Eq. 11 as written, the time terms in seconds,
        ``|Σ T_flown − T_total| + 1/max(prize, 1) + Σ T_compute``
        (= T_total · (``cost`` − 1/max(prize, 1)) + 1/max(prize, 1))."""
        return abs(self.flown_time - self.budget) + 1.0 / max(self.prize, 1.0) + self.charged_compute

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

    def without_timings(self) -> dict[str, Any]:
        """:meth:`to_dict` less what the wall clock measures: the compute times (the
        mission's, each plan's, each leg's and each in-leg re-plan's), whether planning
        kept up, and the mission cost that charges them (Eq. 11).

        With ``count_compute`` off, two runs from the same seed give equal results here.
        """
        data = self.to_dict()
        for key in ("compute_time", "cost"):
            data.pop(key)
        for leg in data["legs"]:
            for key in ("tamp_compute", "opp_compute", "kept_up"):
                leg.pop(key)
            for replan in leg.get("replans", ()):
                replan.pop("compute", None)
        for plan in data["plans"]:
            plan.pop("compute")
        return data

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

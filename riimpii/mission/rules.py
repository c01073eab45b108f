"""When the closed-loop mission re-routes: its re-planning rules (paper §3, Eq. 11).

The loop asks its rules (``MissionSettings.replan_rules``, in order) at two moments:

- on **arrival** at a waypoint, before OPP plans the next leg
  (``MissionState.next_leg_time`` is ``None``);
- once OPP has **planned the next leg**, before it is flown (``next_leg_time`` is
  that leg's planned time). A re-route at this moment drops the planned leg; the loop
  asks at most ``riimpii.mission.loop.MAX_REROUTES_PER_NODE`` times at one waypoint,
  then flies the plan if its next leg leaves a way home in time, else the fastest known
  way home. The loop itself also re-routes, whatever the rules, when the next leg would
  leave no way home in time or its edge has no plan that keeps the limits.

Each rule reads a :class:`MissionState` and answers the reason to re-route (a short
text, recorded in the report's ``plans[i].reason``) or ``None``; the first reason
wins. A re-route plans again from the current node over the waypoints not yet
visited, with the remaining time.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable


@dataclasses.dataclass(frozen=True)
class MissionState:
    """What a re-planning rule sees: the clock, the budget and the plan being followed.

    Times in seconds on the mission clock.

    Parameters
    ----------
    clock
        Mission time now (flown time, plus the planners' compute when it is counted).
    budget
        The mission's time budget T_total.
    node
        The waypoint the vehicle is at (``plan[0]``).
    plan
        The rest of the current route, from ``node`` to the end.
    plan_arrivals
        The time the plan expected the vehicle at each node of ``plan`` (one per node):
        ``plan_arrivals[0]`` is when it expected the vehicle here, ``plan_arrivals[-1]``
        at the end.
    replan_threshold
        ``MissionSettings.replan_threshold``: the time the vehicle must gain on the plan
        to re-route.
    map_changed
        The sensed current map changed since the previous arrival (the expected edge
        times have just been re-estimated from it). Only on arrival.
    next_leg_time
        OPP's planned time of the leg to ``plan[1]``; ``None`` on arrival, before it is
        planned.
    """

    clock: float
    budget: float
    node: int
    plan: tuple[int, ...]
    plan_arrivals: tuple[float, ...]
    replan_threshold: float
    map_changed: bool = False
    next_leg_time: float | None = None

    @property
    def remaining(self) -> float:
        """Time left of the budget."""
        return self.budget - self.clock

    @property
    def drift(self) -> float:
        """Spent minus expected time to reach this node: negative when ahead of the plan."""
        return self.clock - self.plan_arrivals[0]

    def expected_rest(self, after: int) -> float:
        """Expected time of the plan from its ``after``-th node to the end."""
        return self.plan_arrivals[-1] - self.plan_arrivals[after]

    @property
    def plan_overrun(self) -> float:
        """How far past the budget the rest of the plan is expected to end (≤ 0: it fits)."""
        return self.clock + self.expected_rest(0) - self.budget

    @property
    def next_leg_overrun(self) -> float | None:
        """How far past the budget the planned next leg, then the rest of the plan, ends
        (≤ 0: it fits); ``None`` before the leg is planned."""
        if self.next_leg_time is None:
            return None
        return self.clock + self.next_leg_time + self.expected_rest(1) - self.budget


@runtime_checkable
class ReplanRule(Protocol):
    """A re-planning trigger: the reason to re-route in ``state``, or ``None``.

    Any callable taking one :class:`MissionState` qualifies (a function, or an instance
    of a class with ``__call__``). It is asked at both moments (module docstring); a
    rule meant for one of them checks ``state.next_leg_time``. Its reason goes into
    the report as it is, so it should say what it saw, with numbers.
    """

    def __call__(self, state: MissionState) -> str | None: ...


@dataclasses.dataclass(frozen=True)
class MapUpdated:
    """Fires on arrival when the sensed current map has changed since the last arrival.

    The expected edge times come from the sensed map, so a new map can make other
    routes faster or the plan too slow: plan again with the new estimates.
    """

    def __call__(self, state: MissionState) -> str | None:
        return "current map updated" if state.map_changed else None


@dataclasses.dataclass(frozen=True)
class AheadOfPlan:
    """Fires on arrival when the vehicle is ahead of the plan by more than ``replan_threshold``.

    The drift is measured since the plan was made (so small gains add up); the time
    gained may buy more tasks. Being late is not a reason by itself: every route that
    fits the smaller remaining time also fitted when the plan was chosen.
    """

    def __call__(self, state: MissionState) -> str | None:
        if state.next_leg_time is not None:
            return None
        drift = state.drift
        return f"drift {drift:+.0f} s" if drift < -state.replan_threshold else None


@dataclasses.dataclass(frozen=True)
class PlanOverruns:
    """Fires on arrival when the rest of the plan is expected to end past the budget.

    The vehicle fell so far behind that the plan no longer fits the remaining time;
    a re-route drops tasks to end on time.
    """

    def __call__(self, state: MissionState) -> str | None:
        if state.next_leg_time is not None:
            return None
        overrun = state.plan_overrun
        if overrun > 0:
            return f"drift {state.drift:+.0f} s, the plan overruns by {overrun:.0f} s"
        return None


@dataclasses.dataclass(frozen=True)
class NextLegOverruns:
    """Fires before a leg is flown when its planned time plus the expected rest of the plan
    ends past the budget, and the plan still has a waypoint to drop.

    OPP's plan of the leg can be slower than the edge's estimate (the coast, the
    obstacles, the current); flying it would leave no time for the rest. A plan that
    goes straight to the end has nothing to drop and is flown as it is.
    """

    def __call__(self, state: MissionState) -> str | None:
        overrun = state.next_leg_overrun
        if overrun is not None and len(state.plan) > 2 and overrun > 0:
            return f"next leg overruns by {overrun:.0f} s"
        return None


DEFAULT_RULES: tuple[ReplanRule, ...] = (MapUpdated(), AheadOfPlan(), PlanOverruns(), NextLegOverruns())
"""The mission's triggers (paper §3): a new current map, time gained, the plan or the next
leg no longer fitting."""

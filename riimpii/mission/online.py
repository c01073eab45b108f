"""The OPP online inside a leg (paper §4.2, Fig. 7b–c): sense, compare, re-plan the rest.

While the vehicle flies a leg, every ``SensingModel.interval`` seconds it reads its
sensors (:mod:`riimpii.mission.sensing`) at the sample of its path it has reached and
asks whether the ocean along the rest of the leg is still the one the leg was planned
in; a current-map update is received when it is issued, so the vehicle also asks at the
first sample of its path in the new map. Three changes trigger a re-plan, checked in
this order: a current-map update took effect since the plan was made; the sonar
detected an obstacle whose predicted disc meets the rest of the path (chord by chord at
the times the vehicle expects to be there, ``ObstacleSet.chord_clearance``); the ADCP
reads a current that differs from the planned one by more than ``current_threshold`` at
a point of the rest within its range.

The remainder is planned from the vehicle's position and time to the leg's goal by the
mission's own leg planner (``_Mission.plan_leg``, the fallback chain included) in the
ocean sensed then, warm-started from the rest of the current plan. It is flown only if
it keeps every limit in the sensed ocean together with its join: the path flown since
its last corner, the join and the remainder are evaluated as one polyline, so the turn
at the join is a corner with the reach it has in the leg flown (docs/physics.md). When the OPP's
remainder fails that only at the join, the same remainder with a control point added
along the vehicle's heading (its spline then leaves the join tangent to the flown path)
is tried. With no safe remainder the vehicle keeps its plan if the rest of it is still
safe. When the ocean changed under the vehicle so that the chord it just flew already
breaks a limit (a map update leaves it near broadside to a current faster than its
sway limit), every way on starts by breaking it: a remainder that keeps every limit
once the vehicle has turned away is flown (its join may break none more than that
chord does or the turn across the current must), else one that breaks no limit more
than that chord or the rest of the plan does (never one that collides), else the rest
of the plan if it collides with nothing; the leg then reports the violation in the
true ocean with ``planned_feasible`` true, and the re-plan's reason says so.
Otherwise the vehicle turns back to the leg's first waypoint if that keeps every limit
(the loop then closes the edge and re-routes), else flies a remainder that keeps every
limit once it has turned away, else it stops where it is and the mission ends
``infeasible``.

In-leg planning time is recorded on each re-plan (its ``compute``), not in the leg's
``opp_compute`` and not on the clock: the vehicle keeps flying while the OPP plans, and
the remainder is taken to start at the sample where the sensors were read.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from riimpii.errors import ProblemError
from riimpii.mission.sensing import sensed_current
from riimpii.models.currents import ScheduledCurrent
from riimpii.models.obstacles import ObstacleSet
from riimpii.problems.trajectory import VIOLATION_TOLERANCE, VIOLATIONS, TrajectoryProblem, turns

if TYPE_CHECKING:
    from riimpii.mission.loop import PlannedLeg, _Mission

LEAD_TURN_RADII = np.array([2.0, 6.0, 20.0])
"""Distances of the heading control point tried when the OPP's remainder turns too
sharply at the join, in turn radii V / ω_max of the vehicle (≈ 7.7 m for REMUS), each at
most half the way to the remainder's goal: the spline then leaves the join along the
flown heading and turns away within that distance."""
JOIN_PADDING = 10.0
"""m around the points of a join check's polyline for its box (control points are not
searched there, so any margin that holds the points will do)."""


class Segment(NamedTuple):
    """One plan flown within a leg: from its start sample to the leg's goal (or the way back).

    ``points`` (n, 3) are its evaluated samples (the same in every ocean: the path's
    geometry), ``true_times`` (n,) the clock times the vehicle is at them in the true
    ocean, ``belief`` (n,) the times since its start the plan expects in the ocean it was
    planned in (``problem``), ``planned_at`` the clock time of the knowledge it was
    planned with.
    """

    problem: TrajectoryProblem
    solution: dict[str, Any]
    points: np.ndarray
    true_times: np.ndarray
    belief: np.ndarray
    planned_at: float


class LegFlight(NamedTuple):
    """A leg as flown: its evaluation in the true ocean, its in-leg re-plans and where it ended.

    ``reached``: the waypoint the vehicle ended at (the leg's goal, or its first waypoint
    when it turned back), ``None`` when it stopped mid-leg (``note`` says why).
    ``segment``: the last plan flown.
    """

    evaluation: dict[str, Any]
    replans: list[dict[str, Any]]
    reached: int | None
    segment: Segment
    note: str = ""


def fly_leg(mission: _Mission, leg: PlannedLeg, goal: int, depart: float) -> LegFlight:
    """Fly ``leg`` (OPP's plan from the mission's node to ``goal``) departing at ``depart``, s.

    Without anything that could trigger a re-plan (no obstacle left to detect, no map
    update before the leg's end, no forecast to differ from the truth) the leg is flown
    as planned and evaluated exactly as a plan is; otherwise the flown path is the
    polyline of the samples flown plan by plan, evaluated in the true ocean from the
    leg's first waypoint at ``depart``.
    """
    scenario = mission.scenario
    start = mission.node
    true_problem = dataclasses.replace(leg.problem, current=scenario.true_current, start_time=depart,
                                       obstacles=scenario.obstacles)
    flown = true_problem.evaluate(leg.solution, state=False)
    arrival = depart + flown["time"]
    quiet = (scenario.forecast is None and not mission.undetected()
             and not any(leg.problem.start_time < t <= arrival for t in scenario.update_times))
    if quiet:
        samples = np.asarray(flown["samples"])
        return LegFlight(flown, [], goal, Segment(leg.problem, dict(leg.solution), samples[:, :3],
                                             samples[:, 3], np.zeros(0), leg.problem.start_time))
    segment = _segment(leg.problem, dict(leg.solution), flown, leg.problem.start_time)
    interval = scenario.sensing.interval
    flown_points: list[np.ndarray] = []  # the points flown before the current segment
    flown_times: list[np.ndarray] = []  # and their times
    replans: list[dict[str, Any]] = []
    reached, note = goal, ""
    tick = depart + interval
    updates = [t for t in scenario.update_times if t > depart]
    while min([tick, *updates[:1]]) < segment.true_times[-1]:
        if updates and updates[0] <= tick:  # the new map is received when it is issued
            k = int(np.searchsorted(segment.true_times, updates.pop(0), side="left"))
        else:
            k = int(np.searchsorted(segment.true_times, tick, side="right")) - 1
            tick += interval
        if not 0 < k < len(segment.true_times) - 1:  # not yet away from, or already at, its end
            continue
        position, now = segment.points[k], float(segment.true_times[k])
        reason = trigger(mission, segment, k, mission.sense(position, now))
        if reason is None:
            continue
        started = time.perf_counter()
        target, remainder, what = _next_segment(mission, segment, k, reached, start, flown_points,
                                                flown_times)
        replans.append({"time": now, "position": position.tolist(), "reason": reason + what,
                        "compute": time.perf_counter() - started})
        if remainder is segment:  # kept: it is the plan in what the vehicle knows now
            segment = segment._replace(problem=dataclasses.replace(segment.problem, current=current_at(
                mission, position, now)), planned_at=now)
            continue
        flown_points.append(segment.points[:k])
        flown_times.append(segment.true_times[:k])
        if remainder is None:
            reached, note = None, (f"at ({position[0]:.0f}, {position[1]:.0f}) on the leg {start}-{goal} "
                                   f"(t = {now:.0f} s): {reason}{what}")
            segment = segment._replace(points=segment.points[k:k + 1], true_times=segment.true_times[k:k + 1])
            break
        segment, reached = remainder, target
    mission.sense(segment.points[-1], float(segment.true_times[-1]))
    if not flown_points:  # the path flown is the one planned at departure
        return LegFlight(flown, replans, reached, segment, note)
    path = np.vstack([*flown_points, segment.points])
    evaluation = _polyline(mission, path, scenario.true_current, scenario.obstacles, depart).evaluate(
        {"waypoints": path[1:-1]}, state=False)
    return LegFlight(evaluation, replans, reached, segment, note)


def trigger(mission: _Mission, segment: Segment, k: int, detected: list[int]) -> str | None:
    """Why the rest of ``segment`` from its sample ``k`` must be re-planned, or ``None``.

    ``detected``: the obstacles the sonar detected just now for the first time.
    """
    scenario = mission.scenario
    now = float(segment.true_times[k])
    for update in scenario.update_times:
        if segment.planned_at < update <= now:
            return f"current map update at t = {update:.0f} s"
    rest = segment.points[k:]
    times = now + segment.belief[k:] - segment.belief[k]
    for index in detected:
        obstacle = ObstacleSet((scenario.obstacles.obstacles[index],))
        clearance = obstacle.chord_clearance(rest[:-1], rest[1:], times[:-1], times[1:])
        if len(clearance) and float(clearance.min()) < 0:
            gap = float(obstacle.clearance(rest[:1], now)[0])
            return f"obstacle {index} detected {gap:.0f} m away meets the rest of the leg"
    near = np.linalg.norm(rest[:, :2] - rest[0, :2], axis=-1) <= scenario.sensing.adcp_range
    xy, depth = rest[near, :2], rest[near, 2]
    measured = scenario.true_current.velocity_at(xy, now, depth)  # the ADCP reads the current now
    planned = segment.problem.current.velocity_at(xy, now, depth)
    difference = float(np.linalg.norm(measured - planned, axis=-1).max(initial=0.0))
    if difference > scenario.sensing.current_threshold:
        return f"the ADCP current differs from the planned one by {difference:.2f} m/s"
    return None


def _next_segment(mission: _Mission, segment: Segment, k: int, goal: int, start: int,
                  flown_points: list[np.ndarray], flown_times: list[np.ndarray],
                  ) -> tuple[int | None, Segment | None, str]:
    """What the vehicle flies from ``segment``'s sample ``k`` on: (its target waypoint,
    the segment, what the re-plan decided). ``segment`` itself when its rest is kept,
    ``None`` when the vehicle stops.

    In order: a remainder to ``goal`` that keeps every limit with its join; the rest of
    the plan, if it does; a way back to ``start`` that keeps every limit, unless the
    chord just flown already breaks one in the ocean sensed now (then every way on or
    back starts by breaking it). When none of these exists the ocean changed under the
    vehicle so that no way keeps every limit: a remainder that keeps every limit itself
    and whose join breaks none more than that chord does or the turn away must (the
    turn may sweep the sway up to ‖c‖ − the limit, :func:`_turn_allowance`). When the
    chord breaks a limit, then: a remainder that breaks no limit more than that chord or
    the rest of the plan does (never one that collides); else the rest of the plan if it
    collides with nothing. Else the vehicle stops.
    """
    now = float(segment.true_times[k])
    current = current_at(mission, segment.points[k], now)
    join = _since_last_sample(mission, segment, k, current)
    flown = np.vstack([*flown_points, segment.points[:k + 1]])
    lead = _lead_in(flown, np.concatenate([*flown_times, segment.true_times[:k + 1]]))
    strict = dict.fromkeys(VIOLATIONS, 0.0)
    ahead = _candidates(mission, segment, k, goal, current, segment.points[k:])
    chosen = _pick(mission, segment, k, lead, join, ahead, strict, strict)
    if chosen is not None:
        return goal, chosen, ""
    rest = _joined(mission, lead, segment.points[k:], join)
    if rest is not None and _within(rest, strict):
        return goal, segment, "; no remainder kept the limits, the rest of the plan still does"
    allowed = _allowance(mission, segment, k, current)  # the heading flown now, in the ocean now
    breaking = allowed is not None and any(allowed.values())
    if not breaking:  # with a chord that breaks a limit no way back keeps them all either
        behind = _pick(mission, segment, k, lead, join,
                       _candidates(mission, segment, k, start, current, flown[::-1]), strict, strict)
        if behind is not None:
            return start, behind, f"; no safe way on: turning back to waypoint {start}"
    changed = ("; the ocean sensed now makes the vehicle break a limit already: " if breaking else
               "; no way on or back keeps every limit in the ocean sensed now: ")
    if allowed is not None:
        chosen = _pick(mission, segment, k, lead, join, ahead, strict, allowed, turn=True)
        if chosen is not None:
            return goal, chosen, changed + "the remainder flown keeps every limit after its turn away"
    if breaking and rest is not None:
        bound = {name: 0.0 if name == "collision" else max(allowed[name], rest[name]) for name in VIOLATIONS}
        chosen = _pick(mission, segment, k, lead, join, ahead, bound, bound, turn=True)
        if chosen is not None:
            return goal, chosen, changed + "the remainder flown breaks none more than it does"
        if rest["collision"] == 0:
            return goal, segment, changed + "no remainder breaks less, the rest of the plan is kept"
    return None, None, "; no safe way on or back: the vehicle stops"


def _since_last_sample(mission: _Mission, segment: Segment, k: int, current: Any) -> Any:
    """The ocean the join at ``segment``'s sample ``k`` is checked in: ``current`` (what
    the vehicle knows now), with the map that was in effect before a map update that
    took effect since the sample before (without a forecast both maps are the truth of
    their times, so the chord flown across the update is checked as it was flown)."""
    scenario = mission.scenario
    before, now = float(segment.true_times[k - 1]), float(segment.true_times[k])
    updates = [t for t in scenario.update_times if before < t <= now]
    if scenario.forecast is not None or not updates:
        return current
    return ScheduledCurrent(fields=(scenario.sensed_current(before), current), times=(before, updates[-1]))


def current_at(mission: _Mission, position: np.ndarray, now: float) -> Any:
    """The current the vehicle knows at ``position`` and time ``now`` (s): the map sensed
    then, with the ADCP's reading of the truth within its range over a forecast."""
    scenario = mission.scenario
    return sensed_current(scenario.sensed_current(now), scenario.true_current, position,
                          scenario.sensing, scenario.forecast is None)


class _Candidate(NamedTuple):
    """A remainder tried by an in-leg re-plan: its problem, solution and evaluation there."""

    problem: TrajectoryProblem
    solution: dict[str, Any]
    evaluation: dict[str, Any]


def _candidates(mission: _Mission, segment: Segment, k: int, target: int, current: Any,
                reference: np.ndarray) -> list[_Candidate]:
    """The remainders from ``segment``'s sample ``k`` to waypoint ``target`` in ``current``
    and the obstacles known now: the OPP's plan warm-started from ``reference`` (n, 3),
    and the same control points with one more placed along the flown heading first
    (``LEAD_TURN_RADII``), so that the spline leaves the join tangent to the path flown.
    Empty when the problem cannot be posed (the vehicle is inside a known disc).
    """
    now = float(segment.true_times[k])
    position = segment.points[k]
    try:
        problem = mission.leg_problem(target, current, start=position, start_time=now, reference=reference)
    except ProblemError:
        return []
    planned = mission.plan_leg(target, None, problem=problem, reference=reference)
    solutions = [dict(planned.solution)]
    points = planned.solution.get("control_points")
    heading = position - segment.points[k - 1]
    if points is not None and np.linalg.norm(heading) > 0:
        points = np.asarray(points, dtype=float)
        heading = heading / np.linalg.norm(heading)
        vehicle = mission.scenario.vehicle
        radius = vehicle.speed / vehicle.max_yaw_rate
        room = 0.5 * float(np.linalg.norm(problem.goal - position))
        for step in (float(np.linalg.norm(points[0] - position)), *(LEAD_TURN_RADII * radius)):
            lead = np.clip(position + min(step, room) * heading, problem.bounds_low, problem.bounds_high)
            solutions.append({"control_points": np.vstack([lead, points]).tolist()})
    return [_Candidate(problem, solution, problem.evaluate(solution, state=False)) for solution in solutions]


def _pick(mission: _Mission, segment: Segment, k: int, lead: tuple[np.ndarray, float], join: Any,
          candidates: list[_Candidate],
          own: dict[str, float], joined: dict[str, float], turn: bool = False) -> Segment | None:
    """The first of ``candidates`` that breaks no limit more than ``own`` allows (each
    violation's excess) and, after the path flown into it (``lead``), no more than
    ``joined`` allows (:func:`_joined`, in ``join``: the ocean of the last chord flown and on), as a
    segment; ``turn``: the join's sway may also reach what the turn away from the flown
    heading sweeps (:func:`_turn_allowance`)."""
    now = float(segment.true_times[k])
    scenario = mission.scenario
    for candidate in candidates:
        if not _within(candidate.evaluation["violations"], own):
            continue
        samples = np.asarray(candidate.evaluation["samples"])
        together = _joined(mission, lead, samples[:, :3], join)
        allowed = joined
        if turn:
            sweep = _turn_allowance(mission, np.vstack([segment.points[k - 1:k + 1], samples[1:2, :3]]),
                                    (float(segment.true_times[k - 1]), now), join)
            allowed = {**joined, "sway": max(joined["sway"], sweep)}
        if together is None or not _within(together, allowed):
            continue
        truth = dataclasses.replace(candidate.problem, current=scenario.true_current,
                                    obstacles=scenario.obstacles)
        flown = truth.evaluate(candidate.solution, state=False)
        return _segment(candidate.problem, candidate.solution, flown, now, candidate.evaluation)
    return None


def _within(violations: dict[str, float], allowed: dict[str, float]) -> bool:
    return all(value <= allowed[name] + VIOLATION_TOLERANCE for name, value in violations.items())


def _allowance(mission: _Mission, segment: Segment, k: int, current: Any) -> dict[str, float] | None:
    """What the chord of ``segment`` flown last (to its sample ``k``) breaks in ``current``
    (each violation's excess; ``None`` when it cannot be posed), collision never allowed."""
    path = segment.points[k - 1:k + 1]
    try:
        flown = _polyline(mission, path, current, mission.known_obstacles(),
                          float(segment.true_times[k - 1])).evaluate({"waypoints": []}, state=False)
    except ProblemError:
        return None
    return {**flown["violations"], "collision": 0.0}


def _turn_allowance(mission: _Mission, points: np.ndarray, times: tuple[float, float], current: Any) -> float:
    """The sway excess (m/s) a turn through ``points`` (the join's chords) may sweep in
    ``current`` over ``times`` (s, the last chord flown): ‖c‖ − max_sway at its points,
    the largest. A vehicle near broadside to a current faster than its sway limit sweeps
    its heading across the current to reach any remainder on the far side
    (docs/physics.md)."""
    speed = max(float(np.linalg.norm(current.velocity_at(points[:, :2], at, points[:, 2]), axis=-1).max())
                for at in times)
    return max(speed - mission.scenario.vehicle.max_sway, 0.0)


def _lead_in(flown: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, float]:
    """The flown path (n, 3) into the join at its last point, from the point before its
    last corner (docs/physics.md, Turns), and the time it was there (s): flown with the
    remainder as one polyline, the join's corner has the reach it has in the leg flown
    (half of the segment back to that corner; all of it when the leg flew straight).
    ``times`` (n,) are the flown points' times."""
    moved = np.flatnonzero(np.concatenate([[True], np.any(np.diff(flown[:, :2], axis=0) != 0, axis=1)]))
    delta = np.diff(flown[moved, :2], axis=0)  # the chords that move horizontally
    unit = delta / np.linalg.norm(delta, axis=1)[:, None]
    cross = unit[:-1, 0] * unit[1:, 1] - unit[:-1, 1] * unit[1:, 0]
    dot = np.einsum("nk,nk->n", unit[:-1], unit[1:])
    corners = np.flatnonzero(turns(cross, dot)) + 1
    first = int(moved[corners[-1] - 1]) if len(corners) else 0
    return flown[first:], float(times[first])


def _joined(mission: _Mission, lead: tuple[np.ndarray, float], rest: np.ndarray,
            current: Any) -> dict[str, float] | None:
    """The violations of the flown path ``lead`` into the join (:func:`_lead_in`) and then
    ``rest`` (n, 3, from the join), flown as one polyline in ``current`` and the obstacles
    known now (the join's turn is a corner flown at the yaw-rate limit); ``None`` when it
    cannot be posed."""
    points, start_time = lead
    path = np.vstack([points[:-1], rest])
    try:
        problem = _polyline(mission, path, current, mission.known_obstacles(), start_time)
    except ProblemError:
        return None
    return problem.evaluate({"waypoints": path[1:-1]}, state=False)["violations"]


def _polyline(mission: _Mission, path: np.ndarray, current: Any, obstacles: ObstacleSet,
              start_time: float) -> TrajectoryProblem:
    """The problem of flying ``path`` (n, 3) from its first point at ``start_time`` to its last."""
    scenario = mission.scenario
    vehicle = scenario.vehicle
    xmin, ymin, xmax, ymax = scenario.window.bounds
    low = np.maximum(path[:, :2].min(axis=0) - JOIN_PADDING, [xmin, ymin])
    high = np.minimum(path[:, :2].max(axis=0) + JOIN_PADDING, [xmax, ymax])
    return TrajectoryProblem(
        start=path[0], goal=path[-1], vehicle=vehicle, current=current, land=scenario.land,
        obstacles=obstacles, start_time=start_time, n_control=1,
        bounds={"low": [*low, vehicle.min_depth], "high": [*high, vehicle.max_depth]},
        name="flown-path")


def _segment(problem: TrajectoryProblem, solution: dict[str, Any], flown: dict[str, Any],
             planned_at: float, planned: dict[str, Any] | None = None) -> Segment:
    """The segment of ``solution`` flown in the true ocean (``flown``, its evaluation);
    ``planned``: its evaluation in ``problem`` (evaluated here when not given)."""
    samples = np.asarray(flown["samples"])
    planned = problem.evaluate(solution, state=False) if planned is None else planned
    belief = np.asarray(planned["samples"])[:, 3]
    return Segment(problem, solution, samples[:, :3], samples[:, 3], belief - belief[0], planned_at)

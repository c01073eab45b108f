"""The closed-loop R^II MP^II mission (paper §3, Fig. 2, Eq. 11).

A simulated clock. TAMP plans a route on the waypoint graph with the expected edge
times; OPP plans each leg in the ocean as sensed when the leg starts (the current map
in effect then, the obstacles' predicted discs), warm-started from the previous leg's
plan; the vehicle flies the leg through the true ocean (the current map may update
mid-leg) and the clock advances by the flown time. Every flown or planned leg time
replaces the estimate of its edge, and the mission re-routes from the current node
with the remaining time (Eq. 11) when one of its re-planning rules
(:mod:`riimpii.mission.rules`) gives a reason: by default, the current map has
changed, the vehicle is ahead of the plan, or the rest of the plan or the next planned
leg no longer fits; a re-route starts from the rest of the plan (warm start) with a
small budget.

Guarantees: the flown route is elementary (TAMP re-plans over the waypoints not yet
visited); with the default rules, before a leg is flown, its planned time plus the
expected time of the rest of the route fits the remaining budget, or the mission heads
straight for the end.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import itertools
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from riimpii.api import solve
from riimpii.backend import Backend
from riimpii.errors import OptionError
from riimpii.mission.report import LegRecord, MissionReport, PlanRecord
from riimpii.mission.rules import DEFAULT_RULES, MissionState, ReplanRule
from riimpii.mission.scenario import MissionScenario
from riimpii.models.currents import CurrentField
from riimpii.models.kinematics import ground_speed
from riimpii.options import resolve_options
from riimpii.problems.route import RouteProblem
from riimpii.problems.trajectory import MAX_CONTROL_POINTS, TrajectoryProblem
from riimpii.registry import backends, get_backend
from riimpii.validation import finite_number, integer, mapping, non_negative

TAMP_PREFERENCE = ("ga", "greedy")
OPP_PREFERENCE = ("de", "straight")
EDGE_SAMPLES = 16
"""Points per edge when estimating straight-line times through the sensed current."""
MAX_REROUTES_PER_NODE = 5
"""Re-routes tried at one node before the vehicle flies the plan it has."""
REPLAN_ITER = 20
"""Default generations of a warm-started re-route (MissionSettings.replan_iter)."""
UNREACHABLE_FACTOR = 100.0
"""An edge whose straight line meets a current stronger than the vehicle is estimated
at this many budgets (finite, so TAMP never picks it while anything else fits)."""
SOLVE_KEYWORDS = ("time_limit", "callback")
"""``solve()``'s own keywords that a planner's options may carry beside its backend options."""
MISSION_KEYWORDS = {"tamp_options": ("seed",), "opp_options": ("seed", "warm_start")}
"""What the mission passes to each planner itself, so its options may not."""


def default_backend(preference: tuple[str, ...]) -> str:
    """The first registered backend of ``preference`` (metaheuristics when installed)."""
    registry = backends()
    return next(name for name in preference if name in registry)


@dataclasses.dataclass(frozen=True)
class MissionSettings:
    """How the mission plans and accounts.

    Parameters
    ----------
    tamp, opp
        Route and trajectory backends (``None``: ``ga`` and ``de`` when registered,
        else the ``greedy`` and ``straight`` baselines).
    tamp_options, opp_options
        Their options.
    replan_threshold
        Time (s) the vehicle must gain on the plan to trigger a re-route (being late
        triggers one only when the plan no longer fits).
    time_margin
        Factor on straight-line edge estimates, for the detours that coast and
        obstacles force (≥ 1).
    n_control
        B-spline control points per leg.
    leg_padding
        Margin of a leg's search box around its two waypoints, metres (the box is at
        least this and half the leg's length, clipped to the map).
    count_compute
        Add the planners' compute time to the clock (Eq. 11). Off makes a mission
        exactly reproducible from its seed; on is the paper's accounting.
    replan_iter
        Iterations (the backend's ``iteration_option``: ``max_iter``, generations, for
        the metaheuristics) of a re-route, which starts from the rest of the current
        plan (``warm_start``), for TAMP backends that declare an iteration option and
        take warm starts; the first plan keeps the backend's own budget
        (``tamp_options`` or its default). ``None``: re-routes get that budget too.
        Chosen by measurement (``benchmarks/mission.py --compare``,
        docs/tutorials/mission.md).
    replan_rules
        When to re-route (:mod:`riimpii.mission.rules`): asked in order on arrival at
        each waypoint and before each leg is flown; the first reason wins and is
        recorded with the new plan.

    Notes
    -----
    Every field is checked when the settings are built (:class:`~riimpii.errors.OptionError`
    naming the field; an unknown, uninstalled or wrong-kind backend raises the
    :func:`~riimpii.registry.get_backend` error, as ``solve`` does).
    """

    tamp: str | None = None
    opp: str | None = None
    tamp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    opp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    replan_threshold: float = 60.0
    time_margin: float = 1.15
    n_control: int = 6
    leg_padding: float = 1000.0
    count_compute: bool = True
    replan_iter: int | None = REPLAN_ITER
    replan_rules: tuple[ReplanRule, ...] = DEFAULT_RULES

    def __post_init__(self) -> None:
        def set_(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        tamp = _backend("tamp", self.tamp, "route", TAMP_PREFERENCE)
        opp = _backend("opp", self.opp, "trajectory", OPP_PREFERENCE)
        _check_options("tamp_options", self.tamp_options, tamp)
        _check_options("opp_options", self.opp_options, opp)
        set_("replan_threshold", non_negative(self.replan_threshold, "replan_threshold", OptionError))
        set_("time_margin", finite_number(self.time_margin, "time_margin", OptionError))
        if self.time_margin < 1:
            raise OptionError(f"time_margin: must be >= 1, got {self.time_margin:g}")
        set_("n_control", integer(self.n_control, "n_control", OptionError))
        if not 1 <= self.n_control <= MAX_CONTROL_POINTS:
            raise OptionError(f"n_control: must be in [1, {MAX_CONTROL_POINTS}], got {self.n_control}")
        set_("leg_padding", non_negative(self.leg_padding, "leg_padding", OptionError))
        if not isinstance(self.count_compute, bool):
            raise OptionError(f"count_compute: expected true or false, got {self.count_compute!r}")
        if self.replan_iter is not None:
            set_("replan_iter", integer(self.replan_iter, "replan_iter", OptionError))
            if self.replan_iter < 1:
                raise OptionError(f"replan_iter: must be >= 1 or None, got {self.replan_iter}")
        set_("replan_rules", _check_rules(self.replan_rules))

    def resolved(self) -> MissionSettings:
        """These settings with the default backends in place of ``None``."""
        return dataclasses.replace(
            self, tamp=default_backend(TAMP_PREFERENCE) if self.tamp is None else self.tamp,
            opp=default_backend(OPP_PREFERENCE) if self.opp is None else self.opp)

    def to_dict(self) -> dict[str, Any]:
        """The settings as data, as a report records them: every field but ``replan_rules``.

        Rules are code, not data (a report's plans say which reason each re-route had);
        ``MissionSettings(**data)`` rebuilds the settings with the default rules.
        """
        return {field.name: copy.deepcopy(getattr(self, field.name))
                for field in dataclasses.fields(self) if field.name != "replan_rules"}


def _backend(field: str, name: Any, kind: str, preference: tuple[str, ...]) -> Backend:
    """The ``kind`` backend ``name`` names (``None``: the first of ``preference``).

    An unknown, uninstalled or wrong-kind name raises the registry's error, as ``solve`` does.
    """
    if name is None:
        name = default_backend(preference)
    elif not isinstance(name, str):
        raise OptionError(f"{field}: expected a backend name, got {name!r}")
    return get_backend(name, kind)


def _check_options(field: str, options: Any, backend: Backend) -> None:
    """``options`` are ``backend``'s (checked as ``solve`` checks them) or ``solve()``'s own keywords."""
    mapping(options, field, OptionError)
    for key in options:
        if not isinstance(key, str):
            raise OptionError(f"{field}: option names must be strings, got {key!r}")
        if key in MISSION_KEYWORDS[field]:
            raise OptionError(f"{field}.{key}: the mission sets it itself")
    given = {key: value for key, value in options.items() if key not in SOLVE_KEYWORDS}
    try:
        resolve_options(backend.Options, given, backend.name)
    except OptionError as error:
        raise OptionError(f"{field}.{error}") from None


def _check_rules(rules: Any) -> tuple[ReplanRule, ...]:
    """``rules`` as a tuple, each a :class:`~riimpii.mission.rules.ReplanRule` instance."""
    if isinstance(rules, (str, bytes, Mapping)) or not isinstance(rules, Sequence):
        raise OptionError(f"replan_rules: expected a sequence of rules, got {rules!r}")
    for index, rule in enumerate(rules):
        field = f"replan_rules[{index}]"
        if isinstance(rule, type):
            raise OptionError(f"{field}: got the class {rule.__name__}; pass an instance of it")
        if not isinstance(rule, ReplanRule) or not _takes_one_argument(rule):
            raise OptionError(f"{field}: expected a ReplanRule (a callable taking a MissionState), "
                              f"got {rule!r}")
    return tuple(rules)


def _takes_one_argument(function: Callable[..., Any]) -> bool:
    try:
        inspect.signature(function).bind(None)
    except TypeError:
        return False
    except ValueError:  # no signature to read (some builtins): trust the protocol
        pass
    return True


def expected_times(scenario: MissionScenario, current: CurrentField, at: float) -> np.ndarray:
    """(k, k) straight-line times between waypoints through ``current`` at time ``at``, s.

    Each edge is flown as one chord per sample with the ground-speed rule (the same
    rule as the evaluator); edges the current makes impossible get a large finite time.
    """
    points = scenario.waypoints
    speed = scenario.vehicle.speed
    delta = points[None, :, :] - points[:, None, :]
    length = np.linalg.norm(delta, axis=-1)
    tangent = np.divide(delta, length[..., None], out=np.zeros_like(delta), where=length[..., None] > 0)
    fractions = (np.arange(EDGE_SAMPLES) + 0.5) / EDGE_SAMPLES
    samples = points[:, None, None, :2] + fractions[None, None, :, None] * delta[:, :, None, :2]
    flow = current.velocity(samples, at)
    flow3 = np.concatenate([flow, np.zeros((*flow.shape[:-1], 1))], axis=-1)
    s = ground_speed(np.broadcast_to(tangent[:, :, None, :], flow3.shape), flow3, speed)
    chord = length / EDGE_SAMPLES
    with np.errstate(divide="ignore", invalid="ignore"):
        times = np.where(np.isfinite(s), chord[..., None] / s, np.inf).sum(axis=-1)
    times = np.where(np.isfinite(times), times, UNREACHABLE_FACTOR * scenario.budget)
    np.fill_diagonal(times, 0.0)
    return times


class PlannedLeg(NamedTuple):
    """OPP's plan of the next leg: its problem, solution, planned time (s) and compute (s)."""

    problem: TrajectoryProblem
    solution: Mapping[str, Any]
    time: float
    compute: float
    status: str


class _Mission:
    """The state of one running mission (one instance per run)."""

    def __init__(self, scenario: MissionScenario, settings: MissionSettings,
                 seed: np.random.SeedSequence, progress: Callable[[str], None] | None):
        self.scenario = scenario
        self.settings = settings
        self.seeds = seed
        self.progress = progress or (lambda message: None)
        self.clock = 0.0
        self.node = scenario.start
        self.visited = [scenario.start]
        self.estimates = settings.time_margin * expected_times(
            scenario, scenario.sensed_current(0.0), 0.0)
        self.tasks = {(min(int(i), int(j)), max(int(i), int(j))): float(w) for i, j, w in scenario.tasks}
        self.plan: list[int] = []
        self.plan_arrivals: list[float] = []
        self.plans: list[PlanRecord] = []
        self.legs: list[LegRecord] = []
        self.previous_leg: tuple[TrajectoryProblem, np.ndarray] | None = None
        self.sensed_map = sum(1 for t in scenario.update_times if t <= 0.0)

    def next_seed(self) -> np.random.SeedSequence:
        return self.seeds.spawn(1)[0]

    # -- TAMP ---------------------------------------------------------------------------

    def route(self, reason: str) -> float:
        """Re-route from the current node over the unvisited waypoints; returns compute s."""
        scenario = self.scenario
        others = [n for n in range(len(scenario.waypoints)) if n not in self.visited and n != scenario.end]
        nodes = [self.node, *others] if self.node != scenario.end else [self.node]
        if scenario.end not in nodes:
            nodes.append(scenario.end)
        index = np.array(nodes)
        local = {node: i for i, node in enumerate(nodes)}
        prizes = [[local[i], local[j], w] for (i, j), w in self.tasks.items() if i in local and j in local]
        remaining = scenario.budget - self.clock
        started = time.perf_counter()
        route = [self.node, scenario.end]
        status = "infeasible"
        if remaining > 0:
            problem = RouteProblem(
                nodes=scenario.waypoints[index], start=0, end=local[scenario.end], budget=remaining,
                travel_time=self.estimates[np.ix_(index, index)], edge_prize=prizes or None,
                name="mission-reroute",
            )
            result = solve(problem, self.settings.tamp, seed=self.next_seed(), **self.route_options(local))
            status = result.status
            if result.solution is not None and result.evaluation["feasible"]:
                route = [int(index[i]) for i in result.solution["route"]]
        compute = time.perf_counter() - started
        arrivals = [self.clock]
        for a, b in itertools.pairwise(route):
            arrivals.append(arrivals[-1] + self.estimates[a, b])
        self.plan, self.plan_arrivals = route, arrivals
        self.plans.append(PlanRecord(time=self.clock, node=self.node, reason=reason, status=status,
                                     route=route, expected_time=arrivals[-1] - self.clock,
                                     compute=compute))
        self.progress(f"t={self.clock:7.0f} s  route from {self.node} ({reason}): {route}")
        return compute

    def route_options(self, local: Mapping[int, int]) -> dict[str, Any]:
        """TAMP's options; a re-route starts from the rest of the plan and runs ``replan_iter``.

        The warm start puts the current plan in the population, so with an elitist
        backend a re-route returns a route at least as good as continuing the plan
        (when the plan still fits), and needs far fewer iterations than a cold solve.
        The plan goes in alone (the backend's ``warm_start_alone_options``, unless
        ``tamp_options`` sets them; the metaheuristics' default seeds a fifth of the
        population with it and its copies): the rest of the population stays diverse,
        which measured more prize (``benchmarks/mission.py --compare``). The iteration
        budget is the backend's declared ``iteration_option``.
        """
        options = dict(self.settings.tamp_options)
        tamp = get_backend(self.settings.tamp, "route")
        if not self.plan or not tamp.capabilities.supports_warm_start:
            return options
        options["warm_start"] = {"route": [local[node] for node in self.plan]}
        for name, value in tamp.warm_start_alone_options.items():
            options.setdefault(name, value)
        if self.settings.replan_iter is not None and tamp.iteration_option is not None:
            options[tamp.iteration_option] = self.settings.replan_iter
        return options

    # -- OPP ----------------------------------------------------------------------------

    def leg_problem(self, goal: int, current: CurrentField) -> TrajectoryProblem:
        scenario = self.scenario
        a, b = scenario.waypoints[self.node], scenario.waypoints[goal]
        pad = max(self.settings.leg_padding, 0.5 * float(np.linalg.norm(b[:2] - a[:2])))
        xmin, ymin, xmax, ymax = scenario.window.bounds
        low = np.maximum(np.minimum(a[:2], b[:2]) - pad, [xmin, ymin])
        high = np.minimum(np.maximum(a[:2], b[:2]) + pad, [xmax, ymax])
        vehicle = scenario.vehicle
        return TrajectoryProblem(
            start=a, goal=b, vehicle=vehicle, current=current, land=scenario.land,
            obstacles=scenario.obstacles, n_control=self.settings.n_control, start_time=self.clock,
            bounds={"low": [*low, vehicle.min_depth], "high": [*high, vehicle.max_depth]},
            name=f"leg-{self.node}-{goal}",
        )

    def warm_start(self, problem: TrajectoryProblem, earlier: PlannedLeg | None) -> dict[str, Any] | None:
        """The ``earlier`` plan of this very leg, else the previous leg's control points
        carried into this leg's frame (§4.2)."""
        opp = get_backend(self.settings.opp, "trajectory")
        if not opp.capabilities.supports_warm_start:
            return None
        if earlier is not None:
            return dict(earlier.solution)
        if self.previous_leg is None:
            return None
        before, points = self.previous_leg
        moved = _transfer(points, before.start, before.goal, problem.start, problem.goal)
        return {"control_points": np.clip(moved, problem.bounds_low, problem.bounds_high).tolist()}

    def plan_leg(self, goal: int, earlier: PlannedLeg | None) -> PlannedLeg:
        """OPP's plan of the leg to ``goal``; ``earlier``: a plan of it dropped by a re-route.

        While the vehicle waits at a waypoint its clock and sensed ocean stay as they
        are, so a re-route that keeps the next goal asks for the same leg again: a
        stochastic backend tries again from the earlier plan (an elitist one can only
        improve on it), a deterministic one would repeat it, so it is kept.
        """
        opp = get_backend(self.settings.opp, "trajectory")
        if earlier is not None and not opp.capabilities.is_stochastic:
            return earlier._replace(compute=0.0)
        problem = self.leg_problem(goal, self.scenario.sensed_current(self.clock))
        started = time.perf_counter()
        result = solve(problem, self.settings.opp, seed=self.next_seed(),
                       warm_start=self.warm_start(problem, earlier), **self.settings.opp_options)
        compute = time.perf_counter() - started
        if result.solution is None:
            solution = {"control_points": problem.straight_control_points().tolist()}
            evaluation = problem.evaluate(solution)
        else:
            solution, evaluation = result.solution, result.evaluation  # solve() evaluated it
        return PlannedLeg(problem, solution, evaluation["time"], compute, result.status)

    # -- the loop -----------------------------------------------------------------------

    def run(self) -> MissionReport:
        scenario = self.scenario
        tamp_compute = self.route("start")
        if self.plan_arrivals[-1] > scenario.budget:
            return self.report("infeasible", note="the expected time to the end exceeds the budget")
        reroutes_here, opp_compute = 0, 0.0
        planned: dict[int, PlannedLeg] = {}  # legs planned at this node, by goal
        while len(self.plan) > 1:
            goal = self.plan[1]
            leg = planned[goal] = self.plan_leg(goal, planned.get(goal))
            opp_compute += leg.compute  # a dropped plan's compute time is charged too
            self.estimates[self.node, goal] = leg.time
            reason = None if reroutes_here >= MAX_REROUTES_PER_NODE else self.replan_reason(leg.time)
            if reason is not None:
                reroutes_here += 1
                tamp_compute += self.route(reason)
                continue
            self.fly(leg, tamp_compute, opp_compute)
            tamp_compute, reroutes_here, opp_compute, planned = 0.0, 0, 0.0, {}
            if len(self.plan) > 1:
                tamp_compute = self.after_leg()
        status = "completed" if self.clock <= scenario.budget + 1e-9 else "over_budget"
        return self.report(status)

    def fly(self, leg: PlannedLeg, tamp_compute: float, opp_compute: float) -> None:
        """Wait for the planners (Eq. 11), then fly the leg through the true ocean."""
        goal = self.plan[1]
        wait = tamp_compute + opp_compute if self.settings.count_compute else 0.0
        depart = self.clock + wait
        flown = dataclasses.replace(leg.problem, current=self.scenario.true_current,
                                    start_time=depart).evaluate(leg.solution)
        edge = (min(self.node, goal), max(self.node, goal))
        self.legs.append(LegRecord(
            start=self.node, goal=goal, start_time=depart,
            expected_time=float(self.plan_arrivals[1] - self.plan_arrivals[0]),
            planned_time=leg.time, flown_time=flown["time"], wait=wait,
            tamp_compute=tamp_compute, opp_compute=opp_compute, opp_status=leg.status,
            feasible=flown["feasible"], cost=flown["cost"], violations=flown["violations"],
            prize=self.tasks.pop(edge, 0.0),
            kept_up=not self.legs or opp_compute <= self.legs[-1].flown_time,
            samples=flown["samples"],
        ))
        if "control_points" in leg.solution:
            self.previous_leg = (leg.problem, np.asarray(leg.solution["control_points"]))
        self.clock = depart + flown["time"]
        self.estimates[self.node, goal] = flown["time"]
        self.node = goal
        self.visited.append(goal)
        self.plan = self.plan[1:]
        self.plan_arrivals = self.plan_arrivals[1:]

    def after_leg(self) -> float:
        """On arrival: re-estimate the edges if the current map changed, and re-route when
        a rule gives a reason (Eq. 11); returns compute s."""
        scenario = self.scenario
        sensed = sum(1 for t in scenario.update_times if t <= self.clock)
        changed = sensed != self.sensed_map
        if changed:
            self.sensed_map = sensed
            self.estimates = self.settings.time_margin * expected_times(
                scenario, scenario.sensed_current(self.clock), self.clock)
        reason = self.replan_reason(map_changed=changed)
        return 0.0 if reason is None else self.route(reason)

    def replan_reason(self, next_leg_time: float | None = None, map_changed: bool = False) -> str | None:
        """The first reason one of ``replan_rules`` gives to re-route now, or ``None``.

        ``next_leg_time``: OPP's planned time of the next leg (``None`` on arrival).
        """
        state = MissionState(
            clock=self.clock, budget=self.scenario.budget, node=self.node, plan=tuple(self.plan),
            plan_arrivals=tuple(self.plan_arrivals), map_changed=map_changed,
            next_leg_time=next_leg_time, replan_threshold=self.settings.replan_threshold,
        )
        for index, rule in enumerate(self.settings.replan_rules):
            reason = rule(state)
            if reason is None:
                continue
            if not isinstance(reason, str) or not reason:
                raise OptionError(f"replan_rules[{index}]: must answer a reason (a non-empty "
                                  f"string) or None, got {reason!r}")
            return reason
        return None

    def report(self, status: str, note: str = "") -> MissionReport:
        return MissionReport(
            status=status, note=note, seed=self.seeds.entropy, tamp=self.settings.tamp,
            opp=self.settings.opp, budget=self.scenario.budget, elapsed=self.clock,
            legs=tuple(self.legs), plans=tuple(self.plans), route=tuple(self.visited),
            settings=self.settings.to_dict(), scenario=self.scenario.to_dict(),
        )


def _transfer(points: np.ndarray, a0: np.ndarray, b0: np.ndarray, a1: np.ndarray,
              b1: np.ndarray) -> np.ndarray:
    """Map points from the frame of leg a0→b0 to leg a1→b1 (along, across, depth)."""
    def frame(a, b):
        axis = (b - a)[:2]
        length = max(float(np.linalg.norm(axis)), 1e-9)
        along = axis / length
        return along, np.array([-along[1], along[0]]), length

    along0, across0, length0 = frame(a0, b0)
    along1, across1, length1 = frame(a1, b1)
    offsets = points[:, :2] - a0[:2]
    u = offsets @ along0 / length0
    v = offsets @ across0 / length0
    depth_fraction = (points[:, 2] - a0[2]) - u * (b0[2] - a0[2])
    xy = a1[:2] + length1 * (u[:, None] * along1 + v[:, None] * across1)
    z = a1[2] + u * (b1[2] - a1[2]) + depth_fraction
    return np.column_stack([xy, z])


def run_mission(
    scenario: MissionScenario,
    settings: MissionSettings | None = None,
    seed: int | np.random.SeedSequence | None = None,
    progress: Callable[[str], None] | None = None,
) -> MissionReport:
    """Fly one mission; every planner call gets a seed spawned from ``seed``."""
    settings = (settings or MissionSettings()).resolved()
    sequence = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return _Mission(scenario, settings, sequence, progress).run()

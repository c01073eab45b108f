"""The closed-loop R^II MP^II mission (paper §3, Fig. 2, Eq. 11).

A simulated clock. TAMP plans a route on the waypoint graph with the expected edge
times, the fastest water paths through the sensed current on a coarse lattice
(:mod:`riimpii.mission.edge_costs`, rebuilt on each current-map update), without the
edges that no water path keeps within the sway limit; OPP plans each leg in the
ocean as sensed when the leg starts (the current map in effect then, the obstacles'
predicted discs) in a box around the edge's water path, warm-started from that path
or the previous leg's plan; the vehicle flies the leg through the true ocean (the
current map may update mid-leg) and the clock advances by the flown time. Every
flown or planned leg time replaces the estimate of its edge, and the mission re-routes from the current node
with the remaining time (Eq. 11) when one of its re-planning rules
(:mod:`riimpii.mission.rules`) gives a reason: by default, the current map has
changed, the vehicle is ahead of the plan, or the rest of the plan or the next planned
leg no longer fits; a re-route starts from the rest of the plan (warm start) with a
small budget.

Guarantees: the flown route is elementary (TAMP re-plans over the waypoints not yet
visited). No leg is flown that breaks a limit in the sensed ocean: OPP plans with the
sway limit tightened by ``MissionSettings.sway_margin`` while the sensed ocean can differ
from the true one (:meth:`_Mission.sway_margin`), a plan that breaks a limit
goes down the fallback chain (``FALLBACK_STEPS``), and an edge no plan can fly is
closed and the mission re-routes without it. A leg is flown only if the fastest known
way home from its goal (the reserve, every leg of it known to be feasible by a plan
made in the current map) still fits the budget after it; otherwise
the mission re-routes, and once the re-routes at a waypoint are spent
(``MAX_REROUTES_PER_NODE``) it follows the reserve from there. A leg that would be in
flight at a scheduled current-map update waits for it at its waypoint when the wait is
short (``MissionSettings.update_hold``), and is planned in the new map. A mission ends
``over_budget`` only when the fastest known way home could not make it, ``infeasible``
(without flying) when none from the start can.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import itertools
import math
import time
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from riimpii.api import solve
from riimpii.backend import Backend
from riimpii.errors import OptionError, ProblemError, RiimpiiError
from riimpii.mission.edge_costs import EdgeCosts, WaterLattice
from riimpii.mission.online import fly_leg
from riimpii.mission.report import LegRecord, MissionReport, PlanRecord, planning_wait
from riimpii.mission.rules import DEFAULT_RULES, MissionState, ReplanRule
from riimpii.mission.scenario import MissionScenario
from riimpii.mission.sensing import detected
from riimpii.models.bspline import fit_interior_points
from riimpii.models.currents import CurrentField
from riimpii.models.kinematics import ground_speed
from riimpii.models.obstacles import ObstacleSet
from riimpii.options import option_types, resolve_options
from riimpii.problems.route import MAX_EDGE_TIME, RouteProblem
from riimpii.problems.trajectory import MAX_CONTROL_POINTS, TrajectoryProblem
from riimpii.registry import backends, get_backend
from riimpii.validation import finite_number, integer, mapping, non_negative

TAMP_PREFERENCE = ("ga", "greedy")
OPP_PREFERENCE = ("de", "straight")
EDGE_SAMPLES = 16
"""Points per edge when estimating straight-line times through the sensed current."""
MAX_REROUTES_PER_NODE = 5
"""Re-routes tried at one node; then the vehicle flies the plan it has if its next leg
leaves a way home in time, else the fastest known way home (the reserve)."""
FALLBACK_STEPS = ("plan", "budget", "reference", "encoding", "backend")
"""The OPP plans tried for a leg until one keeps every limit in the sensed ocean
(:meth:`_Mission.fallbacks`): the OPP as set; again with ``FALLBACK_BUDGET_FACTOR`` times
its iterations, from the best plan so far; the refined ``lattice`` reference path; the
OPP with its other trajectory encoding (``frame``); other backends (``straight``, then
another metaheuristic). A leg none of them makes safe is never flown: its edge is closed."""
FALLBACK_BUDGET_FACTOR = 2
"""The ``budget`` fallback's iterations, as a multiple of the OPP's own."""
CHECK_BUDGET_FACTOR = 0.25
"""The share of the OPP's iterations with which each search of a leg of the way home
runs when it is only checked (:meth:`_Mission.known_reserve_time`; every step of the
chain but those of ``CHECK_SKIPPED_STEPS``): a short search finds a plan that keeps the
limits as often as the full one, a few per cent slower (measured on generated worlds),
so the way home it prices is, if anything, longer."""
CHECK_SKIPPED_STEPS = ("reference",)
"""The steps a checked leg of an OPP that searches (one with an ``iteration_option``)
skips: on generated worlds the refined lattice, about ten full searches' time, never
found a plan in the vehicle's limits where the other steps had not; an OPP that does
not search (``straight``) has the reference as its way around obstacles, so keeps it."""
FALLBACK_METAHEURISTICS = ("de", "pso")
"""The ``backend`` fallback's metaheuristics, the first registered one that is not the OPP."""
FALLBACK_REFERENCE_OPTIONS = {"max_nodes": 40_000, "refine_evals": 500}
"""The ``reference`` fallback's ``lattice`` options: a coarser grid and a shorter
refinement than its defaults, as it runs inside the mission's planning time."""
SWAY_MARGIN = 0.05
"""Default ``MissionSettings.sway_margin``, m/s: the cross-current change a map update
brings to a leg in flight is rarely more (chosen by measurement on generated worlds)."""
REPLAN_ITER = 20
"""Default generations of a warm-started re-route (MissionSettings.replan_iter)."""
UPDATE_HOLD = 0.03
"""Default ``MissionSettings.update_hold``: the longest hold for a current-map update, as a
share of the budget (324 s of the generators' 3 h). Chosen on the ``mission_safety``
worlds 1–20 (docs/tutorials/mission.md): it kept 3 of the 4 legs that broke the sway limit
at the update from being flown through it, at 0.999 of the mean prize."""
LEG_STALL = 15
"""Default ``MissionSettings.leg_stall``: generations without a better best after which
OPP's search of a leg stops. A leg's search starts from its water path or an earlier plan
and most find their best early; chosen on the default sweep's runs 0–3, it took 0.62 of
OPP's time at the same median prize on its runs 4–11 and 0.74–0.83 of the mission wall
time on the ``mission_safety`` worlds 1–20 (docs/tutorials/mission.md)."""
DEPARTURE_REPLANS = 2
"""Plans made again at a waypoint when the vehicle is ready to leave later than its leg
was planned for and the plan no longer keeps the limits then (:meth:`_Mission.departing`);
after that many the edge is closed."""
DEPARTURE_SLACK = 1.5
"""A leg planned again for departure is planned for ``DEPARTURE_SLACK`` × the last plan's
compute after the vehicle is ready: the vehicle holds until then if the plan comes sooner."""
DEPARTURE_MATCH = 1e-6
"""s: a way home's leg priced for a departure this close to the one it now has is priced
for it (:meth:`_Mission.priced`)."""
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
        Factor on the expected edge times (the fastest water paths of
        :mod:`riimpii.mission.edge_costs` in the sensed current), for what they leave
        out: obstacles, the OPP's paths being smooth rather than fastest, and how a
        current-map update may change them (≥ 1). It applies while the sensed ocean can
        differ from the true one (a forecast, or a map update still to come:
        ``_Mission.ocean_may_change``); after the last update the estimates are the
        lattice's times, which match OPP's planned legs on the median leg, so a factor
        would only leave time unused at the end of the mission.
    n_control
        B-spline control points per leg.
    leg_padding
        Margin of a leg's search box around its edge's water path (its two waypoints
        and the way around the coast between them), metres (the box is at least this
        and half the leg's length, clipped to the map).
    count_compute
        Add the planners' compute time to the clock (Eq. 11). Off makes a mission
        exactly reproducible from its seed; on is the paper's accounting.
    concurrent_planning
        How the planners' time is waited for (:func:`riimpii.mission.report.planning_wait`):
        off, TAMP and OPP run in turn at the waypoint; on, OPP plans each leg while the
        vehicle flies the one before (the plan is made with what the vehicle knows on
        arrival, its compute charged as if it ran during that flight), so only the part
        beyond that flight is waited for (legs record ``kept_up``). It sets the departure
        times when ``count_compute`` is on, and the compute term of C_M (Eq. 11) always.
    replan_iter
        Iterations (the backend's ``iteration_option``: ``max_iter``, generations, for
        the metaheuristics) of a re-route, which starts from the rest of the current
        plan (``warm_start``), for TAMP backends that declare an iteration option and
        take warm starts; the first plan keeps the backend's own budget
        (``tamp_options`` or its default). ``None``: re-routes get that budget too.
        Chosen by measurement (``benchmarks/mission.py --compare``,
        docs/tutorials/mission.md).
    leg_stall
        Generations without a better best after which OPP's search of a leg stops (the
        ``stall_generations`` option of every backend in the leg's fallback chain that
        has one, unless ``opp_options`` sets it). ``None``: the backends' own (they run
        every iteration on paths). Chosen by measurement (``LEG_STALL``).
    replan_rules
        When to re-route (:mod:`riimpii.mission.rules`): asked in order on arrival at
        each waypoint and before each leg is flown; the first reason wins and is
        recorded with the new plan.
    sway_margin
        m/s taken off the vehicle's ``max_sway`` (down to 0) in the problem OPP plans a
        leg in, so that a leg planned in the sensed ocean keeps the limit when the true
        current differs a little (a map update during the leg). A leg is flown only if
        it keeps the vehicle's own limits in the sensed ocean; the margin is what OPP and
        the fallback chain (``FALLBACK_STEPS``) aim for. It applies while the sensed
        ocean can differ from the true one (a forecast, or a map update still to come:
        ``_Mission.sway_margin``); after the last update the sensed map is the truth
        and legs are planned to the vehicle's own limits.
    update_hold
        The longest hold at a waypoint for a scheduled current-map update
        (``MissionScenario.update_times``), as a share of the budget (0: never hold). A
        leg that would still be in flight at an update is not started when waiting for
        the update takes at most this and the known way home through the leg still fits
        after it: the vehicle holds and plans in the new map (:meth:`_Mission.hold`,
        ``LegRecord.hold``). The true ocean switches maps at the update, and a fresh map
        can meet a leg in flight broadside, with a cross-current over the sway limit
        before any sensor reads it and before the vehicle can turn: no sway margin covers
        it. A longer wait is not worth its time; such a leg is flown and re-planned
        inside (:mod:`riimpii.mission.online`). Chosen by measurement (``UPDATE_HOLD``).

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
    leg_stall: int | None = LEG_STALL
    replan_rules: tuple[ReplanRule, ...] = DEFAULT_RULES
    sway_margin: float = SWAY_MARGIN
    concurrent_planning: bool = False
    update_hold: float = UPDATE_HOLD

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
        set_("update_hold", non_negative(self.update_hold, "update_hold", OptionError))
        for name in ("count_compute", "concurrent_planning"):
            if not isinstance(getattr(self, name), bool):
                raise OptionError(f"{name}: expected true or false, got {getattr(self, name)!r}")
        for name in ("replan_iter", "leg_stall"):
            if getattr(self, name) is not None:
                set_(name, integer(getattr(self, name), name, OptionError))
                if getattr(self, name) < 1:
                    raise OptionError(f"{name}: must be >= 1 or None, got {getattr(self, name)}")
        set_("replan_rules", _check_rules(self.replan_rules))
        set_("sway_margin", non_negative(self.sway_margin, "sway_margin", OptionError))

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
    depths = points[:, None, None, 2] + fractions[None, None, :] * delta[:, :, None, 2]
    flow = current.velocity_at(samples, at, depths)
    flow3 = np.concatenate([flow, np.zeros((*flow.shape[:-1], 1))], axis=-1)
    s = ground_speed(np.broadcast_to(tangent[:, :, None, :], flow3.shape), flow3, speed)
    chord = length / EDGE_SAMPLES
    with np.errstate(divide="ignore", invalid="ignore"):
        times = np.where(np.isfinite(s), chord[..., None] / s, np.inf).sum(axis=-1)
    times = np.where(np.isfinite(times), times, UNREACHABLE_FACTOR * scenario.budget)
    np.fill_diagonal(times, 0.0)
    return times


class PlannedLeg(NamedTuple):
    """OPP's plan of the next leg: its problem, solution, planned time (s) and compute (s).

    ``problem`` is the leg in the sensed ocean with the vehicle's own limits; ``feasible``
    and ``violations`` are the plan's evaluation there. ``attempts``: the plans the
    fallback chain tried (``riimpii.mission.report.ATTEMPT_KEYS``), the chosen one among them.
    """

    problem: TrajectoryProblem
    solution: Mapping[str, Any]
    time: float
    compute: float
    status: str
    feasible: bool = True
    violations: Mapping[str, float] = {}
    attempts: tuple[Mapping[str, Any], ...] = ()
    note: str = ""
    """Why no plan could be made at all (its problem could not be built), else empty."""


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
        self.lattice = WaterLattice.build(scenario.waypoints, scenario.window.bounds, scenario.land)
        self.tasks = {(min(int(i), int(j)), max(int(i), int(j))): float(w) for i, j, w in scenario.tasks}
        self.plan: list[int] = []
        self.plan_arrivals: list[float] = []
        self.plans: list[PlanRecord] = []
        self.legs: list[LegRecord] = []
        self.previous_leg: tuple[TrajectoryProblem, np.ndarray] | None = None
        self.sensed_map = sum(1 for t in scenario.update_times if t <= 0.0)
        self.closed: set[tuple[int, int]] = set()  # edges no OPP plan could fly safely
        # planned edge times: edge -> (sensed map, departure, s)
        self.known: dict[tuple[int, int], tuple[int, float]] = {}
        # the plans that priced edges of a way home: edge -> (sensed map, control points)
        self.checked: dict[tuple[int, int], tuple[int, np.ndarray]] = {}
        self.late_note = ""  # why the mission could not end on time, once it knows
        self.detected: set[int] = set()  # unknown obstacles the sonar has detected
        self.stop_note = ""  # where and why the vehicle stopped mid-leg, if it did
        self.carried_compute = 0.0  # TAMP compute of a re-route made mid-leg, charged on arrival
        self.obstacles_change = any(np.any(obstacle.velocity) or obstacle.growth
                                    for obstacle in scenario.obstacles.obstacles)
        self.arrived = 0.0  # when the vehicle reached the node it is at
        self.held = 0.0  # s held at this node for current-map updates
        self.held_compute = (0.0, 0.0)  # TAMP and OPP compute made here before those holds
        self.sense(scenario.waypoints[scenario.start], 0.0)
        self.estimate_edges()

    def next_seed(self) -> np.random.SeedSequence:
        return self.seeds.spawn(1)[0]

    def estimate_edges(self) -> None:
        """Every edge's expected time and water path in the current map sensed now,
        among the obstacles known now (``estimated_with``: the detected ones it saw).

        The lattice's fastest times (:mod:`riimpii.mission.edge_costs`) times
        ``time_margin`` while the ocean may change (:meth:`ocean_may_change`); ``inf``
        where no water path keeps the sway limit or the scenario's graph has no such
        edge (:meth:`graph` leaves such an edge out of TAMP's graph).
        """
        scenario = self.scenario
        self.estimated_with = set(self.detected)
        self.edge_costs: EdgeCosts = self.lattice.costs(
            scenario.vehicle, scenario.sensed_current(self.clock), self.clock, self.known_obstacles())
        factor = self.settings.time_margin if self.ocean_may_change(self.clock) else 1.0
        self.estimates = factor * self.edge_costs.times
        # an edge not in the scenario's graph (MissionScenario.edges) is infinite both ways
        missing = ~scenario.adjacency
        np.fill_diagonal(missing, False)
        self.estimates[missing] = np.inf

    # -- TAMP ---------------------------------------------------------------------------

    def route(self, reason: str, closed: Sequence[int] | None = None,
              attempts: Sequence[Mapping[str, Any]] = ()) -> float:
        """Re-route from the current node over the unvisited waypoints; returns compute s.

        TAMP's route is taken when it fits the remaining time with the expected edge
        times; otherwise the plan is the fastest known way home (:meth:`reserve`), or
        just the current node when no open edge leads home. ``closed`` and
        ``attempts`` go into the plan's record (the edge this re-route works around).
        """
        remaining = self.scenario.budget - self.clock
        started = time.perf_counter()
        route: list[int] | None = None
        status = "infeasible"
        graph = self.graph(self.node, remaining) if remaining > 0 else None
        if graph is not None:
            problem, index, local = graph
            result = solve(problem, self.settings.tamp, seed=self.next_seed(), **self.route_options(local))
            status = result.status
            if result.solution is not None and result.evaluation["feasible"]:
                route = [int(index[i]) for i in result.solution["route"]]
        if route is None:
            route, status = self.reserve() or [self.node], "reserve"
        self.set_plan(route, PlanRecord(time=self.clock, node=self.node, reason=reason, status=status,
                                        route=route, expected_time=0.0,
                                        compute=time.perf_counter() - started, closed=closed,
                                        attempts=tuple(attempts)))
        return self.plans[-1].compute

    def set_plan(self, route: list[int], record: PlanRecord) -> None:
        """Follow ``route`` from now, with its arrivals by the expected edge times; record it."""
        arrivals = [self.clock]
        for a, b in itertools.pairwise(route):
            arrivals.append(arrivals[-1] + self.estimates[a, b])
        self.plan, self.plan_arrivals = route, arrivals
        self.plans.append(dataclasses.replace(record, expected_time=arrivals[-1] - self.clock))
        self.progress(f"t={self.clock:7.0f} s  route from {self.node} ({record.reason}): {route}")

    def graph(self, source: int, budget: float | None = None
              ) -> tuple[RouteProblem, np.ndarray, dict[int, int]] | None:
        """TAMP's graph from ``source`` over the unvisited waypoints to the end, with its
        node indices and their local numbers; ``None`` when it has no edge.

        An edge is in it unless it is closed or its expected time is infinite both ways
        (no water path); a direction with an infinite time gets ``UNREACHABLE_FACTOR``
        budgets. ``budget``: the route's time, s (default: the mission's).
        """
        scenario = self.scenario
        others = [n for n in range(len(scenario.waypoints))
                  if n not in self.visited and n not in (source, scenario.end)]
        nodes = [source, *others] if source != scenario.end else [source]
        if scenario.end not in nodes:
            nodes.append(scenario.end)
        index = np.array(nodes)
        local = {node: i for i, node in enumerate(nodes)}
        times = self.estimates[np.ix_(index, index)]
        allowed = np.isfinite(times) | np.isfinite(times.T)
        for a, b in self.closed:
            if a in local and b in local:
                allowed[local[a], local[b]] = allowed[local[b], local[a]] = False
        np.fill_diagonal(allowed, False)
        edges = np.argwhere(np.triu(allowed))
        if len(edges) == 0:
            return None
        blocked = min(UNREACHABLE_FACTOR * scenario.budget, MAX_EDGE_TIME)
        times = np.where(np.isfinite(times), np.minimum(times, MAX_EDGE_TIME), blocked)
        prizes = [[local[i], local[j], w] for (i, j), w in self.tasks.items()
                  if i in local and j in local and allowed[local[i], local[j]]]
        problem = RouteProblem(
            nodes=scenario.waypoints[index], start=0, end=local[scenario.end],
            budget=scenario.budget if budget is None else budget, travel_time=times,
            edges=edges, edge_prize=prizes or None, name="mission-reroute",
        )
        return problem, index, local

    def reserve(self, source: int | None = None) -> list[int] | None:
        """The fastest known way home from ``source`` (default: the current node) over
        TAMP's graph by the expected edge times, or ``None`` when none is open."""
        graph = self.graph(self.node if source is None else source)
        if graph is None:
            return None
        problem, index, _ = graph
        path = problem.fastest_path()
        return None if path is None else [int(index[i]) for i in path]

    def reserve_time(self, source: int) -> float:
        """Expected time (s) of the fastest known way home from ``source`` (``inf``: none)."""
        if source == self.scenario.end:
            return 0.0
        path = self.reserve(source)
        if path is None:
            return math.inf
        return float(sum(self.estimates[a, b] for a, b in itertools.pairwise(path)))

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

    def water_path(self, goal: int) -> np.ndarray:
        """(n, 3) the lattice's water path from the current node to ``goal``, metres.

        Its depth goes linearly with the distance flown from one waypoint's depth to
        the other's; just the two waypoints where the lattice has no path.
        """
        a, b = self.scenario.waypoints[self.node], self.scenario.waypoints[goal]
        path = self.edge_costs.path(self.node, goal)
        if len(path) < 2:
            return np.array([a, b])
        flown = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=-1))])
        fraction = flown / flown[-1] if flown[-1] > 0 else np.zeros(len(path))
        return np.column_stack([path, a[2] + fraction * (b[2] - a[2])])

    def leg_problem(self, goal: int, current: CurrentField, start: np.ndarray | None = None,
                    start_time: float | None = None, reference: np.ndarray | None = None
                    ) -> TrajectoryProblem:
        """The leg to ``goal``: its box holds the edge's water path with a margin of
        ``leg_padding`` (at least half the leg's length), clipped to the map; its
        obstacles are those the vehicle knows (:meth:`known_obstacles`).

        ``start``, ``start_time``, ``reference``: a leg from another position (m) and
        time (s) than the current node's now, its box around the path ``reference``
        (n, 3) instead of the edge's water path (an in-leg re-plan, ``riimpii.mission.online``).
        """
        scenario = self.scenario
        a = scenario.waypoints[self.node] if start is None else np.asarray(start, dtype=float)
        b = scenario.waypoints[goal]
        path = (self.water_path(goal) if reference is None else np.vstack([a, reference]))[:, :2]
        pad = max(self.settings.leg_padding, 0.5 * float(np.linalg.norm(b[:2] - a[:2])))
        xmin, ymin, xmax, ymax = scenario.window.bounds
        low = np.maximum(path.min(axis=0) - pad, [xmin, ymin])
        high = np.minimum(path.max(axis=0) + pad, [xmax, ymax])
        vehicle = scenario.vehicle
        return TrajectoryProblem(
            start=a, goal=b, vehicle=vehicle, current=current, land=scenario.land,
            obstacles=self.known_obstacles(), n_control=self.settings.n_control,
            start_time=self.clock if start_time is None else start_time,
            bounds={"low": [*low, vehicle.min_depth], "high": [*high, vehicle.max_depth]},
            name=f"leg-{self.node}-{goal}",
        )

    def known_obstacles(self) -> ObstacleSet:
        """The obstacles the vehicle knows now: all but the scenario's unknown ones not yet detected."""
        unknown = set(self.scenario.unknown_obstacles) - self.detected
        if not unknown:
            return self.scenario.obstacles
        return ObstacleSet(tuple(obstacle for i, obstacle in enumerate(self.scenario.obstacles.obstacles)
                                 if i not in unknown))

    def undetected(self) -> set[int]:
        """The scenario's unknown obstacles the sonar has not detected yet."""
        return set(self.scenario.unknown_obstacles) - self.detected

    def sense(self, position: np.ndarray, at: float) -> list[int]:
        """Read the sonar at ``position`` (m) and time ``at`` (s): the unknown obstacles
        detected for the first time, which the vehicle knows from then on."""
        undetected = self.undetected()
        if not undetected:
            return []
        found = [int(i) for i in detected(self.scenario.obstacles, position, at,
                                          self.scenario.sensing.sonar_range) if int(i) in undetected]
        self.detected.update(found)
        return found

    def warm_start(self, problem: TrajectoryProblem, earlier: PlannedLeg | None,
                   goal: int, reference: np.ndarray | None = None) -> dict[str, Any] | None:
        """The ``earlier`` plan of this very leg (to ``goal``), else the best in the
        sensed ocean of the edge's water path (or ``reference``, (n, 3) from the problem's
        start to its goal) fitted by a B-spline, the plan that priced this edge when it was
        checked as part of a way home in the current map (:meth:`known_reserve_time`; an
        elitist OPP then flies the leg no slower than the way home was priced) and the
        previous leg's control points carried into this leg's frame (§4.2); best: feasible
        first, then lower cost, with the tightened limits OPP plans with (:meth:`with_margin`)."""
        opp = get_backend(self.settings.opp, "trajectory")
        if not opp.capabilities.supports_warm_start:
            return None
        if earlier is not None:
            return _warm_from(earlier.solution, problem)
        path = self.water_path(goal) if reference is None else reference
        candidates = [fit_interior_points(path, problem.n_control)]
        checked = self.checked.get((self.node, goal)) if reference is None else None
        if checked is not None and checked[0] == self.sensed_map and len(checked[1]) == problem.n_control:
            candidates.append(checked[1])
        if self.previous_leg is not None:
            before, points = self.previous_leg
            candidates.append(_transfer(points, before.start, before.goal, problem.start, problem.goal))
        candidates = np.clip(candidates, problem.bounds_low, problem.bounds_high)
        batch = self.with_margin(problem).evaluate_batch(candidates)
        best = min(range(len(candidates)), key=lambda i: (not batch.feasible[i], batch.cost[i]))
        return {"control_points": candidates[best].tolist()}

    def plan_leg(self, goal: int, earlier: PlannedLeg | None,
                 sensed: CurrentField | None = None, problem: TrajectoryProblem | None = None,
                 reference: np.ndarray | None = None, checking: bool = False) -> PlannedLeg:
        """OPP's plan of the leg to ``goal``; ``earlier``: a plan of it from here (dropped
        by a re-route, made to check a way home, or made for an earlier departure:
        :meth:`departing`); ``sensed``: the current to plan in (default: the map sensed
        now); ``problem``: the leg's problem, when it is not the one from the current
        node now (:meth:`leg_problem`); ``reference``: the
        path the warm start fits (:meth:`warm_start`); ``checking``: the plan only checks
        a way home (:meth:`known_reserve_time`), so each search of the chain runs
        ``CHECK_BUDGET_FACTOR`` of its iterations (an OPP that searches skips
        ``CHECK_SKIPPED_STEPS``, the lattice reference), and the chain stops at the first
        plan that keeps the vehicle's own limits (the check asks whether a feasible way
        exists and how long it takes; a flown leg is planned again in full, tightened
        limits first, before it is flown).

        A leg whose problem cannot be built (a waypoint inside a known obstacle's disc
        at the planning time) is not planned: it is infeasible and its ``note`` says why.

        While the vehicle waits at a waypoint its clock and sensed ocean stay as they
        are, so a re-route that keeps the next goal asks for the same leg again: a
        stochastic backend tries again from the earlier plan (an elitist one can only
        improve on it), a deterministic one would repeat it, so it is kept.

        OPP plans in the sensed ocean with the limits tightened by the margins
        (:meth:`with_margin`); while its best plan breaks one, the next step of
        ``FALLBACK_STEPS`` tries again (:meth:`fallbacks`). The chosen plan is the first
        that keeps the tightened limits, else the best tried (one that keeps the
        vehicle's own limits before one that does not, then fewest violations, then
        fastest); the leg is flown only if that one keeps the vehicle's own limits.
        """
        opp = get_backend(self.settings.opp, "trajectory")
        if earlier is not None and problem is None and not opp.capabilities.is_stochastic:
            return earlier._replace(compute=0.0)
        if problem is None:
            try:
                problem = self.leg_problem(goal, sensed or self.scenario.sensed_current(self.clock))
            except ProblemError as error:
                return self.unplannable(goal, error)
        planning = self.with_margin(problem)
        started = time.perf_counter()
        attempts: list[dict[str, Any]] = []
        best: tuple[tuple[bool, float, float, float], Mapping[str, Any], str, dict[str, Any]] | None = None
        for step, name, options in self.fallbacks():
            if checking:
                if step in CHECK_SKIPPED_STEPS and opp.iteration_option is not None:
                    continue
                options = self.check_options(name, options)
            options = self.leg_options(name, options)
            if step == "plan":
                warm = self.warm_start(problem, earlier, goal, reference)
            else:
                warm = None if best is None else _warm_from(best[1], problem)
            if not get_backend(name, "trajectory").capabilities.supports_warm_start:
                warm = None
            try:
                result = solve(planning, name, seed=self.next_seed(), warm_start=warm, **options)
            except RiimpiiError as error:
                if step == "plan":
                    raise
                attempts.append({"step": step, "backend": name, "status": "error", "feasible": False,
                                 "planned_feasible": False, "time": None, "violation": None,
                                 "error": str(error)})
                continue
            if result.solution is None:
                solution = {"control_points": problem.straight_control_points().tolist()}
                tightened = planning.evaluate(solution, state=False)
            else:
                solution, tightened = result.solution, result.evaluation  # solve() evaluated it
            evaluation = problem.evaluate(solution, state=False) if planning is not problem else tightened
            attempts.append({"step": step, "backend": name, "status": result.status,
                             "feasible": bool(tightened["feasible"]),
                             "planned_feasible": bool(evaluation["feasible"]),
                             "time": evaluation["time"], "violation": evaluation["violation"]})
            rank = (not evaluation["feasible"], tightened["violation"], evaluation["violation"],
                    evaluation["time"])
            if best is None or rank < best[0]:
                best = (rank, solution, result.status, evaluation)
            if tightened["feasible"] or (checking and evaluation["feasible"]):
                break
        assert best is not None  # the chain always has its first step
        _, solution, status, evaluation = best
        return PlannedLeg(problem, solution, evaluation["time"], time.perf_counter() - started, status,
                          feasible=bool(evaluation["feasible"]), violations=dict(evaluation["violations"]),
                          attempts=tuple(attempts))

    def unplannable(self, goal: int, error: ProblemError) -> PlannedLeg:
        """The leg to ``goal`` that cannot even be posed now (``error``: why its problem
        could not be built, e.g. a waypoint inside a moving obstacle's disc): infeasible,
        with one errored attempt and a note; the loop closes its edge and re-routes."""
        attempt = {"step": "plan", "backend": self.settings.opp, "status": "error", "feasible": False,
                   "planned_feasible": False, "time": None, "violation": None, "error": str(error)}
        note = f"the leg {self.node}-{goal} cannot be planned at t = {self.clock:.0f} s ({error})"
        return PlannedLeg(None, {}, math.inf, 0.0, "infeasible", feasible=False,  # type: ignore[arg-type]
                          attempts=(attempt,), note=note)

    def with_margin(self, problem: TrajectoryProblem) -> TrajectoryProblem:
        """``problem`` with the vehicle's sway limit lowered by :meth:`sway_margin` (to ≥ 0)."""
        vehicle = problem.vehicle
        margin = min(self.sway_margin(problem.start_time), vehicle.max_sway)
        if margin == 0:
            return problem
        return dataclasses.replace(
            problem, vehicle=dataclasses.replace(vehicle, max_sway=vehicle.max_sway - margin))

    def sway_margin(self, start_time: float) -> float:
        """The sway margin (m/s) of a leg departing at ``start_time`` (s): the size of the
        sensing error it may meet, ``MissionSettings.sway_margin`` while the ocean it is
        flown in may differ from the one it is planned in (the vehicle plans on a
        forecast, or a current-map update is still to come), else 0: without a forecast
        the sensed map is the true ocean until the next update, so after the last one a
        plan's verdict in the sensed ocean is the flight's."""
        return self.settings.sway_margin if self.ocean_may_change(start_time) else 0.0

    def ocean_may_change(self, at: float) -> bool:
        """Whether the ocean flown after ``at`` (s) may differ from the one sensed then:
        the vehicle plans on a forecast, or a current-map update is still to come."""
        scenario = self.scenario
        return scenario.forecast is not None or any(t > at for t in scenario.update_times)

    def fallbacks(self) -> Iterator[tuple[str, str, dict[str, Any]]]:
        """The steps of ``FALLBACK_STEPS`` that apply to this OPP: (step, backend, options).

        ``budget`` needs an OPP with an ``iteration_option``; ``reference`` the
        ``lattice`` backend (its polyline refined under the evaluator, its default);
        ``encoding`` an OPP with a ``frame`` option (the metaheuristics' corridor or
        box coding); ``backend`` gives ``straight``, then the first registered one of
        ``FALLBACK_METAHEURISTICS`` that is not the OPP, with their default options.
        """
        name = self.settings.opp
        opp = get_backend(name, "trajectory")
        yield "plan", name, dict(self.settings.opp_options)
        own = {key: value for key, value in self.settings.opp_options.items() if key not in SOLVE_KEYWORDS}
        defaults = resolve_options(opp.Options, own, name)
        if opp.iteration_option is not None:
            iterations = getattr(defaults, opp.iteration_option)
            yield "budget", name, {**own, opp.iteration_option: FALLBACK_BUDGET_FACTOR * iterations}
        if name != "lattice" and _offers_trajectories("lattice"):
            yield "reference", "lattice", dict(FALLBACK_REFERENCE_OPTIONS)
        frame = getattr(defaults, "frame", None)
        if frame is not None:
            frames = typing.get_args(option_types(opp.Options)["frame"])
            yield "encoding", name, {**own, "frame": next(value for value in frames if value != frame)}
        if name != "straight":
            yield "backend", "straight", {}
        other = next((m for m in FALLBACK_METAHEURISTICS if m != name and _offers_trajectories(m)), None)
        if other is not None:
            yield "backend", other, {}

    # -- the loop -----------------------------------------------------------------------

    def run(self) -> MissionReport:
        scenario = self.scenario
        tamp_compute = self.route("start")
        if self.plan[-1] != scenario.end or self.plan_arrivals[-1] > scenario.budget:
            return self.report("infeasible", note=self.no_way_home())
        reroutes_here, opp_compute = 0, 0.0
        planned: dict[int, PlannedLeg] = {}  # legs planned at this node, by goal
        reserves: set[int] = set()  # first hops of the reserve ways home taken at this node
        while len(self.plan) > 1:
            goal = self.plan[1]
            earlier = planned.get(goal)
            leg = planned[goal] = self.plan_leg(goal, earlier)
            opp_compute += leg.compute  # a dropped plan's compute time is charged too
            if not leg.feasible:
                tamp_compute += self.close_edge(leg)
                continue
            self.estimates[self.node, goal] = leg.time
            self.known[self.node, goal] = (self.sensed_map, leg.problem.start_time)
            wait = self.wait(tamp_compute, opp_compute)
            arrival = self.clock + wait + leg.time
            reserve, compute = self.known_reserve_time(goal, arrival)
            opp_compute += compute
            leg, compute = self.departing(goal, leg, tamp_compute, opp_compute)
            opp_compute += compute
            planned[goal] = leg
            if not leg.feasible:
                tamp_compute += self.close_edge(leg)
                continue
            self.estimates[self.node, goal] = leg.time
            overrun = leg.problem.start_time + leg.time + reserve - scenario.budget
            reason = None
            if reroutes_here < MAX_REROUTES_PER_NODE:
                reason = self.replan_reason(leg.time)
                if reason is None and overrun > 0:
                    reason = f"next leg leaves no way home in time: {overrun:.0f} s over"
            if reason is not None:
                reroutes_here += 1
                tamp_compute += self.route(reason)
                continue
            if overrun > 0 and self.take_reserve(reserves):
                continue
            if overrun > 0 and not self.legs:
                return self.report("infeasible", note=(
                    f"no way from the start reaches the end in time: the fastest known way ends "
                    f"{overrun:.0f} s past the budget"))
            if overrun > 0 and not self.late_note:
                self.late_note = (f"at waypoint {self.node} (t = {self.clock:.0f} s) the fastest known "
                                  f"way home ends {overrun:.0f} s past the budget")
            if overrun <= 0 and self.hold(leg, reserve, tamp_compute, opp_compute):
                tamp_compute, opp_compute, planned, reserves = self.after_leg(), 0.0, {}, set()
                continue
            self.fly(leg, tamp_compute, opp_compute)
            tamp_compute, reroutes_here, opp_compute, planned, reserves = 0.0, 0, 0.0, {}, set()
            if len(self.plan) > 1:
                tamp_compute = self.after_leg()
        if self.node != scenario.end:
            return self.report("infeasible", note=self.no_way_home())
        if self.clock <= scenario.budget + 1e-9:
            return self.report("completed")
        return self.report("over_budget", note=self.late_note or (
            f"the last leg ended {self.clock - scenario.budget:.0f} s past the budget"))

    def known_reserve_time(self, source: int, arrival: float) -> tuple[float, float]:
        """The fastest known-feasible way home from ``source`` (reached at ``arrival``):
        (its expected time, s; the planners' compute, s).

        Known-feasible: every leg of it has a plan, made in the current map sensed now
        and departing when the way home reaches the leg, that keeps every limit of the
        vehicle there (the evaluator's verdict, as for a leg that is flown); its time is
        that plan's. The first leg not yet planned in the current map is planned: by
        OPP's warm start alone when that keeps the tightened limits (:meth:`seed_plan`:
        OPP's own plan would then be no slower), else by OPP (:meth:`plan_leg`,
        ``checking``: a short search first, then the fallback chain up to the first plan
        that keeps the vehicle's own limits). Its time replaces the estimate, or its edge is closed when
        no plan keeps the limits, and the way home is sought again. Where obstacles move or
        grow, a leg is known only as planned for the departure the way home now gives it
        (:meth:`priced`): a plan made for another departure is priced again. A leg of the way home
        that is later flown is planned again in full, warm-started from that plan
        (:meth:`warm_start`).
        """
        compute = 0.0
        priced_now: set[tuple[int, int]] = set()
        while source != self.scenario.end:
            path = self.reserve(source)
            if path is None:
                return math.inf, compute
            legs = list(itertools.pairwise(path))
            departs = arrival + np.concatenate([[0.0], np.cumsum([self.estimates[e] for e in legs[:-1]])])
            unknown = [i for i, edge in enumerate(legs) if not self.priced(edge, departs[i], priced_now)]
            if not unknown:
                return self.reserve_time(source), compute
            edge = legs[unknown[0]]
            depart = float(departs[unknown[0]])
            priced_now.add(edge)
            node, clock = self.node, self.clock
            sensed = self.scenario.sensed_current(clock)  # the map known now, not the one then
            self.node, self.clock = edge[0], depart  # plan as if there
            try:
                leg = self.seed_plan(edge[1], sensed) or self.plan_leg(edge[1], None, sensed, checking=True)
            finally:
                self.node, self.clock = node, clock
            compute += leg.compute
            self.known[edge] = (self.sensed_map, depart)
            if leg.feasible:
                self.estimates[edge] = leg.time
                points = leg.solution.get("control_points")
                if points is not None:
                    self.checked[edge] = (self.sensed_map, np.asarray(points, dtype=float))
            else:
                self.closed.add((min(edge), max(edge)))
        return 0.0, compute

    def priced(self, edge: tuple[int, int], depart: float, priced_now: set[tuple[int, int]]) -> bool:
        """Whether ``edge``'s estimate is a plan's, made in the current map sensed now for a
        departure at ``depart`` (s): where obstacles move or grow, a plan made for another
        departure may meet one at this (``priced_now``: edges priced in this search of a way
        home, whose departures moved only as the legs before them were priced)."""
        known = self.known.get(edge)
        if known is None or known[0] != self.sensed_map:
            return False
        return edge in priced_now or not self.obstacles_change or abs(known[1] - depart) <= DEPARTURE_MATCH

    def departing(self, goal: int, leg: PlannedLeg, tamp_compute: float, opp_compute: float
                  ) -> tuple[PlannedLeg, float]:
        """``leg`` as it is flown from here when the vehicle is ready to leave (after
        waiting for the planners, :meth:`wait`): (the plan, the further compute, s).

        A leg is planned for departure at the clock when planning starts; with compute
        time on the clock the vehicle leaves later, when moving obstacles and a map
        update may have changed what the plan meets. A plan whose start time is not
        before the vehicle is ready is flown then (the vehicle holds until it);
        otherwise the same plan is evaluated at the ready time in the map sensed then
        and flown from that time if it keeps every limit there; if not, the leg is
        planned again (:meth:`plan_leg`) for departure ``DEPARTURE_SLACK`` × the last
        plan's compute later, up to ``DEPARTURE_REPLANS`` times, after which the leg is
        infeasible (its edge is closed) with a note that says why.
        """
        compute = 0.0
        for _ in range(DEPARTURE_REPLANS + 1):
            ready = self.clock + self.wait(tamp_compute, opp_compute + compute)
            if ready <= leg.problem.start_time:
                return leg, compute
            try:
                moved = self.leg_at(leg.problem, ready)
            except ProblemError:
                moved = None
            if moved is not None:
                evaluation = moved.evaluate(leg.solution, state=False)
                if evaluation["feasible"]:
                    return leg._replace(problem=moved, time=evaluation["time"],
                                        violations=dict(evaluation["violations"])), compute
            later = ready + DEPARTURE_SLACK * leg.compute
            try:
                problem = self.leg_at(leg.problem, later)
            except ProblemError as error:
                return self.unplannable(goal, error), compute
            leg = self.plan_leg(goal, leg, problem=problem)
            compute += leg.compute
            if not leg.feasible:
                return leg, compute
        broken = ", ".join(f"{name} {value:.3g}" for name, value in leg.violations.items() if value)
        note = (f"no plan of the leg {self.node}-{goal} keeps the limits at the time the vehicle "
                f"is ready to leave, t = {ready:.0f} s ({broken or 'planned for a later departure'})")
        return leg._replace(feasible=False, note=note), compute

    def hold(self, leg: PlannedLeg, reserve: float, tamp_compute: float, opp_compute: float) -> bool:
        """Hold here until the first scheduled current-map update that ``leg``, flown from
        here when the vehicle is ready, would still be in flight at, when the hold takes at
        most ``MissionSettings.update_hold`` of the budget and the way home through ``leg`` (its
        planned time, then ``reserve`` s) still fits the budget after it; ``True`` when the
        vehicle held (the clock is then the update's time).

        While it holds, the vehicle follows no path (it loiters, as while it waits for its
        planners), so no limit of a path applies. The planners' compute made here so far
        is waited for inside the hold; it is charged to the leg finally flown from here,
        whose ``wait`` includes the hold.
        """
        ready = self.clock + self.wait(tamp_compute, opp_compute)
        depart = max(ready, leg.problem.start_time)
        update = min((t for t in self.scenario.update_times if depart < t < depart + leg.time), default=None)
        if (update is None or update - ready > self.settings.update_hold * self.scenario.budget
                or update + leg.time + reserve > self.scenario.budget):
            return False
        tamp, opp = self.held_compute
        self.held_compute = (tamp + tamp_compute, opp + opp_compute)
        self.held += update - ready
        self.progress(f"holding at waypoint {self.node} from t = {ready:.0f} s for the current-map "
                      f"update at t = {update:.0f} s")
        self.clock = update
        self.sense(self.scenario.waypoints[self.node], update)
        return True

    def leg_at(self, problem: TrajectoryProblem, start_time: float) -> TrajectoryProblem:
        """``problem`` departing at ``start_time`` (s) in the map sensed then; raises
        :class:`~riimpii.errors.ProblemError` when its start is inside an obstacle's disc then."""
        return dataclasses.replace(problem, start_time=start_time,
                                   current=self.scenario.sensed_current(start_time))

    def seed_plan(self, goal: int, current: CurrentField) -> PlannedLeg | None:
        """The leg to ``goal`` from the current node and clock in ``current``, planned
        without a search: OPP's warm start (:meth:`warm_start`) when it keeps the
        tightened limits (:meth:`with_margin`), else ``None`` (also when the leg cannot
        be posed, which :meth:`plan_leg` then reports).

        OPP's search starts from that warm start and keeps its best plan (the
        metaheuristics do), so OPP's own plan of the leg keeps those limits too and is
        no slower (the Eq. 10 cost of a plan that keeps them is its time): one
        evaluation stands in for a search.
        """
        started = time.perf_counter()
        try:
            problem = self.leg_problem(goal, current)
        except ProblemError:
            return None
        warm = self.warm_start(problem, None, goal)
        if warm is None:
            return None
        evaluation = self.with_margin(problem).evaluate(warm, state=False)
        if not evaluation["feasible"]:
            return None
        return PlannedLeg(problem, warm, evaluation["time"], time.perf_counter() - started, "feasible")

    def leg_options(self, name: str, options: Mapping[str, Any]) -> dict[str, Any]:
        """``options`` of the trajectory backend ``name`` with ``stall_generations`` set to
        ``MissionSettings.leg_stall`` where the backend has that option and they leave it unset."""
        stall = self.settings.leg_stall
        fields = getattr(get_backend(name, "trajectory").Options, "__dataclass_fields__", {})
        if stall is None or "stall_generations" not in fields or "stall_generations" in options:
            return dict(options)
        return {**options, "stall_generations": stall}

    def check_options(self, name: str, options: Mapping[str, Any]) -> dict[str, Any]:
        """``options`` of the trajectory backend ``name`` with ``CHECK_BUDGET_FACTOR`` of
        its iterations (its ``iteration_option``; unchanged without one)."""
        backend = get_backend(name, "trajectory")
        if backend.iteration_option is None:
            return dict(options)
        own = {key: value for key, value in options.items() if key not in SOLVE_KEYWORDS}
        iterations = getattr(resolve_options(backend.Options, own, name), backend.iteration_option)
        return {**options, backend.iteration_option: max(1, math.ceil(CHECK_BUDGET_FACTOR * iterations))}

    def close_edge(self, leg: PlannedLeg) -> float:
        """Close the edge of ``leg``, which no plan could fly within the limits, and re-route
        from the current node without it; returns compute s."""
        a, b = int(self.node), int(self.plan[1])
        self.closed.add((min(a, b), max(a, b)))
        broken = ", ".join(f"{name} {value:.3g}" for name, value in leg.violations.items() if value)
        reason = (f"edge {a}-{b} closed: {leg.note}" if leg.note else
                  f"edge {a}-{b} closed: none of {len(leg.attempts)} plans keeps the limits "
                  f"in the sensed ocean (best: {broken})")
        return self.route(reason, closed=[a, b], attempts=leg.attempts)

    def take_reserve(self, tried: set[int]) -> bool:
        """Follow the fastest known way home from here, once per first hop at a waypoint;
        ``True`` when the next leg changed (it has to be planned)."""
        path = self.reserve()
        if path is None or path[1] in tried:
            return False
        tried.add(path[1])
        if path == self.plan:
            return False
        changed = path[1] != self.plan[1]
        remaining = self.scenario.budget - self.clock
        self.set_plan(path, PlanRecord(
            time=self.clock, node=self.node, reason=f"the re-routes at this waypoint found no route "
            f"that fits the {remaining:.0f} s left: the fastest known way home", status="reserve",
            route=path, expected_time=0.0, compute=0.0))
        return changed

    def no_way_home(self) -> str:
        """Why no way from the current node reaches the end in time (the ``infeasible`` note)."""
        if self.stop_note:
            return self.stop_note
        scenario = self.scenario
        where = "the start" if self.node == scenario.start and not self.legs else f"waypoint {self.node}"
        closed = (f" ({len(self.closed)} edges closed: no plan kept the limits in the sensed ocean)"
                  if self.closed else "")
        path = self.reserve()
        if path is None:
            return (f"no way from {where} to the end {scenario.end}: no open edge of the waypoint "
                    f"graph leads there{closed}")
        expected = self.reserve_time(self.node)
        if expected >= UNREACHABLE_FACTOR * scenario.budget:
            return (f"no way from {where} to the end {scenario.end}: every way meets a current "
                    f"stronger than the vehicle{closed}")
        return (f"the fastest expected way from {where} to the end takes {expected:.0f} s, more than "
                f"the {scenario.budget - self.clock:.0f} s left of the budget{closed}")

    def fly(self, leg: PlannedLeg, tamp_compute: float, opp_compute: float) -> None:
        """Wait for the planners (Eq. 11) and for the departure the leg was planned for
        (:meth:`departing`), then fly the leg through the true ocean, with the OPP online
        inside it (:func:`riimpii.mission.online.fly_leg`).

        A leg the vehicle turned back on ends at its first waypoint: its edge is closed
        and the mission re-routes from there (its TAMP compute charged on the next leg);
        a leg it stopped on ends the mission (``stop_note`` says where and why).
        """
        goal = self.plan[1]
        depart = max(self.clock + self.wait(tamp_compute, opp_compute), leg.problem.start_time)
        flight = fly_leg(self, leg, goal, depart)
        flown = flight.evaluation
        edge = (min(self.node, goal), max(self.node, goal))
        self.legs.append(LegRecord(
            start=self.node, goal=goal if flight.reached is None else flight.reached, start_time=depart,
            expected_time=float(self.plan_arrivals[1] - self.plan_arrivals[0]),
            planned_time=leg.time, flown_time=flown["time"], wait=depart - self.arrived,
            tamp_compute=tamp_compute + self.held_compute[0], opp_compute=opp_compute + self.held_compute[1],
            opp_status=leg.status,
            feasible=flown["feasible"], cost=flown["cost"], violations=flown["violations"],
            planned_feasible=leg.feasible, attempts=leg.attempts,
            prize=self.tasks.pop(edge, 0.0) if flight.reached == goal else 0.0,
            kept_up=not self.legs or opp_compute <= self.legs[-1].flown_time,
            samples=flown["samples"],
            samples_lonlat=self.scenario.lonlat(flown["samples"]) if self.scenario.report_lonlat else None,
            replans=tuple(flight.replans), hold=self.held,
        ))
        self.clock = self.arrived = depart + flown["time"]
        self.held, self.held_compute = 0.0, (0.0, 0.0)
        if flight.reached != goal:
            a, b = int(self.node), int(goal)
            if flight.reached is None:
                self.stop_note = flight.note
                self.plan, self.plan_arrivals = [self.node], [self.clock]
                return
            self.closed.add(edge)
            self.carried_compute += self.route(
                f"edge {a}-{b} closed: {flight.replans[-1]['reason']}", closed=[a, b])
            return
        last = flight.segment
        points = np.asarray(last.solution.get("control_points", np.zeros((0, 3))))
        if len(points) == self.settings.n_control:  # a remainder with a heading point has one more
            self.previous_leg = (last.problem, points)
        self.estimates[self.node, goal] = flown["time"]
        self.node = goal
        self.visited.append(goal)
        self.plan = self.plan[1:]
        self.plan_arrivals = self.plan_arrivals[1:]

    def after_leg(self) -> float:
        """On arrival: re-estimate the edges if the current map changed or the sonar
        detected an obstacle since they were estimated, and re-route when a rule gives a
        reason (Eq. 11); returns compute s."""
        scenario = self.scenario
        sensed = sum(1 for t in scenario.update_times if t <= self.clock)
        changed = sensed != self.sensed_map
        self.sensed_map = sensed
        if changed or self.detected != self.estimated_with:
            self.estimate_edges()
        reason = self.replan_reason(map_changed=changed)
        carried, self.carried_compute = self.carried_compute, 0.0
        return carried + (0.0 if reason is None else self.route(reason))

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

    def wait(self, tamp_compute: float, opp_compute: float) -> float:
        """Seconds the vehicle waits here for its planners before the next leg (Eq. 11;
        0 unless ``count_compute``)."""
        if not self.settings.count_compute:
            return 0.0
        previous = self.legs[-1].flown_time if self.legs else None
        return planning_wait(tamp_compute, opp_compute, previous, self.settings.concurrent_planning)

    def report(self, status: str, note: str = "") -> MissionReport:
        return MissionReport(
            status=status, note=note, seed=self.seeds.entropy, tamp=self.settings.tamp,
            opp=self.settings.opp, budget=self.scenario.budget, elapsed=self.clock,
            legs=tuple(self.legs), plans=tuple(self.plans), route=tuple(self.visited),
            settings=self.settings.to_dict(), scenario=self.scenario.to_dict(),
        )


def _warm_from(solution: Mapping[str, Any], problem: TrajectoryProblem) -> dict[str, Any] | None:
    """``solution`` as a warm start for ``problem``'s searches: its control points when it
    has ``problem.n_control`` of them (a polyline or another count cannot be coded)."""
    points = solution.get("control_points")
    if points is None or np.shape(points) != (problem.n_control, 3):
        return None
    return {"control_points": np.asarray(points, dtype=float).tolist()}


def _offers_trajectories(name: str) -> bool:
    """``name`` is a registered, installed backend that plans trajectories."""
    if name not in backends():
        return False
    try:
        get_backend(name, "trajectory")
    except RiimpiiError:
        return False
    return True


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
    warm_up: bool = True,
) -> MissionReport:
    """Fly one mission; every planner call gets a seed spawned from ``seed``.

    ``warm_up``: first compile the kernels the mission's planners run
    (:func:`riimpii.mission.warmup.warm_up`, once per process), so that no compile time
    is charged on the mission clock.
    """
    settings = (settings or MissionSettings()).resolved()
    sequence = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    if warm_up:
        from riimpii.mission import warmup  # imports this module

        warmup.warm_up(scenario, settings)
    return _Mission(scenario, settings, sequence, progress).run()

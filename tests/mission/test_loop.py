"""The closed-loop mission: invariants re-checked independently from the report."""

from __future__ import annotations

import itertools
import json
import math
from unittest import mock

import numpy as np
import pytest

from riimpii.api import solve
from riimpii.io import dumps
from riimpii.mission.loop import MissionSettings, expected_times, run_mission
from riimpii.mission.report import MissionReport
from riimpii.mission.rules import DEFAULT_RULES
from riimpii.mission.scenario import MissionScenario, generate_mission_scenario
from riimpii.models.currents import LinearCurrent
from riimpii.problems.trajectory import TrajectoryProblem

FAST = MissionSettings(tamp="greedy", opp="straight", count_compute=False)


def without_timings(report: MissionReport) -> dict:
    """The report less what the wall clock measures, as its JSON text reads back."""
    return json.loads(dumps(report.without_timings()))


@pytest.fixture(scope="module")
def scenario() -> MissionScenario:
    return generate_mission_scenario(seed=3, n_waypoints=16, n_tasks=10)


@pytest.fixture(scope="module")
def report(scenario) -> MissionReport:
    return run_mission(scenario, FAST, seed=5)


def test_report_invariants_hold_on_independent_reevaluation(scenario, report):
    assert report.status == "completed"
    assert report.elapsed <= report.budget
    legs = report.legs
    # the legs join start to end and the route is elementary
    assert legs[0].start == scenario.start and legs[-1].goal == scenario.end
    assert all(a.goal == b.start for a, b in itertools.pairwise(legs))
    assert len(set(report.route)) == len(report.route)
    # the clock: each leg starts when the previous one ended
    for a, b in itertools.pairwise(legs):
        assert b.start_time == pytest.approx(a.start_time + a.flown_time + b.wait)
    # prize = sum over flown task edges
    tasks = {(min(int(i), int(j)), max(int(i), int(j))): w for i, j, w in scenario.tasks}
    flown = {(min(leg.start, leg.goal), max(leg.start, leg.goal)) for leg in legs}
    assert report.prize == pytest.approx(sum(w for edge, w in tasks.items() if edge in flown))
    # every recorded sample in water, outside every obstacle's disc at its time
    land, obstacles = scenario.land, scenario.obstacles
    for leg in legs:
        samples = np.asarray(leg.samples)
        assert np.allclose(samples[0, :3], scenario.waypoints[leg.start])
        assert np.allclose(samples[-1, :3], scenario.waypoints[leg.goal])
        assert samples[-1, 3] - samples[0, 3] == pytest.approx(leg.flown_time)
        if leg.violations["collision"] == 0:
            assert np.all(land.signed_distance(samples[:, :2]) >= 0)
            assert np.all(obstacles.clearance(samples[:, :3], samples[:, 3]) >= 0)


def test_flown_times_are_the_evaluator_in_the_true_ocean(scenario, report):
    leg = report.legs[1]
    start, goal = scenario.waypoints[leg.start], scenario.waypoints[leg.goal]
    problem = TrajectoryProblem(start=start, goal=goal, current=scenario.true_current, land=scenario.land,
                                obstacles=scenario.obstacles, start_time=leg.start_time)
    waypoints = np.asarray(leg.samples)[1:-1, :3]
    assert problem.evaluate({"waypoints": waypoints.tolist()})["time"] == pytest.approx(leg.flown_time,
                                                                                       rel=1e-9)


def test_same_seed_same_mission(scenario, report):
    again = run_mission(scenario, FAST, seed=5)
    assert without_timings(again) == without_timings(report)


def test_report_round_trips_and_replays_from_its_scenario(report):
    data = json.loads(dumps(report.to_dict()))
    assert MissionReport.from_dict(data).to_dict() == data
    for key in ("seed", "tamp", "opp", "budget", "elapsed", "residual", "prize", "tasks_completed",
                "replans", "route", "legs", "scenario"):
        assert key in data
    leg = data["legs"][0]
    for key in ("from", "to", "start_time", "expected_time", "flown_time", "tamp_compute", "opp_compute",
                "feasible", "violations", "samples"):
        assert key in leg
    rebuilt = MissionScenario.from_dict(data["scenario"])
    assert without_timings(run_mission(rebuilt, FAST, seed=5)) == without_timings(report)


def test_budget_too_small_is_infeasible_without_flight(scenario):
    import dataclasses

    tiny = dataclasses.replace(scenario, budget=10.0)
    report = run_mission(tiny, FAST, seed=1)
    assert report.status == "infeasible" and report.legs == () and report.elapsed == 0


def test_expected_times_follow_the_ground_speed_rule(scenario):
    import dataclasses

    uniform = dataclasses.replace(scenario, currents=((0.0, LinearCurrent(offset=(0.5, 0.0))),))
    times = expected_times(uniform, uniform.currents[0][1], 0.0)
    a, b = uniform.waypoints[0], uniform.waypoints[1]
    tangent = (b - a) / np.linalg.norm(b - a)
    along = 0.5 * tangent[0]
    s = along + np.sqrt(4.0 - 0.25 + along**2)
    assert times[0, 1] == pytest.approx(np.linalg.norm(b - a) / s)
    assert times[0, 0] == 0


def test_waypoint_on_land_is_refused(scenario):
    import dataclasses

    from riimpii import ProblemError

    land_cell = np.argwhere(scenario.land.land)[len(np.argwhere(scenario.land.land)) // 2]
    point = [(land_cell[1] + 0.5) * 10.0, (land_cell[0] + 0.5) * 10.0, 10.0]
    waypoints = scenario.waypoints.copy()
    waypoints[3] = point
    with pytest.raises(ProblemError, match=r"^waypoints\[3\]: .* is on land"):
        dataclasses.replace(scenario, waypoints=waypoints)


def test_embedded_default_is_the_seed_1_world():
    from riimpii.mission.scenario import default_mission_scenario

    assert (default_mission_scenario().to_dict()
            == generate_mission_scenario(seed=1, max_current=math.inf, depth=(5.0, 60.0)).to_dict())


@pytest.mark.parametrize(("value", "message"), [
    (0, r"^replan_iter: must be >= 1 or None, got 0$"),
    (2.5, r"^replan_iter: expected an integer, got "),
    (True, r"^replan_iter: expected an integer, got a boolean$"),
])
def test_replan_iter_is_validated(value, message):
    from riimpii import OptionError

    with pytest.raises(OptionError, match=message):
        MissionSettings(tamp="greedy", opp="straight", replan_iter=value).resolved()


def test_a_leg_search_stops_after_leg_stall_generations_unless_told_otherwise(scenario):
    """``leg_stall`` becomes the ``stall_generations`` of every backend in a leg's chain that
    has the option; a backend without it, ``opp_options`` that set it, and ``None`` keep theirs.
    A DE leg then stops on stall well before its 100 generations, at the same plan quality."""
    from riimpii.mission.loop import LEG_STALL, _Mission

    mission = _Mission(scenario, MissionSettings(tamp="greedy", opp="de").resolved(),
                       np.random.SeedSequence(0), None)
    assert mission.leg_options("de", {"max_iter": 50}) == {"max_iter": 50, "stall_generations": LEG_STALL}
    assert mission.leg_options("pso", {}) == {"stall_generations": LEG_STALL}
    assert mission.leg_options("de", {"stall_generations": None}) == {"stall_generations": None}
    assert mission.leg_options("straight", {}) == {} and mission.leg_options("lattice", {}) == {}
    unset = _Mission(scenario, MissionSettings(tamp="greedy", opp="de", leg_stall=None).resolved(),
                     np.random.SeedSequence(0), None)
    assert unset.leg_options("de", {}) == {}
    results = []

    def recorded(*args, **kwargs):
        results.append(solve(*args, **kwargs))
        return results[-1]

    mission.route("start")
    with mock.patch("riimpii.mission.loop.solve", recorded):
        mission.plan_leg(mission.plan[1], None)
    assert results[0].stop_reason == "stall" and len(results[0].history) - 1 < 100
    assert results[0].evaluation["feasible"]


def test_a_reroute_starts_from_the_plan_and_never_loses_its_prize(scenario):
    """Re-routing from an unchanged state with a one-generation budget keeps the plan's prize.

    The first plan has the GA's full budget; the re-route gets ``replan_iter=1``. Only
    the warm start (the rest of the plan, kept by the elitist survival) makes the
    re-route at least as good; a cold one-generation GA falls short.
    """
    from riimpii.mission.loop import _Mission

    settings = MissionSettings(tamp="ga", opp="straight", count_compute=False, replan_iter=1,
                               tamp_options={"population": 20, "max_iter": 60}).resolved()
    mission = _Mission(scenario, settings, np.random.SeedSequence(2), None)
    mission.route("start")
    planned = list(mission.plan)

    def prize(route):
        tasks = {(min(int(i), int(j)), max(int(i), int(j))): w for i, j, w in scenario.tasks}
        return sum(tasks.get((min(a, b), max(a, b)), 0.0) for a, b in itertools.pairwise(route))

    mission.route("again")
    assert mission.plan_arrivals[-1] <= scenario.budget
    assert prize(mission.plan) >= prize(planned) > 0
    cold = MissionSettings(tamp="ga", opp="straight", count_compute=False,
                           tamp_options={"population": 20, "max_iter": 1, "local_search": False}).resolved()
    fresh = _Mission(scenario, cold, np.random.SeedSequence(2), None)
    fresh.route("start")
    assert prize(fresh.plan) < prize(planned)


def test_being_late_on_a_plan_that_fits_keeps_it_and_gaining_time_reroutes(scenario):
    """After a leg: late but fitting → no re-route, plan unchanged; early or overrunning → re-route."""
    import dataclasses

    from riimpii.mission.loop import _Mission

    settings = MissionSettings(tamp="greedy", opp="straight", count_compute=False,
                               replan_threshold=30.0).resolved()
    world = dataclasses.replace(scenario, currents=scenario.currents[:1])  # no map update

    def after_one_leg(lateness: float) -> tuple[_Mission, list[int], list[float]]:
        mission = _Mission(world, settings, np.random.SeedSequence(0), None)
        mission.route("start")
        plan, arrivals = list(mission.plan), list(mission.plan_arrivals)
        mission.node, mission.clock = plan[1], arrivals[1] + lateness  # as if the leg were flown
        mission.visited.append(plan[1])
        mission.plan, mission.plan_arrivals = plan[1:], arrivals[1:]
        mission.after_leg()
        return mission, plan[1:], arrivals[1:]

    slack = world.budget - after_one_leg(0.0)[2][-1]
    assert slack > 2 * settings.replan_threshold  # the greedy plan leaves room to be late
    late, plan, arrivals = after_one_leg(slack / 2)
    assert len(late.plans) == 1 and late.plan == plan and late.plan_arrivals == arrivals
    early, _, _ = after_one_leg(-2 * settings.replan_threshold)
    assert len(early.plans) == 2 and early.plans[-1].reason.startswith("drift -60 s")
    overrun, _, _ = after_one_leg(slack + 1.0)
    assert len(overrun.plans) == 2 and "the plan overruns by 1 s" in overrun.plans[-1].reason


def test_a_leg_planned_again_at_the_same_waypoint_starts_from_its_earlier_plan(monkeypatch):
    """A re-route that keeps the next goal (an overrun, or here a rule that asks once per
    waypoint) asks OPP for the same leg again.

    The second call gets the first plan as its warm start, so DE (elitist per
    individual) returns a plan at least as good; a leg is never planned cold twice.
    A plan the fallback chain followed (other backends or options: the kept plan is
    then the chain's best) starts no pair.
    """
    import riimpii.mission.loop as mission_module

    calls: dict[tuple, list] = {}
    real_solve = mission_module.solve

    def recording_solve(problem, backend, **kwargs):
        result = real_solve(problem, backend, **kwargs)
        if problem.kind == "trajectory":
            key = (tuple(problem.start), tuple(problem.goal), problem.start_time)
            own = backend == "de" and kwargs.get("max_iter") == 10 and "frame" not in kwargs
            calls.setdefault(key, []).append((kwargs["warm_start"], result, own))
        return result

    monkeypatch.setattr(mission_module, "solve", recording_solve)
    asked: set[int] = set()

    def once_per_waypoint(state):
        """Re-route once at each waypoint, after its first plan of the next leg."""
        if state.next_leg_time is None or state.node in asked:
            return None
        asked.add(state.node)
        return "again"

    settings = MissionSettings(tamp="ga", opp="de", count_compute=False,
                               tamp_options={"population": 20, "max_iter": 30},
                               opp_options={"population": 10, "max_iter": 10},
                               replan_rules=(*DEFAULT_RULES, once_per_waypoint))
    for world_seed in range(3, 11):  # small worlds and tiny budgets overrun often
        world = generate_mission_scenario(seed=world_seed, n_waypoints=12, n_tasks=8)
        asked.clear()
        run_mission(world, settings, seed=5)
        repeated = [[(a[:2], b[:2])] for attempts in calls.values()
                    for a, b in itertools.pairwise(attempts) if a[2] and b[2]]
        if repeated:
            break
    assert repeated, "no leg was planned twice: the cases no longer test the retry"
    for attempts in repeated:
        for (_, first), (warm, again) in attempts:
            assert warm == first.solution
            (violation, cost), (first_violation, first_cost) = [
                (r.evaluation["violation"], r.evaluation["cost"]) for r in (again, first)]
            # feasibility first, then cost, as DE's best is kept (to the rounding of the warm
            # start's round trip through the search's coding)
            assert violation < first_violation or (
                violation == first_violation and cost <= first_cost * (1 + 1e-12))


def test_a_mission_plans_on_a_forecast_file_and_flies_another(scenario, tmp_path):
    """``forecast`` is what every leg is planned on; ``currents`` is the ocean flown."""
    xarray = pytest.importorskip("xarray")
    x0, y0, x1, y1 = scenario.window.bounds
    x, y = np.linspace(x0, x1, 6), np.linspace(y0, y1, 5)
    for name, u in (("forecast.nc", 0.4), ("truth.nc", -0.4)):
        xarray.Dataset({"u": (("y", "x"), np.full((5, 6), u), {"units": "m/s"}),
                        "v": (("y", "x"), np.zeros((5, 6)), {"units": "m/s"})},
                       coords={"x": x, "y": y}).to_netcdf(tmp_path / name, engine="scipy")
    data = scenario.to_dict()
    data["currents"] = [{"time": 0.0, "field": {"type": "grid", "path": "truth.nc"}}]
    data["forecast"] = {"type": "grid", "path": "forecast.nc"}
    world = MissionScenario.from_dict(data, base_dir=tmp_path)
    assert world.sensed_current(5000.0) is world.forecast and world.update_times == ()
    assert MissionScenario.from_dict(world.to_dict(), base_dir=tmp_path).to_dict() == world.to_dict()
    leg = run_mission(world, FAST, seed=5).legs[0]
    start, goal = world.waypoints[leg.start], world.waypoints[leg.goal]
    waypoints = {"waypoints": np.asarray(leg.samples)[1:-1, :3].tolist()}
    flown = {}
    for name, field in (("forecast", world.forecast), ("truth", world.true_current)):
        problem = TrajectoryProblem(start=start, goal=goal, current=field, land=world.land,
                                    obstacles=world.obstacles, start_time=leg.start_time)
        flown[name] = problem.evaluate(waypoints)["time"]
    assert flown["truth"] == pytest.approx(leg.flown_time, rel=1e-9)
    assert flown["forecast"] != pytest.approx(leg.flown_time, rel=1e-3)

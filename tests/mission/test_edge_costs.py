"""The TAMP's edge times from the sensed ocean: the water lattice and the leg windows it gives."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from riimpii.mission.edge_costs import LATTICE_SPACING, WaterLattice, edge_costs
from riimpii.mission.loop import MissionSettings, _Mission, run_mission
from riimpii.mission.scenario import MissionScenario
from riimpii.models.bspline import evaluate_curves, fit_interior_points
from riimpii.models.coastline import WHITSUNDAY_WINDOW
from riimpii.models.currents import LinearCurrent, StillWater
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.models.vehicle import Vehicle

WEST, EAST = (4300.0, 6700.0, 10.0), (5950.0, 6700.0, 10.0)
"""Two waypoints either side of the island at x 4.8–5.4 km, y 5.9–7.6 km of the default window."""
OPEN_WATER = (1000.0, 6000.0, 10.0), (3500.0, 6000.0, 10.0)
"""Two waypoints whose straight line stays in water."""


def densify(path: np.ndarray, step: float = 2.0) -> np.ndarray:
    """Points every ``step`` metres or less along a polyline (n, 2)."""
    pieces = []
    for a, b in itertools.pairwise(path):
        fractions = np.linspace(0.0, 1.0, max(2, math.ceil(np.linalg.norm(b - a) / step) + 1))
        pieces.append(a + fractions[:, None] * (b - a))
    return np.concatenate(pieces)


def scenario_with(waypoints, currents=None, vehicle=None) -> MissionScenario:
    """A world on the default window with a task on edge 0–1 (still water by default)."""
    return MissionScenario(window=WHITSUNDAY_WINDOW, waypoints=np.array(waypoints), start=0, end=1,
                           tasks=[[0, 1, 20.0]], currents=currents or ((0.0, StillWater()),),
                           vehicle=vehicle or Vehicle())


def ground_speed_along(current: np.ndarray, tangent: np.ndarray, speed: float) -> float:
    """Closed form s = c·t + sqrt(V² − |c|² + (c·t)²)."""
    along = float(current @ tangent)
    return along + math.sqrt(speed**2 - float(current @ current) + along**2)


@pytest.fixture(scope="module")
def island() -> MissionScenario:
    return scenario_with([WEST, EAST, (4300.0, 5000.0, 10.0)])


def test_an_island_edge_follows_the_water(island):
    land = island.land
    a, b = island.waypoints[0, :2], island.waypoints[1, :2]
    assert land.is_land(densify(np.array([a, b]))).any()  # the straight line crosses the island
    costs = edge_costs(island.waypoints, island.vehicle, StillWater(), 0.0, island.window.bounds, land)
    path = costs.path(0, 1)
    assert np.allclose(path[0], a) and np.allclose(path[-1], b)
    assert land.signed_distance(densify(path)).min() >= 0
    straight = np.linalg.norm(b - a) / island.vehicle.speed
    length = np.linalg.norm(np.diff(path, axis=0), axis=-1).sum()
    assert costs.times[0, 1] > straight
    assert costs.times[0, 1] == pytest.approx(length / island.vehicle.speed)
    assert costs.path(1, 0)[0] == pytest.approx(b)


def test_the_leg_window_holds_the_water_path_and_the_flown_leg_goes_around(island):
    settings = MissionSettings(tamp="greedy", opp="de", opp_options={"population": 30, "max_iter": 40},
                               count_compute=False).resolved()
    mission = _Mission(island, settings, np.random.SeedSequence(2), None)
    path = mission.water_path(1)
    problem = mission.leg_problem(1, StillWater())
    assert np.all(path >= problem.bounds_low) and np.all(path <= problem.bounds_high)
    height = problem.bounds_high[1] - problem.bounds_low[1]
    assert height == pytest.approx(np.ptp(path[:, 1]) + 2 * settings.leg_padding)  # the margin
    warm = np.asarray(mission.warm_start(problem, None, 1)["control_points"])
    curve = evaluate_curves(problem._polygons(warm[None]), 400)[0]
    assert island.land.signed_distance(curve[:, :2]).min() > 0  # the seed itself goes around

    report = run_mission(island, settings, seed=2)
    leg = next(leg for leg in report.legs if (leg.start, leg.goal) == (0, 1))
    samples = np.asarray(leg.samples)
    assert leg.violations["collision"] == 0
    assert island.land.signed_distance(densify(samples[:, :2])).min() >= 0
    assert leg.flown_time > np.linalg.norm(samples[-1, :2] - samples[0, :2]) / island.vehicle.speed


def test_an_edge_with_no_water_path_is_missing_from_the_graph(island):
    wall = np.zeros((100, 100), dtype=bool)
    wall[:, 48:52] = True  # a north-south wall of land splits the map at x = 4.8–5.2 km
    land = LandMask(wall, island.window.bounds, 100.0)
    costs = edge_costs(island.waypoints, island.vehicle, StillWater(), 0.0, island.window.bounds, land)
    assert math.isinf(costs.times[0, 1]) and math.isinf(costs.times[1, 0])
    assert len(costs.path(0, 1)) == 0
    assert np.isfinite(costs.times[0, 2]) and costs.reachable[0, 2] and not costs.reachable[0, 1]
    assert [0, 1] not in costs.edges().tolist() and [0, 2] in costs.edges().tolist()

    mission = _Mission(island, MissionSettings(tamp="greedy", opp="straight").resolved(),
                       np.random.SeedSequence(0), None)
    assert [0, 1] in _graph_edges(mission)  # the island's water lets the edge go around
    mission.lattice = WaterLattice.build(island.waypoints, island.window.bounds, land)
    mission.estimate_edges()
    assert [0, 1] not in _graph_edges(mission) and [0, 2] in _graph_edges(mission)


def _graph_edges(mission: _Mission) -> list[list[int]]:
    """TAMP's edges from waypoint 0, as waypoint pairs."""
    problem, index, _ = mission.graph(0)
    return sorted(sorted([int(index[i]), int(index[j])]) for i, j in problem.edges)


def test_no_heading_within_the_sway_limit_leaves_the_edge_out():
    # Cross-current 0.3 m/s on every heading but due north or south, and no sway allowed:
    # no path makes way east.
    world = scenario_with([OPEN_WATER[0], OPEN_WATER[1], (1000.0, 7000.0, 10.0)],
                          currents=((0.0, LinearCurrent(offset=(0.0, 0.3))),),
                          vehicle=Vehicle(max_sway=0.0))
    costs = edge_costs(world.waypoints, world.vehicle, world.currents[0][1], 0.0, world.window.bounds,
                       world.land)
    assert not costs.reachable[0, 1] and math.isinf(costs.times[0, 1])
    assert costs.reachable[0, 2]  # due north: no cross-current
    assert costs.times[0, 2] == pytest.approx(1000.0 / (2.0 + 0.3))
    assert costs.times[2, 0] == pytest.approx(1000.0 / (2.0 - 0.3))


def test_a_map_update_reprices_every_edge():
    strong = 1.5
    a, b = np.array(OPEN_WATER[0]), np.array(OPEN_WATER[1])
    along = (b - a)[:2] / np.linalg.norm((b - a)[:2])
    update = LinearCurrent(offset=tuple(strong * along))
    # a later update keeps the ocean able to change, so the estimates keep time_margin
    world = scenario_with([a, b, (1000.0, 5000.0, 10.0)],
                          currents=((0.0, StillWater()), (100.0, update), (5000.0, update)))
    settings = MissionSettings(tamp="greedy", opp="straight").resolved()
    mission = _Mission(world, settings, np.random.SeedSequence(0), None)
    length = float(np.linalg.norm(b - a))
    assert mission.estimates[0, 1] == pytest.approx(settings.time_margin * length / 2.0)
    mission.clock = 150.0
    mission.after_leg()
    assert mission.estimates[0, 1] == pytest.approx(settings.time_margin * length / (2.0 + strong))
    assert mission.estimates[1, 0] == pytest.approx(settings.time_margin * length / (2.0 - strong))


def test_uniform_current_on_open_water_meets_the_straight_line_closed_form():
    rng = np.random.default_rng(4)
    bounds = (0.0, 0.0, 6000.0, 5000.0)
    points = np.column_stack([rng.uniform(0.0, 6000.0, 12), rng.uniform(0.0, 5000.0, 12), np.full(12, 10.0)])
    vehicle = Vehicle()
    flow = np.array([0.24, -0.18])  # 0.3 m/s: below the sway limit, so every heading is allowed
    current = LinearCurrent(offset=tuple(flow))
    V, u = vehicle.speed, float(np.linalg.norm(flow))
    exact = np.zeros((12, 12))
    for i, j in np.ndindex(12, 12):
        if i != j:
            delta = (points[j] - points[i])[:2]
            exact[i, j] = np.linalg.norm(delta) / ground_speed_along(flow, delta / np.linalg.norm(delta), V)

    with_direct = edge_costs(points, vehicle, current, 0.0, bounds)
    np.testing.assert_allclose(with_direct.times, exact, rtol=1e-9, atol=1e-9)

    # The lattice alone: a path between grid vertices is at most R times the straight
    # line's time (the water-frame headings of neighbouring arcs differ by at most γ),
    # and the short connections add at most (1 + R) √2 h / (V − u).
    lattice = edge_costs(points, vehicle, current, 0.0, bounds, direct=False).times
    gamma = math.atan(0.5) * (1.0 + u / math.sqrt(V**2 - u**2))
    ratio = 1.0 / (1.0 - (1.0 - math.cos(gamma / 2.0)) * V / (V - u))
    slack = (1.0 + ratio) * math.sqrt(2.0) * LATTICE_SPACING / (V - u)
    off = ~np.eye(12, dtype=bool)
    assert np.all(lattice[off] >= exact[off] * (1 - 1e-12))
    assert np.all(lattice[off] <= ratio * exact[off] + slack)
    long = off & (exact > 1500.0)
    assert np.median(lattice[long] / exact[long]) < 1.05


def test_a_fitted_spline_reproduces_a_polyline():
    line = np.array([[0.0, 0.0, 5.0], [1000.0, 0.0, 5.0]])
    fitted = fit_interior_points(line, 6)
    polygon = np.concatenate([line[:1], fitted, line[1:]])
    samples = evaluate_curves(polygon[None], 101)[0]
    np.testing.assert_allclose(samples[:, 0], np.linspace(0.0, 1000.0, 101), atol=1e-6)  # uniform speed
    corner = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]])
    polygon = np.concatenate([corner[:1], fit_interior_points(corner, 8), corner[-1:]])
    curve = evaluate_curves(polygon[None], 201)[0]
    distance = np.minimum(np.abs(curve[:, 1]) + np.maximum(curve[:, 0] - 1000.0, 0.0),
                          np.abs(curve[:, 0] - 1000.0) + np.maximum(-curve[:, 1], 0.0))
    assert distance.max() < 120.0  # the fit follows the corner within a tenth of a side


def test_an_edge_goes_around_a_known_disc_as_it_is_when_costed():
    a, b = OPEN_WATER
    bounds = (0.0, 4000.0, 4500.0, 8000.0)
    points = np.array([a, b])
    vehicle = Vehicle()
    straight = np.linalg.norm(np.subtract(b, a)[:2]) / vehicle.speed
    # a moving, growing disc that sits on the straight line at t = 1000 s
    moving = Obstacle(center=(2250.0, 6000.0 - 1000.0 * 0.5), radius=150.0, velocity=(0.0, 0.5),
                      growth=0.05, time=0.0)
    disc_then = 150.0 + 0.05 * 1000.0
    around = edge_costs(points, vehicle, StillWater(), 1000.0, bounds, obstacles=ObstacleSet((moving,)))
    path = densify(around.path(0, 1))
    gap = np.linalg.norm(path - [2250.0, 6000.0], axis=-1).min() - disc_then
    assert gap >= 0
    assert around.times[0, 1] > straight
    # at t = 0 the disc is 500 m south of the line and the direct arc is open
    before = edge_costs(points, vehicle, StillWater(), 0.0, bounds, obstacles=ObstacleSet((moving,)))
    assert before.times[0, 1] == pytest.approx(straight)
    # a sphere can be passed above or below: left to the OPP
    sphere = dataclasses.replace(moving, shape="sphere")
    assert edge_costs(points, vehicle, StillWater(), 1000.0, bounds,
                      obstacles=ObstacleSet((sphere,))).times[0, 1] == pytest.approx(straight)


def test_a_disc_across_the_only_channel_leaves_the_edge_out():
    a, b = OPEN_WATER
    bounds = (0.0, 5700.0, 4500.0, 6300.0)  # a 600 m wide strip of open water
    wall = Obstacle(center=(2250.0, 6000.0), radius=400.0)
    costs = edge_costs(np.array([a, b]), Vehicle(), StillWater(), 0.0, bounds, obstacles=ObstacleSet((wall,)))
    assert np.isinf(costs.times[0, 1]) and np.isinf(costs.times[1, 0])
    assert len(costs.path(0, 1)) == 0


def test_a_mission_whose_start_is_walled_in_by_a_disc_is_infeasible_before_flying():
    a, b = OPEN_WATER
    angles = np.linspace(0, 2 * math.pi, 8, endpoint=False)  # a ring of discs 600 m round the start
    ring = ObstacleSet(tuple(Obstacle(center=(a[0] + 600.0 * math.cos(angle), a[1] + 600.0 * math.sin(angle)),
                                      radius=260.0) for angle in angles))
    world = dataclasses.replace(scenario_with([a, b, (1000.0, 4500.0, 10.0)]), obstacles=ring)
    mission = _Mission(world, MissionSettings(tamp="greedy", opp="straight").resolved(),
                       np.random.SeedSequence(0), None)
    assert not any(0 in edge for edge in _graph_edges(mission))  # nothing leaves the start
    report = run_mission(world, MissionSettings(tamp="greedy", opp="straight", count_compute=False), seed=0)
    assert report.status == "infeasible" and report.legs == () and report.elapsed == 0
    assert report.note.startswith("no way from the start")


@pytest.mark.parametrize("strongest", [0.9, 0.45])
def test_the_sway_limit_holds_at_each_end_of_an_arc_not_only_at_its_middle(strongest):
    # a shear current north, v = k (x − 100): 0 at the west waypoint, ``strongest`` at
    # the east one, half of it at the middle (one chord: the 800 m arc is under a spacing)
    vehicle = Vehicle()
    k = strongest / 800.0
    current = LinearCurrent(offset=(0.0, -100.0 * k), gradient=((0.0, 0.0), (k, 0.0)))
    points = np.array([(100.0, 500.0, 10.0), (900.0, 500.0, 10.0)])
    costs = edge_costs(points, vehicle, current, 0.0, (0.0, 0.0, 1000.0, 1000.0), spacing=1000.0)
    assert 0.5 * strongest < vehicle.max_sway  # the middle alone would pass the arc
    if strongest > vehicle.max_sway:
        assert np.isinf(costs.times[0, 1]) and np.isinf(costs.times[1, 0])
    else:
        middle = 400.0 * k
        exact = 800.0 / math.sqrt(vehicle.speed**2 - middle**2)
        assert costs.times[0, 1] == pytest.approx(exact, rel=1e-12)
        assert costs.times[1, 0] == pytest.approx(exact, rel=1e-12)

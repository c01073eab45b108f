"""The compiled flight kernel agrees with the numpy reference evaluator, and its edge cases."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from riimpii import TrajectoryProblem
from riimpii.errors import PerformanceWarning, ProblemError, SolutionError
from riimpii.models.currents import (
    CurrentField,
    GridCurrent,
    GridTerm,
    KernelTerms,
    LambVortex,
    LambVortexField,
    LinearCurrent,
    LinearTerm,
    ScheduledCurrent,
    StillWater,
    SumCurrent,
    current_from_dict,
)
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.models.vehicle import Vehicle
from riimpii.problems.trajectory import VIOLATIONS

BOUNDS = {"low": [-1000, -3000, 0], "high": [7000, 3000, 100]}
RASTER = (-1000.0, -3000.0, 7000.0, 3000.0)
CURRENTS = ("still", "linear", "lamb", "sum", "step", "blend", "nested", "grid", "gridsum")
COMPARED = ("cost", "time", "violation", *VIOLATIONS)


def numpy_twin(problem: TrajectoryProblem) -> TrajectoryProblem:
    """The same problem, evaluated by the numpy reference path."""
    twin = copy.copy(problem)
    object.__setattr__(twin, "_world", None)
    return twin


def vortices(rng: np.random.Generator, count: int) -> LambVortexField:
    """Vortices of both signs, some near the leg and some far from it."""
    return LambVortexField(tuple(
        LambVortex(center=(rng.uniform(-4000, 10000), rng.uniform(-6000, 6000)),
                   strength=rng.choice([-1.0, 1.0]) * rng.uniform(200.0, 3000.0),
                   radius=rng.uniform(150.0, 2000.0))
        for _ in range(count)))


def grid_4d(rng: np.random.Generator) -> GridCurrent:
    """A current on (time, depth, y, x) over the leg's box: even x and time, uneven y and
    depth (both lookups), NaN cells (land) in one corner at every depth and near the bottom."""
    x = np.linspace(-1000.0, 7000.0, 17)
    y = np.sort(np.concatenate([[-3000.0, 3000.0], rng.uniform(-2900.0, 2900.0, 9)]))
    depth = np.array([0.0, 15.0, 40.0, 70.0, 100.0])
    time = np.linspace(-300.0, 4000.0, 5)
    shape = (len(time), len(depth), len(y), len(x))
    u, v = rng.uniform(-0.5, 0.5, shape), rng.uniform(-0.5, 0.5, shape)
    u[:, :, :3, :4] = v[:, :, :3, :4] = np.nan
    u[:, -1, 6:, 10:] = v[:, -1, 6:, 10:] = np.nan
    return GridCurrent(x, y, u, v, time=time, depth=depth)


def current_field(kind: str, rng: np.random.Generator):
    linear = LinearCurrent(offset=tuple(rng.uniform(-0.6, 0.6, 2)),
                           gradient=tuple(map(tuple, rng.uniform(-5e-5, 5e-5, (2, 2)))))
    if kind == "grid":
        return grid_4d(rng)
    if kind == "gridsum":
        steady = GridCurrent(np.linspace(-1000.0, 7000.0, 9), np.linspace(-3000.0, 3000.0, 7),
                             rng.uniform(-0.3, 0.3, (7, 9)), rng.uniform(-0.3, 0.3, (7, 9)))
        return SumCurrent((ScheduledCurrent((grid_4d(rng), linear), (0.0, 2000.0), "linear"), steady))
    if kind == "still":
        return StillWater()
    if kind == "linear":
        return linear
    if kind == "lamb":
        return vortices(rng, 6)
    if kind == "sum":
        return SumCurrent((linear, vortices(rng, 3)))
    switches = tuple(np.sort(rng.uniform(0.0, 3500.0, 2)))
    if kind == "step":
        return ScheduledCurrent((vortices(rng, 3), linear), switches, "step")
    if kind == "blend":
        return ScheduledCurrent((linear, StillWater(), vortices(rng, 3)), (0.0, *switches), "linear")
    inner = ScheduledCurrent((linear, vortices(rng, 2)), switches, "linear")
    return SumCurrent((ScheduledCurrent((inner, SumCurrent((linear, vortices(rng, 2)))), (1000.0, 2500.0)),
                       LinearCurrent(offset=(0.1, 0.0))))


def obstacles(rng: np.random.Generator, count: int, start: np.ndarray, goal: np.ndarray,
              start_time: float) -> ObstacleSet:
    """Discs and spheres, static or moving, some growing fast from off the path's box."""
    found = []
    while len(found) < count:
        obstacle = Obstacle(center=(rng.uniform(0, 6000), rng.uniform(-2500, 2500), rng.uniform(0, 100)),
                            radius=rng.uniform(50.0, 400.0),
                            velocity=(*rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.01, 0.01)),
                            growth=rng.choice([0.0, rng.uniform(0.0, 0.05), rng.uniform(0.1, 0.4)]),
                            time=rng.uniform(-500.0, 500.0), shape=str(rng.choice(["disc", "sphere"])))
        if ObstacleSet((obstacle,)).clearance(np.array([start, goal]), start_time).min() > 0:
            found.append(obstacle)
    return ObstacleSet(tuple(found))


def island(rng: np.random.Generator) -> LandMask:
    land = np.zeros((120, 160), dtype=bool)
    row, col = rng.integers(20, 90), rng.integers(40, 100)
    land[row:row + rng.integers(5, 30), col:col + rng.integers(5, 30)] = True
    return LandMask(land, RASTER, 50.0)


def random_problem(seed: int, kind: str) -> TrajectoryProblem:
    rng = np.random.default_rng(seed)
    start = np.array([0.0, 0.0, 20.0])
    goal = np.array([6000.0, rng.uniform(-1000, 1000), rng.uniform(10, 90)])
    start_time = float(rng.uniform(-200.0, 200.0))
    return TrajectoryProblem(
        start=start, goal=goal, bounds=BOUNDS, n_control=int(rng.integers(1, 6)),
        current=current_field(kind, rng), land=island(rng) if rng.random() < 0.7 else None,
        obstacles=obstacles(rng, int(rng.integers(0, 6)), start, goal, start_time),
        vehicle=Vehicle(max_sway=float(rng.uniform(0.2, 1.0)), max_yaw_rate=float(rng.uniform(0.01, 0.3))),
        start_time=start_time, sample_spacing=50.0)


def population(problem: TrajectoryProblem, rng: np.random.Generator, size: int = 4) -> np.ndarray:
    """Straight, gently bent and wild (refined, out-of-band depth) control points."""
    straight = problem.straight_control_points()
    bent = straight + rng.normal(0.0, 1.0, (size - 2, *straight.shape)) * [300.0, 600.0, 30.0]
    wild = rng.uniform(problem.bounds_low, problem.bounds_high, straight.shape)
    return np.clip(np.concatenate([straight[None], bent, wild[None]]), problem.bounds_low,
                   problem.bounds_high)


def assert_agrees(kernel: dict, reference: dict) -> None:
    for key in COMPARED:
        np.testing.assert_allclose(kernel[key], reference[key], rtol=1e-9, atol=0, err_msg=key)
    np.testing.assert_array_equal(kernel["feasible"], reference["feasible"])


@given(st.integers(0, 2**32 - 1), st.sampled_from(CURRENTS))
def test_kernel_agrees_with_numpy_reference(seed, kind):
    problem = random_problem(seed, kind)
    assert problem._flight_world() is not None  # the kernel, not the fallback, is under test
    points = population(problem, np.random.default_rng(seed))
    kernel, kernel_samples = problem._fly_splines(points, keep_samples=True)
    reference, reference_samples = numpy_twin(problem)._fly_splines(points, keep_samples=True)
    assert_agrees(kernel, reference)
    for i in range(len(points)):
        np.testing.assert_allclose(kernel_samples[i], reference_samples[i], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(kernel["times"][i], reference["times"][i], rtol=1e-9, atol=0)


@given(st.integers(0, 2**32 - 1), st.sampled_from(CURRENTS))
def test_evaluate_and_batch_agree_exactly(seed, kind):
    problem = random_problem(seed, kind)
    points = population(problem, np.random.default_rng(seed), size=3)
    batch = problem.evaluate_batch(points)
    for i, individual in enumerate(points):
        single = problem.evaluate(individual)
        assert batch.cost[i] == single["cost"]
        assert batch.time[i] == single["time"]
        assert batch.violation[i] == single["violation"]
        assert bool(batch.feasible[i]) == single["feasible"]


def fly_both(problem: TrajectoryProblem, solution) -> tuple[dict, dict]:
    kernel = problem.evaluate(solution)
    reference = numpy_twin(problem).evaluate(solution)
    flat = [{key: np.array([e[key]]) for key in ("cost", "time", "violation", "feasible")}
            | {name: np.array([e["violations"][name]]) for name in VIOLATIONS}
            for e in (kernel, reference)]
    assert_agrees(*flat)
    np.testing.assert_allclose(np.array(kernel["samples"]), np.array(reference["samples"]), rtol=1e-9)
    return kernel, reference


def test_zero_length_chords_from_repeated_waypoints():
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                current=vortices(np.random.default_rng(1), 4))
    kernel, _ = fly_both(problem, {"waypoints": [[3000, 500, 20], [3000, 500, 20], [3000, 500, 20]]})
    samples = np.array(kernel["samples"])
    assert np.any(np.all(np.diff(samples[:, :3], axis=0) == 0, axis=1))  # the case is there
    assert math.isfinite(kernel["time"])


def test_vertical_chords_keep_the_previous_heading():
    problem = TrajectoryProblem(start=[0, 0, 10], goal=[6000, 0, 10], bounds=BOUNDS,
                                current=LinearCurrent(offset=(0.0, 0.3)))
    # 3000 m, then straight down 80 m, then on: the vertical chords have no heading of their own
    kernel, _ = fly_both(problem, {"waypoints": [[3000, 0, 10], [3000, 0, 90], [3000, 0, 10]]})
    assert kernel["violations"]["yaw_rate"] == 0  # the heading never turns
    assert kernel["violations"]["sway"] == 0      # 0.3 m/s cross-current, under max_sway
    # a dive with no horizontal extent at all: every chord takes the first chord's ψ
    dive = TrajectoryProblem(start=[0, 0, 10], goal=[0, 0, 90], bounds=BOUNDS,
                             current=LinearCurrent(offset=(0.0, 0.3)))
    evaluation, _ = fly_both(dive, {"control_points": dive.straight_control_points().tolist()})
    assert evaluation["time"] == pytest.approx(80.0 / math.sqrt(4.0 - 0.09))


def test_current_stronger_than_the_vehicle_is_flagged_with_a_finite_time():
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                current=LinearCurrent(offset=(0.0, 2.5)), vehicle=Vehicle(max_sway=3.0))
    kernel, _ = fly_both(problem, {"control_points": problem.straight_control_points().tolist()})
    assert not kernel["feasible"]
    assert kernel["violations"]["current"] == pytest.approx(0.5)  # |c| − V across the path
    assert kernel["time"] == pytest.approx(6000.0 / (0.05 * 2.0))  # charged at the stalled speed


def test_open_water_without_obstacles_has_no_collision():
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                current=vortices(np.random.default_rng(2), 5))
    assert problem.land is None and len(problem.obstacles) == 0
    rng = np.random.default_rng(3)
    points = population(problem, rng)
    kernel, _ = problem._fly_splines(points)
    assert_agrees(kernel, numpy_twin(problem)._fly_splines(points)[0])
    assert np.all(kernel["collision"] == 0)


def test_far_vortices_are_culled_exactly():
    """expm1 rounds to −1 where the kernel skips it, so a far vortex changes nothing."""
    from riimpii.problems.flight_kernel import _FAR_EXPONENT, _expm1

    q = np.concatenate([-np.logspace(-12, np.log10(60.0), 4000), [0.0, -37.9, -38.0, -40.0, -700.0]])
    ours = np.array([_expm1(value) for value in q])
    np.testing.assert_allclose(ours, np.expm1(np.maximum(q, _FAR_EXPONENT)), rtol=4e-16, atol=0)
    assert np.all(ours[q <= -38.0] == -1.0) and np.all(np.expm1(q[q <= -38.0]) == -1.0)
    near = vortices(np.random.default_rng(4), 1)
    far = LambVortex(center=(3000.0, 40000.0), strength=500.0, radius=300.0)
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                current=LambVortexField((*near.vortices, far)))
    kernel, reference = fly_both(problem, {"control_points": problem.straight_control_points().tolist()})
    assert kernel["time"] == reference["time"]


def span_parameters(steps: np.ndarray) -> np.ndarray:
    """The parameters u of the span samples: 0, then (k + j / c_k) / K for j = 1 … c_k per span k."""
    n_spans = len(steps)
    inner = [(k + np.arange(1, c + 1) / c) / n_spans for k, c in enumerate(steps)]
    return np.concatenate([[0.0], *inner])


def test_kernel_samples_are_thinned_span_samples_of_the_b_spline():
    """The flown samples are, in order, some of the spline's span samples (scipy's B-spline at
    each span's equal parameter steps; start, middle and goal among them); every chord fits
    the spacing, and the pieces a chord stands for turn by at most 3° from its first piece
    before the middle, from its last after it (``thin_samples`` walks from both ends)."""
    from scipy.interpolate import BSpline

    from riimpii.models.bspline import clamped_knots

    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, n_control=7)
    points = population(problem, np.random.default_rng(5))
    _, samples = problem._fly_splines(points, keep_samples=True)
    sampler = problem._sampler(problem.n_control)
    knots = clamped_knots(problem.n_control + 2, 3)
    thinned = 0
    polygons = problem._polygons(points)
    for individual, steps, flown in zip(polygons, problem._span_chords(polygons), samples, strict=True):
        uniform = BSpline(knots, individual, 3)(span_parameters(steps))
        np.testing.assert_allclose(sampler.samples(individual, steps), uniform, rtol=0, atol=1e-8)
        assert np.linalg.norm(np.diff(uniform, axis=0), axis=1).max() <= problem.sample_spacing * (1 + 1e-12)
        n = len(uniform)
        distance = np.linalg.norm(flown[:, None] - uniform[None], axis=-1)
        assert np.all(distance.min(axis=1) <= 1e-6)
        index = distance.argmin(axis=1)
        assert index[0] == 0 and index[-1] == n - 1 and np.all(np.diff(index) > 0)
        assert (n - 1) // 2 in index and n // 2 in index
        assert np.linalg.norm(np.diff(flown, axis=0), axis=1).max() <= problem.sample_spacing * (1 + 1e-12)
        pieces = np.diff(uniform[:, :2], axis=0)
        for first, last in itertools.pairwise(index):
            heading = np.arctan2(pieces[first:last, 1], pieces[first:last, 0])
            reference = heading[0] if last <= (n - 1) // 2 else heading[-1]
            turn = np.abs(np.angle(np.exp(1j * (heading - reference))))
            assert turn.max() <= math.radians(3.0) + 1e-9
        thinned += len(flown) < n
    assert thinned >= len(points) // 2  # bent paths lose samples where they are slow


def test_gridded_current_is_compiled():
    x, y = np.linspace(-1000, 7000, 5), np.linspace(-3000, 3000, 4)
    grid = GridCurrent(x=x, y=y, u=np.full((4, 5), 0.3), v=np.zeros((4, 5)))
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, current=grid)
    assert problem._flight_world() is not None
    kernel, _ = fly_both(problem, {"control_points": problem.straight_control_points().tolist()})
    assert kernel["time"] == pytest.approx(6000.0 / 2.3, rel=1e-12)


def test_4d_grid_in_the_kernel_is_the_numpy_interpolation():
    """Depth and time enter the kernel's lookup: a dive through a 4-D grid agrees with numpy,
    and moving the same path deeper or later changes its time."""
    grid = grid_4d(np.random.default_rng(4))
    times = {}
    for depth, start_time in [(10.0, 0.0), (85.0, 0.0), (10.0, 2500.0)]:
        problem = TrajectoryProblem(start=[0, 0, depth], goal=[6000, 800, 95.0], bounds=BOUNDS,
                                    current=grid, start_time=start_time, n_control=3)
        assert problem._flight_world() is not None
        points = population(problem, np.random.default_rng(7), size=6)
        assert_agrees(problem._fly_splines(points)[0], numpy_twin(problem)._fly_splines(points)[0])
        times[depth, start_time] = problem.evaluate(problem.straight_control_points())["time"]
    assert len(set(times.values())) == 3


@dataclasses.dataclass(frozen=True)
class Drift(CurrentField, type_name="test-kernel-drift"):
    """A uniform current given by speed (m/s) and heading (rad from east), as a class of its own."""

    speed: float
    heading: float

    def _uv(self) -> tuple[float, float]:
        return self.speed * math.cos(self.heading), self.speed * math.sin(self.heading)

    def velocity(self, xy, t=0.0):
        return np.broadcast_to(self._uv(), np.shape(xy)).copy()

    @property
    def is_steady(self) -> bool:
        return True

    def kernel_terms(self) -> KernelTerms:
        return LinearCurrent(self._uv()).kernel_terms()


@dataclasses.dataclass(frozen=True)
class UncompiledDrift(Drift, type_name="test-kernel-uncompiled-drift"):
    """``Drift`` at twice its speed: redefines velocity but not kernel_terms."""

    def velocity(self, xy, t=0.0):
        return 2.0 * super().velocity(xy, t)


def test_a_current_class_of_ones_own_round_trips_and_is_compiled():
    rng = np.random.default_rng(11)
    drift = current_from_dict({"type": "test-kernel-drift", "speed": 0.4, "heading": 0.3})
    assert drift == Drift(0.4, 0.3)
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 500, 40], bounds=BOUNDS, n_control=3,
                                current=SumCurrent((drift, vortices(rng, 3))), start_time=100.0)
    problem = TrajectoryProblem.from_dict(problem.to_dict())  # the file form names the type
    assert problem.current.fields[0] == drift and problem.uses_compiled_kernel
    points = population(problem, rng)
    kernel, _ = problem._fly_splines(points)
    assert_agrees(kernel, numpy_twin(problem)._fly_splines(points)[0])
    # Its terms are LinearCurrent's: the compiled numbers are the shipped type's, exactly.
    shipped = dataclasses.replace(
        problem, current=SumCurrent((LinearCurrent(drift._uv()), problem.current.fields[1])))
    for key in COMPARED:
        np.testing.assert_array_equal(kernel[key], shipped._fly_splines(points)[0][key], err_msg=key)


def test_a_current_class_without_compiled_form_warns_once_and_flies_numpy():
    field = UncompiledDrift(0.5, 0.0)  # inherits Drift's terms, which describe half its current
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, current=field)
    with pytest.warns(PerformanceWarning, match="UncompiledDrift: no compiled form"):
        time = problem.evaluate(problem.straight_control_points())["time"]
    assert not problem.uses_compiled_kernel
    assert time == pytest.approx(6000.0 / 3.0)  # flown with velocity(): 2 + 2 × 0.5 m/s
    again = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, current=field)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert again.evaluate(again.straight_control_points())["time"] == time  # once per class


def test_every_shipped_current_type_has_a_compiled_form_or_declares_none():
    """A shipped type without kernel_terms would fly the numpy path without anyone choosing it."""
    shipped, stack = [], [CurrentField]
    while stack:
        for cls in stack.pop().__subclasses__():
            stack.append(cls)
            if cls.__module__ == CurrentField.__module__:
                shipped.append(cls)
    assert {cls.__name__ for cls in shipped} >= {"StillWater", "LinearCurrent", "LambVortexField",
                                                 "GridCurrent", "ScheduledCurrent", "SumCurrent"}
    assert [cls for cls in shipped if cls.kernel_terms is CurrentField.kernel_terms] == []
    x, y = np.linspace(-1000, 7000, 5), np.linspace(-3000, 3000, 4)
    grid = GridCurrent(x=x, y=y, u=np.full((4, 5), 0.3), v=np.zeros((4, 5)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every shipped type describes itself: no warning
        assert [type(t) for t in grid.kernel_terms().terms] == [GridTerm]
        terms = SumCurrent((LinearCurrent((0.1, 0.0)), grid)).kernel_terms().terms
        assert [type(t) for t in terms] == [LinearTerm, GridTerm]


def test_kernel_terms_of_the_wrong_type_are_refused():
    @dataclasses.dataclass(frozen=True)
    class Broken(Drift):
        def kernel_terms(self):
            return [LinearCurrent(self._uv()).kernel_terms()]

    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                current=Broken(0.1, 0.0))
    with pytest.raises(ProblemError, match=r"^current: .*Broken.kernel_terms\(\) must return KernelTerms"):
        problem.evaluate(problem.straight_control_points())


def test_import_does_not_import_numba():
    code = "import sys, riimpii; print('numba' in sys.modules)"
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert output.stdout.strip() == "False"


def test_expm1_matches_numpy_over_the_whole_range():
    """Degree 13 suffices on |r| ≤ ln2/2: dense q in [−40, 0] and the reduction's switch points."""
    import numba

    from riimpii.problems.flight_kernel import _FAR_EXPONENT, _expm1

    @numba.njit
    def ours(q):
        out = np.empty_like(q)
        for i in range(len(q)):
            out[i] = _expm1(q[i])
        return out

    switches = -(np.arange(58) + 0.5) * math.log(2.0)  # where the nearest k changes
    q = np.concatenate([np.linspace(_FAR_EXPONENT, 0.0, 200_001),
                        *(switches * (1.0 + ulps * 2.0**-52) for ulps in (-4, -1, 0, 1, 4)),
                        [-1e-300, -5e-324, -1e-20, -1e-8]])
    np.testing.assert_allclose(ours(q), np.expm1(q), rtol=4e-16, atol=0)


def test_land_blocks_bound_every_lookup_tightly():
    from riimpii.problems.flight_kernel import _block_minima

    rng = np.random.default_rng(6)
    distance = rng.normal(0.0, 10.0, (37, 50))
    block = 4
    minima = _block_minima(distance, block)
    ny, nx = distance.shape
    read = np.full(minima.shape, np.inf)  # the smallest value a lookup of each block reads
    for r0 in range(ny):
        for c0 in range(nx):
            r1, c1 = min(r0 + 1, ny - 1), min(c0 + 1, nx - 1)
            cell = (r0 // block, c0 // block)
            read[cell] = min(read[cell], distance[[r0, r0, r1, r1], [c0, c1, c0, c1]].min())
    np.testing.assert_array_equal(minima, read)


def test_land_at_the_raster_edge_is_read_like_the_reference():
    """Samples on, just inside and just outside the western edge, where land starts."""
    land = np.zeros((120, 160), dtype=bool)
    land[:, :3] = True
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                land=LandMask(land, RASTER, 50.0))
    edge = RASTER[0]
    offsets = [-1e-6, -4e-8, -1e-12, 0.0, 1e-12, 4e-8, 1e-6]
    xs = [edge + offset for offset in offsets] + [np.nextafter(edge, -np.inf), np.nextafter(edge, np.inf)]
    y = np.linspace(-100.0, 100.0, 11)
    samples = np.array([np.column_stack([np.full_like(y, x), y, np.full_like(y, 20.0)]) for x in xs])
    kernel, reference = problem._fly(samples), numpy_twin(problem)._fly(samples)
    np.testing.assert_allclose(kernel["collision"], reference["collision"], rtol=1e-9, atol=0)
    assert np.any(reference["collision"] > 0) and np.any(reference["collision"] == 0)  # both sides


@pytest.mark.parametrize("offset", [-1e-3, 1e-3])
def test_grazed_obstacle_is_found_and_a_near_miss_is_not(offset):
    """A sample 1 mm inside or outside a disc's edge: the clearance prefilter keeps the first."""
    disc = Obstacle(center=(3000.0, 100.0 + offset, 20.0), radius=100.0)
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS,
                                obstacles=ObstacleSet((disc,)))
    kernel, _ = fly_both(problem, {"waypoints": [[3000, 0, 20]]})
    expected = -offset if offset < 0 else 0.0
    assert kernel["violations"]["collision"] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("count", range(1, 10))
def test_interleaved_extremes_and_sums(count):
    from riimpii.problems.flight_kernel import _extremes, _total

    row = np.random.default_rng(count).normal(0.0, 1e3, count + 3)  # entries past count are ignored
    assert _extremes(row, count) == (row[:count].min(), row[:count].max())
    assert _total(row, count) == pytest.approx(math.fsum(row[:count]), rel=1e-15, abs=1e-12)


@given(st.integers(0, 2**32 - 1), st.sampled_from(CURRENTS))
def test_one_batch_call_flies_each_path_as_it_flies_alone(seed, kind):
    """The compiled span steps are the numpy rule's (``_span_chords``), and each row of a batch
    is exactly the one ``fly_splines`` gives for the path alone.

    Paths of all speeds in one batch (spreads from metres to the box): each span is cut into
    max(1, ⌈max |Q_i| / (K · spacing)⌉) steps, at most the problem's cap.
    """
    from riimpii.problems.flight_kernel import fly_splines

    problem = random_problem(seed, kind)
    rng = np.random.default_rng(seed)
    line = problem.straight_control_points()
    spread = np.array([1.0, 100.0, 1000.0, 5000.0]).repeat(3)[:, None, None]
    points = np.clip(line + spread * rng.normal(0.0, 1.0, (12, *line.shape)), problem.bounds_low,
                     problem.bounds_high)
    polygons = problem._polygons(points)
    world, sampler = problem._flight_world(), problem._sampler(problem.n_control)
    steps = sampler.chords(polygons)
    np.testing.assert_array_equal(steps, problem._span_chords(polygons))
    assert steps.min() >= 1 and steps.max() <= problem._span_cap(problem.n_control + 2)
    assert len(np.unique(steps.sum(axis=1))) > 1  # the batch mixes sample counts
    rows, _, _, _ = sampler.fly(world, polygons)
    cap = sampler.max_span_chords
    for i, polygon in enumerate(polygons):
        alone = fly_splines(world, polygon[None], problem.sample_spacing, cap)
        np.testing.assert_array_equal(rows[i], alone[0][0])


@pytest.mark.parametrize("count", [3, 8, 30])
def test_a_spline_of_another_control_point_count_is_flown_whole(count):
    """A solution may bring more or fewer control points than ``n_control`` (a reference
    planner's fitted spline): in still water the straight spline takes distance / V."""
    problem = TrajectoryProblem(start=[0.0, 0.0, 10.0], goal=[3000.0, 400.0, 10.0], n_control=8)
    assert problem.uses_compiled_kernel
    u = np.linspace(0.0, 1.0, count + 2)[1:-1, None]
    points = problem.start + u * (problem.goal - problem.start)
    evaluation = problem.evaluate({"control_points": points.tolist()})
    distance = float(np.linalg.norm(problem.goal - problem.start))
    assert evaluation["length"] == pytest.approx(distance, rel=1e-9)
    assert evaluation["time"] == pytest.approx(distance / problem.vehicle.speed, rel=1e-9)
    assert evaluation["samples"][-1][:3] == pytest.approx(problem.goal.tolist())


@given(st.integers(0, 2**32 - 1), st.sampled_from(CURRENTS))
def test_a_cutoff_leaves_exactly_the_slower_paths_unchecked(seed, kind):
    """``evaluate_batch(cutoff=...)``: a path whose travel time exceeds its cutoff comes back
    with cost and violation +inf and its own travel time; every other is the full evaluation."""
    problem = random_problem(seed, kind)
    rng = np.random.default_rng(seed)
    points = population(problem, rng, size=8)
    full = problem.evaluate_batch(points)
    cutoff = full.time * rng.choice([0.5, 1.0, 2.0], size=len(points))  # 1.0: a tie is kept
    cut = problem.evaluate_batch(points, cutoff=cutoff)
    slower = full.time > cutoff
    np.testing.assert_array_equal(cut.time, full.time)
    np.testing.assert_array_equal(cut.cost[~slower], full.cost[~slower])
    np.testing.assert_array_equal(cut.violation[~slower], full.violation[~slower])
    np.testing.assert_array_equal(cut.feasible[~slower], full.feasible[~slower])
    assert np.all(np.isinf(cut.cost[slower])) and np.all(np.isinf(cut.violation[slower]))
    assert not cut.feasible[slower].any()
    assert np.all(full.cost[slower] > cutoff[slower])  # what it skipped was over the cutoff anyway
    everything = problem.evaluate_batch(points, cutoff=float(full.time.max()))
    np.testing.assert_array_equal(everything.cost, full.cost)


def test_a_cutoff_is_checked():
    problem = random_problem(1, "still")
    points = population(problem, np.random.default_rng(1))
    for bad, message in ((np.ones(3), "cutoff: expected a number or 4 numbers"),
                         (np.nan, "cutoff: must not be NaN"), ("soon", "cutoff: expected seconds"),
                         (np.ones((4, 1)), "cutoff: expected a number or 4 numbers")):
        with pytest.raises(SolutionError, match=message):
            problem.evaluate_batch(points, cutoff=bad)


@pytest.mark.parametrize("n_points", [2, 3, 4, 5, 10, 23])
def test_compiled_span_samples_are_scipys_b_spline(n_points):
    """The kernel's span samples are scipy's ``BSpline`` at the span parameters, to 10 nm
    (about ten ulps of a 7,000 km northing), start and goal exactly, for every degree the
    evaluator uses."""
    from scipy.interpolate import BSpline

    from riimpii.models.bspline import clamped_knots, spline_degree
    from riimpii.problems.flight_kernel import SplineSampler

    rng = np.random.default_rng(n_points)
    degree = spline_degree(n_points)
    sampler = SplineSampler(n_points, 25.0, 10_000)
    for scale in (1.0, 1e3, 1e5):
        polygon = rng.uniform(-scale, scale, (n_points, 3)) + np.array([4e5, 7e6, 0.0])  # projected metres
        steps = rng.integers(1, 40, n_points - degree)
        expected = BSpline(clamped_knots(n_points, degree), polygon, degree)(span_parameters(steps))
        samples = sampler.samples(polygon, steps)
        np.testing.assert_allclose(samples, expected, rtol=0, atol=1e-8)
        np.testing.assert_array_equal(samples[[0, -1]], polygon[[0, -1]])


@given(st.integers(0, 2**32 - 1), st.sampled_from(("still", "linear", "lamb")))
def test_a_spline_is_judged_as_the_polyline_through_its_samples(seed, kind):
    """Every chord of a flown spline is at most ``sample_spacing`` long, so the polyline
    through its samples is sampled at the same points, and every turn between chords
    is checked as a polyline corner is: the two evaluations agree, violation by
    violation, in the kernel and in the numpy reference."""
    problem = random_problem(seed, kind)
    for points in population(problem, np.random.default_rng(seed), size=3):
        for evaluated in (problem, numpy_twin(problem)):
            spline = evaluated.evaluate({"control_points": points.tolist()}, state=False)
            samples = np.array(spline["samples"])[:, :3]
            polyline = evaluated.evaluate({"waypoints": samples[1:-1].tolist()}, state=False)
            assert len(polyline["samples"]) == len(samples)
            for name in ("time", "cost"):
                assert polyline[name] == pytest.approx(spline[name], rel=1e-9)
            for name in VIOLATIONS:
                assert polyline["violations"][name] == pytest.approx(spline["violations"][name],
                                                                     rel=1e-9, abs=1e-12), name


@pytest.mark.parametrize("vertices", [
    [(0, 0), (30, 0), (30, 20), (50, 20), (50, 30)],  # by hand: reaches 20/2, 20/2, 10 (all of the last)
    [(0, 0), (10, 0), (25, 0), (25, 20), (25, 20), (40, 20), (60, 20), (60, 0)],  # collinear, repeated
    [(0, 0), (5, 0)], [(0, 0), (0, 0), (0, 0)], [(0, 0), (25, 0), (0, 0)],  # one chord, none, a reversal
])
def test_kernel_corner_reach_is_the_reference_rule(vertices):
    """Corners are the samples where the path turns; the chords between two of them are
    one segment, half of it each's, and one to the start or the goal all its corner's."""
    from riimpii.problems import flight_kernel
    from riimpii.problems.trajectory import _filled_heading, corner_reach

    points = np.array(vertices, dtype=float)
    samples = np.column_stack([points, np.full(len(points), 20.0)])
    delta = np.diff(samples, axis=0)
    lengths = np.linalg.norm(delta, axis=1)
    tangent = np.divide(delta, lengths[:, None], out=np.zeros_like(delta), where=lengths[:, None] > 0)
    heading = _filled_heading(tangent[None])[0]
    unit = np.column_stack([np.cos(heading), np.sin(heading)])
    cross = unit[:-1, 0] * unit[1:, 1] - unit[:-1, 1] * unit[1:, 0]
    dot = np.einsum("nk,nk->n", unit[:-1], unit[1:])
    expected = corner_reach(lengths[None], cross[None], dot[None])[0]
    m = len(lengths)
    scratch = np.zeros((flight_kernel._SCRATCH_ROWS, m + 1))
    scratch[flight_kernel._LENGTH, :m] = lengths
    scratch[flight_kernel._HX, :m], scratch[flight_kernel._HY, :m] = unit[:, 0], unit[:, 1]
    flight_kernel._corner_reach(scratch, m)
    np.testing.assert_allclose(scratch[flight_kernel._REACH, 1:m], expected, rtol=1e-12)
    assert scratch[flight_kernel._REACH, 0] == scratch[flight_kernel._REACH, m] == np.inf
    if len(vertices) == 5:
        np.testing.assert_array_equal(expected, [10.0, 10.0, 10.0])
    if len(vertices) == 8:  # corners at (25, 0), the second (25, 20) and (60, 20)
        np.testing.assert_array_equal(expected, [np.inf, 10.0, np.inf, 10.0, np.inf, 17.5])

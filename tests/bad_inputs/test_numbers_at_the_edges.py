"""Numbers at the edges: values that are finite but overflow, round away or exhaust memory.

Each field has a stated range (``docs/formats.md``): coordinates within ±10⁹ m, prizes
and edge times up to 10¹², clock times within ±10⁹ s, ``sample_spacing`` up to the
contract's 50 m, currents up to 20 m/s, vortex radii from 1 m, obstacle speeds up to
100 m/s, images up to 40,000,000 pixels, ``population`` up to 10,000. Beyond a range
the file is refused with one line naming the field; at the range the numbers come out
finite and right (a leg's time does not depend on its clock, a route's sums stay finite).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from riimpii import RouteProblem, TrajectoryProblem, io, solve
from riimpii.errors import DataError, OptionError, RiimpiiError
from riimpii.models.currents import LambVortex, LambVortexField, LinearCurrent
from riimpii.models.segmentation import MAX_IMAGE_PIXELS, read_image
from riimpii.registry import get_backend

from .conftest import ROUTE

CORNERS = [[0, 0], [1e160, 0], [1e160, 1e160], [0, 1e160]]

BAD_NUMBERS = {
    # routes: cpsat called ±1e160 infeasible and a route's time came out null
    "nodes_far_away": ("route", {"nodes": CORNERS}, "nodes[1][0]: must lie within ±1e+09 m, got 1e+160"),
    "nodes_negative_far": ("route", {"nodes": [[-2e9, 0], [30, 0], [30, 40], [0, 40]]},
                           "nodes[0][0]: must lie within ±1e+09 m, got -2e+09"),
    # a feasible result with prize null: the sum of 1e308 prizes overflowed
    "edge_prize_huge": ("route", {"edge_prize": [[0, 1, 1e308], [1, 2, 1e308]]},
                        "edge_prize[0]: must be <= 1e+12, got 1e+308"),
    "node_prize_huge": ("route", {"node_prize": [1, 2, 1e13, 4]},
                        "node_prize[2]: must be <= 1e+12, got 1e+13"),
    "edge_prize_default_huge": ("route", {"edge_prize_default": 1e20},
                                "edge_prize_default: must be <= 1e+12, got 1e+20"),
    "travel_time_huge": ("route", {"travel_time": [[0, 1e300, 1, 1], [1e300, 0, 1, 1], [1, 1, 0, 1],
                                                   [1, 1, 1, 0]]},
                         "travel_time[0][1]: must be <= 1e+12 s, got 1e+300"),
    "speed_tiny": ("route", {"speed": 1e-300}, "speed: 1e-300 m/s takes 5e+301 s over edge [0, 2]"),
    # legs
    "leg_start_far_away": ("leg", {"start": [1e160, 0, 20]},
                           "start[0]: must lie within ±1e+09 m, got 1e+160"),
    "leg_bounds_far_away": ("leg", {"bounds": {"low": [-1e300, -3000, 0], "high": [7000, 3000, 100]}},
                            "bounds.low[0]: must lie within ±1e+09 m, got -1e+300"),
    # 1.7e18 gave 3072 s for a 3000 s leg, -1e300 gave 0 s
    "leg_start_time_epoch_in_nanoseconds": ("leg", {"start_time": 1.7e18},
                                            "start_time: must lie within ±1e+09 s, got 1.7e+18"),
    "leg_start_time_far_past": ("leg", {"start_time": -1e300},
                                "start_time: must lie within ±1e+09 s, got -1e+300"),
    # at 6000 m a polyline through a 150 m obstacle was feasible
    "leg_sample_spacing_coarse": ("leg", {"sample_spacing": 6000},
                                  "sample_spacing: must be <= 50 m, got 6000"),
    "leg_sample_spacing_just_over": ("leg", {"sample_spacing": 50.5},
                                     "sample_spacing: must be <= 50 m, got 50.5"),
    "leg_obstacle_far_away": ("leg", {"obstacles": [{"center": [1e12, 0], "radius": 10}]},
                              "obstacles[0].center[0]: must lie within ±1e+09 m, got 1e+12"),
    "leg_obstacle_radius_huge": ("leg", {"obstacles": [{"center": [3000, 500], "radius": 1e300}]},
                                 "obstacles[0].radius: must be <= 1e+09 m, got 1e+300"),
    "leg_obstacle_too_fast": ("leg", {"obstacles": [{"center": [3000, 500], "radius": 10,
                                                     "velocity": [0, -1e200]}]},
                              "obstacles[0].velocity[1]: must lie within ±100 m/s, got -1e+200"),
    "leg_obstacle_growing_too_fast": ("leg", {"obstacles": [{"center": [3000, 500], "radius": 10,
                                                             "growth": 1e3}]},
                                      "obstacles[0].growth: must be <= 100 m/s, got 1000"),
    "leg_obstacle_time_huge": ("leg", {"obstacles": [{"center": [3000, 500], "radius": 10, "time": -1e18}]},
                               "obstacles[0].time: must lie within ±1e+09 s, got -1e+18"),
    # currents faster than any ocean current
    "leg_linear_current_huge": ("leg", {"current": {"type": "linear", "offset": [1e160, 0]}},
                                "current.offset: current speed must be <= 20 m/s, got 1e+160"),
    "leg_linear_current_just_over": ("leg", {"current": {"type": "linear", "offset": [12.0, 16.5]}},
                                     "current.offset: current speed must be <= 20 m/s, got 20.4"),
    # a radius of 1e-300 ended in a ZeroDivisionError
    "leg_vortex_radius_underflows": ("leg", {"current": {"type": "lamb", "vortices": [
        {"center": [3000, 0], "strength": 100, "radius": 1e-300}]}},
        "current.vortices[0].radius: must be >= 1 m, got 1e-300"),
    "leg_vortex_radius_below_a_metre": ("leg", {"current": {"type": "lamb", "vortices": [
        {"center": [3000, 0], "strength": 0, "radius": 0.5}]}},
        "current.vortices[0].radius: must be >= 1 m, got 0.5"),
    "leg_vortex_too_fast": ("leg", {"current": {"type": "lamb", "vortices": [
        {"center": [3000, 0], "strength": 1e6, "radius": 1000}]}},
        "current.vortices[0].strength: current speed must be <= 20 m/s, got 101.5"),
}


@pytest.mark.parametrize(("kind", "changes", "message"), [pytest.param(*case, id=name)
                                                          for name, case in BAD_NUMBERS.items()])
def test_number_beyond_its_range(kind, changes, message, cli, tmp_path):
    problem = cli.problem(kind, changes)
    with pytest.raises(RiimpiiError) as raised:
        io.load_problem(problem)
    assert str(raised.value).startswith(message) and "\n" not in str(raised.value), str(raised.value)
    cli.fails_cleanly(message, "solve", problem, "-o", tmp_path / "result.json", "--json")


# -- at the edges: accepted, and the numbers come out finite and right -----------------------

def test_route_at_the_limits_has_finite_sums():
    far = 1e9
    problem = RouteProblem(nodes=[[-far, -far], [far, -far], [far, far], [-far, far]], start=0, end=2,
                           budget=1e12, speed=1.0, node_prize=[1e12] * 4,
                           edge_prize=[[0, 1, 1e12], [1, 2, 1e12]])
    evaluation = problem.evaluate({"route": [0, 1, 2]})
    assert evaluation["feasible"]
    assert evaluation["time"] == pytest.approx(4e9) and evaluation["prize"] == pytest.approx(5e12)


@pytest.mark.parametrize("backend", ["straight", "de"])
def test_leg_time_does_not_depend_on_its_clock(backend):
    """Travel times are summed from the leg's start: ±10⁹ s on the clock changes nothing."""
    def leg(start_time: float) -> TrajectoryProblem:
        return TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], n_control=2, start_time=start_time,
                                 current=LinearCurrent((0.5, 0.0)), sample_spacing=50.0,
                                 bounds={"low": [-1000, -3000, 0], "high": [7000, 3000, 100]})

    base = leg(0.0)
    for waypoints in ([[3000, 0, 20]], [[2000, 800, 20], [4000, -800, 20]]):
        times = {t: leg(t).evaluate({"waypoints": waypoints})["time"] for t in (0.0, 1e9, -1e9)}
        assert times[1e9] == times[-1e9] == times[0.0], times
    assert base.evaluate({"waypoints": [[3000, 0, 20]]})["time"] == pytest.approx(6000 / 2.5)
    results = [solve(leg(t), backend, seed=0, max_iter=3) if backend == "de" else solve(leg(t), backend)
               for t in (0.0, 1e9)]
    assert results[0].evaluation["time"] == results[1].evaluation["time"]


def test_currents_at_the_limits_are_accepted():
    assert np.hypot(*LinearCurrent((12.0, 16.0)).velocity(np.zeros((1, 2)))[0]) == 20.0
    # a 1 m core of Γ = 196 m²/s peaks at 0.1016 Γ / l, just under 20 m/s, at r = 1.1209 m
    field = LambVortexField((LambVortex(center=(0.0, 0.0), strength=196.0, radius=1.0),))
    radii = np.linspace(0.5, 2.0, 3001)
    speed = np.hypot(*field.velocity(np.column_stack([radii, np.zeros_like(radii)])).T)
    assert 19.8 < speed.max() <= 20.0


# -- images too large to decode --------------------------------------------------------------

def _png_header(width: int, height: int) -> bytes:
    """A PNG that declares width × height 8-bit grey pixels and holds none (tiny on disk)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IEND", b"")


BOUNDS = [-1000, -3000, 7000, 3000]
IMAGES = {
    # Pillow's DecompressionBombError came through as a traceback
    "chart_20000_square": (20000, 20000, {"type": "chart", "path": "image.png", "bounds": BOUNDS},
                           "chart: image '", "has 400000000 pixels, more than the 40000000 allowed"),
    "chart_just_over": (8000, 5001, {"type": "chart", "path": "image.png", "bounds": BOUNDS},
                        "chart: image '", "has 40008000 pixels (8000 × 5001), more than the 40000000"),
    "mask_image_8000_square": (8000, 8000, {"type": "mask", "path": "image.png", "bounds": BOUNDS,
                                            "resolution": 1},
                               "land.path: mask file '", "has 64000000 pixels (8000 × 8000)"),
}


@pytest.mark.parametrize(("width", "height", "land", "prefix", "reason"),
                         [pytest.param(*case, id=name) for name, case in IMAGES.items()])
def test_image_with_too_many_pixels(width, height, land, prefix, reason, cli, tmp_path, recwarn):
    (tmp_path / "image.png").write_bytes(_png_header(width, height))
    problem = cli.problem("leg", {"land": land})
    with pytest.raises(DataError) as raised:
        io.load_problem(problem)
    message = str(raised.value)
    assert message.startswith(prefix) and reason in message and "\n" not in message, message
    assert not [w for w in recwarn if "DecompressionBomb" in type(w.message).__name__]
    cli.fails_cleanly(prefix, "solve", problem, "-o", tmp_path / "result.json")


def test_image_at_the_pixel_limit_is_decoded(tmp_path):
    """A header of exactly ``MAX_IMAGE_PIXELS`` passes the size check and reaches the decoder."""
    path = tmp_path / "image.png"
    path.write_bytes(_png_header(8000, MAX_IMAGE_PIXELS // 8000))
    with pytest.raises(DataError, match=r"^chart: cannot read image '.*': "):  # no pixel data in it
        read_image(path)
    with pytest.raises(DataError, match=r"^chart: image has 40008000 pixels \(8000 × 5001\)"):
        read_image(np.zeros((5001, 8000, 3), dtype=np.uint8))


# -- population sizes that would exhaust memory ----------------------------------------------

@pytest.mark.parametrize("backend", ["ga", "pso", "aco", "bbo", "de", "fa"])
def test_population_beyond_its_range(backend):
    problem = RouteProblem.from_dict(ROUTE)
    with pytest.raises(OptionError, match=r"^population: must be <= 10000, got 1000000000$"):
        solve(problem, backend, population=1_000_000_000)
    from riimpii.options import resolve_options

    solver = get_backend(backend, "route")
    assert resolve_options(solver.Options, {"population": 10_000}, backend).population == 10_000


def test_population_beyond_its_range_on_the_command_line(cli, tmp_path):
    """``--option population=1000000000`` ended in a MemoryError."""
    route = cli.problem("route", {})
    for argv in (("solve", route, "--backend", "ga", "--option", "population=1000000000",
                  "-o", tmp_path / "r.json"),
                 ("mission", "--tamp", "ga", "--tamp-option", "population=1000000000", "--opp", "straight",
                  "--out", tmp_path / "mission")):
        cli.fails_cleanly("population: must be <= 10000, got 1000000000", *argv)

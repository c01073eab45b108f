"""Compile a mission's kernels before its clock starts.

numba compiles a kernel on its first call in a process, or loads its machine code from
the cache (:mod:`riimpii._numba_cache`); the planners' first calls in a mission would
pay that on the mission clock when compute time is counted (Eq. 11): seconds on an
empty cache, a fraction of one on a warm cache. :func:`warm_up` rehearses the mission's
planning first, on a copy of its world cut down to three waypoints (:func:`rehearsal_world`):
the same TAMP and OPP backends and options at one iteration, in the same current field,
land and obstacles, so the kernels compile for the same argument types the mission
calls them with. The compute charged to each leg is then planning, not compiling.

A rehearsal runs once per process for each pair of backends with their options and
kernel argument types (:func:`rehearsal_key`): a sweep worker rehearses once per
pairing, and a warm cache
makes the rehearsal itself take a fraction of a second. It draws no number from the
mission's seed and leaves nothing behind that the mission reads, so a mission's report
does not depend on whether a rehearsal ran (beyond the measured compute times).

:func:`warm_cache` rehearses a list of pairings on the default mission world, for
``riimpii warmup``, which compiles them into the cache once after an install.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np

from riimpii.errors import RiimpiiError
from riimpii.mission import loop
from riimpii.mission.scenario import MissionScenario
from riimpii.registry import get_backend

__all__ = ["rehearsal_key", "rehearsal_settings", "rehearsal_world", "warm_cache", "warm_up"]

REHEARSAL_ITERATIONS = 1
"""Iterations (the backend's ``iteration_option``) of each rehearsed planner call: one
is enough to run every kernel of an iteration once."""

_rehearsed: set[tuple[Any, ...]] = set()
"""Keys (:func:`rehearsal_key`) of the rehearsals this process has made."""


class _Rehearsal(loop._Mission):
    """A mission whose leg planning stops at the first step of the fallback chain: the
    rehearsal compiles what every leg runs, not the rare fallbacks (which run the same
    evaluator kernels)."""

    def fallbacks(self) -> Iterator[tuple[str, str, dict[str, Any]]]:
        return itertools.islice(super().fallbacks(), 1)


def rehearsal_world(scenario: MissionScenario) -> MissionScenario:
    """``scenario`` cut down to its start, the waypoint nearest to it and its end, with
    one task from the start to that waypoint: the same window, land, vehicle, currents,
    forecast and obstacles (so the same kernel argument types), a route of a few nodes
    and a short first leg."""
    start, end = scenario.start, scenario.end
    waypoints = scenario.waypoints
    others = [i for i in range(len(waypoints)) if i not in (start, end)]
    if others:
        distance = np.linalg.norm(waypoints[others, :2] - waypoints[start, :2], axis=1)
        near = others[int(np.argmin(distance))]
    else:
        near = end
    chosen = list(dict.fromkeys([start, near, end]))
    return dataclasses.replace(
        scenario, waypoints=waypoints[chosen], start=0, end=chosen.index(end),
        tasks=np.array([[0.0, 1.0, 1.0]]), edges=None)


def rehearsal_settings(settings: loop.MissionSettings) -> loop.MissionSettings:
    """``settings`` (resolved) with each planner's iteration option at
    ``REHEARSAL_ITERATIONS`` (re-routes too)."""
    settings = settings.resolved()

    def fewer(name: str, kind: str, options: Mapping[str, Any]) -> dict[str, Any]:
        option = get_backend(name, kind).iteration_option
        return dict(options) if option is None else {**options, option: REHEARSAL_ITERATIONS}

    return dataclasses.replace(
        settings, tamp_options=fewer(settings.tamp, "route", settings.tamp_options),
        opp_options=fewer(settings.opp, "trajectory", settings.opp_options),
        replan_iter=REHEARSAL_ITERATIONS)


def rehearsal_key(scenario: MissionScenario, settings: loop.MissionSettings) -> tuple[Any, ...]:
    """What decides the specialisations a mission compiles: its backends and their
    options, and the numba types of the flight kernel's arrays for its world (the
    current field's kernel terms as the vehicle senses them at the start, the land
    raster, the obstacles). The mission's other settings (margins, rules) change no
    argument type."""
    import numba

    from riimpii.problems.flight_kernel import flight_world

    world = flight_world(scenario.sensed_current(0.0), scenario.land, scenario.obstacles,
                         scenario.vehicle, np.zeros(6), 0.0, 1)
    kernel = None if world is None else tuple(numba.typeof(array) for array in world.arrays())
    settings = settings.resolved()
    options = tuple(repr(sorted(dict(given).items())) for given in (settings.tamp_options,
                                                                      settings.opp_options))
    return settings.tamp, settings.opp, *options, kernel


def warm_up(scenario: MissionScenario, settings: loop.MissionSettings | None = None) -> float:
    """Compile (or load from the cache) the kernels a mission of ``scenario`` with
    ``settings`` runs, unless this process has already; returns the seconds spent.

    The rehearsal (see the module docstring) plans a route, re-plans it from its own
    plan (a warm-started re-route) and plans the first leg. A world whose cut-down copy
    cannot be built or planned (an input error of its own) skips the rest of the
    rehearsal: the mission then compiles what is left on its first calls.
    """
    settings = (settings or loop.MissionSettings()).resolved()
    key = rehearsal_key(scenario, settings)
    if key in _rehearsed:
        return 0.0
    started = time.perf_counter()
    try:
        rehearsal = _Rehearsal(rehearsal_world(scenario), rehearsal_settings(settings),
                               np.random.SeedSequence(0), None)
        rehearsal.route("rehearsal")
        rehearsal.route("rehearsal")
        rehearsal.plan_leg(rehearsal.plan[1] if len(rehearsal.plan) > 1 else 1, None)
    except RiimpiiError:
        pass  # a world the cut-down copy does not fit: the mission compiles as it goes
    else:
        _rehearsed.add(key)
    return time.perf_counter() - started


def warm_cache(pairings: Iterable[tuple[str, str]], scenario: MissionScenario | None = None,
               ) -> list[tuple[str, str, float]]:
    """:func:`warm_up` each (TAMP, OPP) pairing on ``scenario`` (default: the embedded
    default mission world); returns (tamp, opp, seconds) for each."""
    from riimpii.mission.scenario import default_mission_scenario

    world = scenario or default_mission_scenario()
    return [(tamp, opp, warm_up(world, loop.MissionSettings(tamp=tamp, opp=opp)))
            for tamp, opp in pairings]

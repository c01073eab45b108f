"""The OMPL side of the ``ompl-*`` backends, run as a fresh Python process per solve.

OMPL's random generator is process-global and can be seeded only before its first
draw (``ompl.util.RNG.setSeed``), so a seeded plan needs a process of its own. This
file is run as a script (``python _ompl_worker.py``), not imported through the
``riimpii`` package: it needs only OMPL and the standard library, which keeps the
start-up of each process to about 0.1–0.3 s (importing riimpii would add 0.6 s).

Protocol (JSON over the standard streams, nothing unpickled): the parent writes one
request (:func:`riimpii.solvers.trajectory.ompl_planners` builds it: the planning model sampled
from the problem, the planner's set-up, the seed, the budget); this process answers
with ``("solution", record)`` after every planning round that improved the path and
ends with ``("done", record)``. Records are dicts: ``waypoints`` (interior vertices,
start and goal implied), ``cost`` (the model's travel-time cost, s), ``iterations``,
``motion_costs`` (motion-cost evaluations so far), ``native_status`` (the name of the
``PlannerStatusType`` the last round returned) and, in the last one, ``reason``. A
round that ends other than by its budget (TIMEOUT, APPROXIMATE_SOLUTION or
EXACT_SOLUTION) ends the plan.

The planning model (what the validity checker and the objective see) is a plain-data
approximation of the trajectory problem; the parent's evaluator judges the result:

- land: the signed distance sampled on a regular grid and interpolated bilinearly;
  a state is valid where it is at least ``margin + land_error`` from the shore;
- obstacles: a state p is valid when it keeps ``margin`` from every obstacle's disc
  (or sphere) swept over the window of times the vehicle may be there,
  [|p − start| / fast_speed, |p − start| / slow_speed] after the start;
- motion cost: travel time of the straight segment through the current (sampled on a
  grid at the start time, interpolated bilinearly), cut into pieces no longer than
  ``cost_spacing``, each flown at the ground speed s solving |s t̂ − c| = V at its
  midpoint; a piece the vehicle cannot hold is charged at ``stalled_fraction`` · V;
  a piece whose cross-current exceeds the sway limit costs ``1 + sway_weight · excess``
  times its time (a proxy steering the tree away from it);
- motion-cost heuristic: distance / (V + the largest current speed on the grid), a
  true lower bound of that cost (BIT* needs one).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from typing import Any

BUDGET_ENDED = ("TIMEOUT", "APPROXIMATE_SOLUTION", "EXACT_SOLUTION")
"""Planner statuses of a round that its termination condition ended; planning goes on
after these only."""


class Grid:
    """Bilinear interpolation of values on a regular (nx, ny) grid of nodes, pure Python.

    Node (i, j) sits at (x0 + i·dx, y0 + j·dy); ``values`` is flat, index j·nx + i.
    Points outside the grid read the nearest edge value. Pure Python on purpose: OMPL
    calls the checker and the objective once per state from C++, where a numpy call
    would cost ten times more than this arithmetic.
    """

    def __init__(self, spec: dict[str, Any]) -> None:
        self.x0, self.y0, self.dx, self.dy = spec["x0"], spec["y0"], spec["dx"], spec["dy"]
        self.nx, self.ny = spec["nx"], spec["ny"]
        self.channels = spec["values"]

    def __call__(self, x: float, y: float) -> list[float]:
        fx = min(max((x - self.x0) / self.dx, 0.0), self.nx - 1.0)
        fy = min(max((y - self.y0) / self.dy, 0.0), self.ny - 1.0)
        i, j = min(int(fx), self.nx - 2), min(int(fy), self.ny - 2)
        wx, wy = fx - i, fy - j
        k = j * self.nx + i
        m = k + self.nx
        return [(1 - wy) * ((1 - wx) * c[k] + wx * c[k + 1]) + wy * ((1 - wx) * c[m] + wx * c[m + 1])
                for c in self.channels]


class Validity:
    """Whether a state keeps clear of land and of the swept obstacles (see the module doc)."""

    def __init__(self, model: dict[str, Any]) -> None:
        self.start = model["start"]
        self.land = Grid(model["land"]) if model["land"] is not None else None
        self.land_margin = model["margin"] + model["land_error"]
        self.margin = model["margin"]
        self.obstacles = model["obstacles"]
        self.fast, self.slow = model["fast_speed"], model["slow_speed"]
        self.start_time = model["start_time"]

    def __call__(self, state: Any) -> bool:
        x, y, z = state[0], state[1], state[2]
        if self.land is not None and self.land(x, y)[0] < self.land_margin:
            return False
        if not self.obstacles:
            return True
        sx, sy, sz = self.start
        reach = math.sqrt((x - sx) ** 2 + (y - sy) ** 2 + (z - sz) ** 2)
        early = self.start_time + reach / self.fast
        late = self.start_time + reach / self.slow
        for cx, cy, cz, vx, vy, vz, radius, growth, t_ref, sphere in self.obstacles:
            # The segment the centre sweeps over [early, late] and the largest radius.
            ax, ay, az = cx + vx * (early - t_ref), cy + vy * (early - t_ref), cz + vz * (early - t_ref)
            span = late - early
            bx, by, bz = vx * span, vy * span, (vz * span if sphere else 0.0)
            px, py, pz = x - ax, y - ay, (z - az if sphere else 0.0)
            squared = bx * bx + by * by + bz * bz
            u = 0.0 if squared == 0 else min(max((px * bx + py * by + pz * bz) / squared, 0.0), 1.0)
            gap = math.sqrt((px - u * bx) ** 2 + (py - u * by) ** 2 + (pz - u * bz) ** 2)
            if gap - radius - growth * max(late - t_ref, 0.0) < self.margin:
                return False
        return True


def travel_cost(model: dict[str, Any], current: Grid, a: tuple, b: tuple) -> float:
    """Travel-time cost (s) of the straight segment a → b through the current."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length == 0.0:
        return 0.0
    speed, max_sway = model["speed"], model["max_sway"]
    stalled = model["stalled_fraction"] * speed
    tx, ty = dx / length, dy / length
    horizontal = math.hypot(tx, ty)
    pieces = max(1, math.ceil(length / model["cost_spacing"]))
    piece = length / pieces
    cost = 0.0
    for n in range(pieces):
        f = (n + 0.5) / pieces
        u, v = current(a[0] + f * dx, a[1] + f * dy)
        along = u * tx + v * ty
        discriminant = speed * speed - u * u - v * v + along * along
        s = along + math.sqrt(discriminant) if discriminant >= 0.0 else 0.0
        duration = piece / s if s > 0.0 else piece / stalled
        if horizontal > 1e-12:
            sway = abs(u * ty - v * tx) / horizontal
        else:
            sway = math.hypot(u, v)
        cost += duration * (1.0 + model["sway_weight"] * max(sway - max_sway, 0.0))
    return cost


def plan(request: dict[str, Any], send: Any) -> None:
    """Seed OMPL, build the planning problem, plan in rounds and report (see the module doc)."""
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(request["seed"])  # before anything draws: this process is fresh
    model = request["model"]
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for axis in range(3):
        bounds.setLow(axis, model["low"][axis])
        bounds.setHigh(axis, model["high"][axis])
    space.setBounds(bounds)
    info = ob.SpaceInformation(space)
    info.setStateValidityChecker(Validity(model))
    info.setStateValidityCheckingResolution(model["check_spacing"] / space.getMaximumExtent())
    info.setup()

    current = Grid(model["current"])
    fastest = model["speed"] + model["max_current"]
    counter = {"motion_costs": 0}

    class TravelTime(ob.OptimizationObjective):
        def motionCost(self, s1: Any, s2: Any) -> Any:
            counter["motion_costs"] += 1
            return ob.Cost(travel_cost(model, current, (s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2])))

        def motionCostHeuristic(self, s1: Any, s2: Any) -> Any:
            return ob.Cost(info.distance(s1, s2) / fastest)

        def isSymmetric(self) -> bool:
            return False

    objective = TravelTime(info)
    problem = ob.ProblemDefinition(info)
    start, goal = info.allocState(), info.allocState()
    for axis in range(3):
        start[axis], goal[axis] = model["start"][axis], model["goal"][axis]
    problem.setStartAndGoalStates(start, goal)
    problem.setOptimizationObjective(objective)
    planner = getattr(og, request["planner"])(info)
    for setter, value in request["settings"].items():
        getattr(planner, setter)(value)
    planner.setProblemDefinition(problem)
    planner.setup()

    iterations, budget, rounds = 0, request["iterations"], request["rounds"]
    deadline = request["deadline"]

    def out_of_time() -> bool:
        return deadline is not None and time.monotonic() >= deadline

    best, reason, native = math.inf, "max_iter", "UNKNOWN"
    for round_ in range(rounds):
        limit = budget * (round_ + 1) // rounds

        def stop(limit: int = limit) -> bool:
            nonlocal iterations
            if iterations >= limit or out_of_time():
                return True
            iterations += 1
            return False

        native = planner.solve(ob.PlannerTerminationCondition(stop)).getStatus().name
        if problem.hasExactSolution():
            path = problem.getSolutionPath()
            cost = path.cost(objective).value()
            if cost < best:
                best = cost
                send("solution", {**_record(path, cost, iterations, counter), "native_status": native})
        if out_of_time():
            reason = "time_limit"
            break
        if native not in BUDGET_ENDED:
            break
    if best == math.inf:
        send("done", {"waypoints": None, "cost": None, "iterations": iterations,
                      "motion_costs": counter["motion_costs"], "reason": reason, "native_status": native})
        return
    path = problem.getSolutionPath()
    if request["simplify"] and not out_of_time():
        shortened = og.PathGeometric(path)
        simplifier = og.PathSimplifier(info, problem.getGoal(), objective)
        simplifier.simplify(shortened, ob.PlannerTerminationCondition(out_of_time), True)
        if shortened.check() and shortened.cost(objective).value() < best:
            path = shortened
    record = _record(path, path.cost(objective).value(), iterations, counter)
    record.update(reason=reason, native_status=native)
    send("done", record)


def _record(path: Any, cost: float, iterations: int, counter: dict[str, int]) -> dict[str, Any]:
    states = [path.getState(i) for i in range(path.getStateCount())]
    return {"waypoints": [[s[0], s[1], s[2]] for s in states[1:-1]], "cost": cost,
            "iterations": iterations, "motion_costs": counter["motion_costs"]}


def main() -> None:
    request = json.load(sys.stdin)
    stream = sys.stdout

    def send(kind: str, record: dict[str, Any]) -> None:
        stream.write(json.dumps([kind, record]) + "\n")
        stream.flush()

    plan(request, send)
    # Skip interpreter finalisation: OMPL's nanobind objects would print leak reports.
    os._exit(0)


if __name__ == "__main__":
    main()

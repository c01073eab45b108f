"""Paper-style scenarios on the real Whitsunday window, and the embedded default.

``paper_route_problem`` and ``paper_trajectory_problem`` draw the random worlds of the
paper's studies (§4) from one seed. The default scenario the quickstart solves is one
such draw, shipped as JSON in ``riimpii/data`` so that it never changes under a user
when numpy's random streams or the generators evolve.
"""

from __future__ import annotations

from importlib.resources import files

import numpy as np

from riimpii.errors import ProblemError
from riimpii.io import loads
from riimpii.models import generators
from riimpii.models.coastline import WHITSUNDAY_WINDOW, MapWindow
from riimpii.models.land import LandMask
from riimpii.models.vehicle import Vehicle
from riimpii.problems.files import problem_from_dict
from riimpii.problems.route import MAX_NODES, RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem

PAPER_ROUTE_BUDGET = 34_200.0
"""T_τ of the paper's TAMP study (§4.1), seconds."""

DEFAULT_SEED = 1
MAX_GENERATED = 1000
MAX_END_DRAWS = 10_000
"""Pairs of water points :func:`paper_trajectory_problem` draws before giving up."""
"""Most vortices or obstacles a generated leg may have."""


def paper_route_problem(
    seed: int = DEFAULT_SEED,
    n_nodes: int = 40,
    n_tasks: int = 30,
    budget: float | None = None,
    objective: str = "prize",
    speed: float = 2.0,
    task_edges: str = "nearest",
    window: MapWindow | None = None,
) -> RouteProblem:
    """The TAMP problem of §2.2: ``n_nodes`` waypoints in water, ``n_tasks`` tasks.

    Waypoints lie in the water of the Whitsunday window (Eq. 4, depth U(0, 100) m),
    the graph is complete, task weights are N(20, 10) (Eq. 3) and any other edge
    weighs 1 (Eq. 6); start and end are the first two waypoints. ``task_edges`` is the
    task layout of :func:`riimpii.models.generators.task_edges`: ``"nearest"`` (tasks
    between near neighbours) or ``"any"`` (tasks on any edge, Eq. 5; the name then
    ends in ``-any``). ``window``: another map (a
    :class:`~riimpii.models.region.RegionWindow` anywhere); the problem then records
    its frame as ``projection``, so results add lon/lat.
    """
    if not 2 <= n_nodes <= MAX_NODES:
        raise ProblemError(f"n_nodes: must lie in 2..{MAX_NODES}, got {n_nodes}")
    rng = np.random.default_rng(seed)
    land = LandMask.whitsunday() if window is None else LandMask.for_window(window)
    nodes = generators.waypoints(rng, land, n_nodes)
    tasks = generators.task_edges(rng, nodes, n_tasks, layout=task_edges)
    return RouteProblem(
        nodes=nodes, start=0, end=1, budget=PAPER_ROUTE_BUDGET if budget is None else budget,
        speed=speed, edge_prize=tasks, edge_prize_default=1.0, objective=objective,
        name=f"paper-route-seed{seed}" + ("" if task_edges == "nearest" else f"-{task_edges}"),
        projection=None if window is None else window.projection,
    )


PAPER_NODE_BUDGET_SHARE = 1 / 3
"""The budget of :func:`paper_node_prize_problem` as a share of T_τ (34,200 s)."""


def paper_node_prize_problem(
    seed: int = DEFAULT_SEED,
    n_nodes: int = 40,
    budget: float | None = None,
    speed: float = 2.0,
) -> RouteProblem:
    """The classic orienteering form of the TAMP world: prizes on waypoints, not edges.

    Waypoints as :func:`paper_route_problem` (Eq. 4); each waypoint but the start and the
    end carries a prize w ~ N(20, 10) redrawn until it exceeds 1 (Eq. 3's weights moved
    to the nodes); edges carry none. The default budget, a third of T_τ (11,400 s, 22.8 km
    at 2 m/s), reaches about 16–19 of 40–50 waypoints, so choosing them matters.
    """
    if not 2 <= n_nodes <= MAX_NODES:
        raise ProblemError(f"n_nodes: must lie in 2..{MAX_NODES}, got {n_nodes}")
    rng = np.random.default_rng(seed)
    nodes = generators.waypoints(rng, LandMask.whitsunday(), n_nodes)
    prizes = generators.task_weights(rng, n_nodes)
    prizes[:2] = 0.0
    return RouteProblem(
        nodes=nodes, start=0, end=1, speed=speed, node_prize=prizes,
        budget=PAPER_ROUTE_BUDGET * PAPER_NODE_BUDGET_SHARE if budget is None else budget,
        name=f"paper-nodes-seed{seed}",
    )


def paper_trajectory_problem(
    seed: int = DEFAULT_SEED,
    n_vortices: int | None = None,
    n_obstacles: int | None = None,
    distance: tuple[float, float] = (3000.0, 7000.0),
    max_current: float | None = None,
    window: MapWindow | None = None,
    depth: tuple[float, float] = (0.0, 100.0),
) -> TrajectoryProblem:
    """The OPP problem of §2.3: a leg between two water points of the Whitsunday window.

    5–10 Lamb vortices (Eq. 8), 3–6 obstacles (half moving, uncertainty growing), the
    real coast as land; start and goal are at least 200 m from land and
    ``distance`` metres apart. ``max_current`` caps the field's speed in the window
    (m/s; ``None``: 0.8, ``math.inf``: uncapped, see
    :func:`riimpii.models.generators.lamb_vortices`). ``window``: another map (a
    :class:`~riimpii.models.region.RegionWindow` anywhere), its land and frame
    (recorded as ``projection``) instead of the Whitsunday window's. Start and goal
    depths are drawn from U(``depth``) m, by default Eq. 4's U(0, 100), the vehicle's band.
    """
    for name, count in (("n_vortices", n_vortices), ("n_obstacles", n_obstacles)):
        if count is not None and not 0 <= count <= MAX_GENERATED:
            raise ProblemError(f"{name}: must lie in 0..{MAX_GENERATED}, got {count}")
    rng = np.random.default_rng(seed)
    land = LandMask.whitsunday() if window is None else LandMask.for_window(window)
    for _ in range(MAX_END_DRAWS):
        ends = land.water_points(rng, 2, clearance=200.0)
        if distance[0] <= np.linalg.norm(ends[1] - ends[0]) <= distance[1]:
            break
    else:
        raise ProblemError(f"distance: no two water points {distance[0]:g}–{distance[1]:g} m apart "
                           f"found in {MAX_END_DRAWS} draws; is the window that large?")
    depths = rng.uniform(depth[0], depth[1], size=2)
    start, goal = np.column_stack([ends, depths])
    bounds = (WHITSUNDAY_WINDOW if window is None else window).bounds
    current = generators.lamb_vortices(
        rng, bounds, int(rng.integers(5, 11)) if n_vortices is None else n_vortices,
        max_current=max_current)
    obstacles = generators.obstacles(
        rng, land, int(rng.integers(3, 7)) if n_obstacles is None else n_obstacles,
        keep_clear=np.vstack([start, goal]))
    vehicle = Vehicle()
    return TrajectoryProblem(
        start=start, goal=goal, vehicle=vehicle, current=current, land=land, obstacles=obstacles,
        bounds={"low": [bounds[0], bounds[1], vehicle.min_depth],
                "high": [bounds[2], bounds[3], vehicle.max_depth]},
        n_control=8, name=f"paper-trajectory-seed{seed}",
        projection=None if window is None else window.projection,
    )


def _embedded(name: str):
    text = (files("riimpii") / "data" / name).read_text(encoding="utf-8")
    return problem_from_dict(loads(text, name))


def default_route_problem() -> RouteProblem:
    """The embedded default TAMP problem (``paper_route_problem(seed=1)`` as shipped)."""
    return _embedded("default_route.json")


def default_trajectory_problem() -> TrajectoryProblem:
    """The embedded default OPP problem, as shipped.

    It is ``paper_trajectory_problem(seed=1, max_current=math.inf, depth=(5.0, 60.0))``:
    the uncapped field, depths from U(5, 60) m. A shipped default stays fixed for its
    users whatever the generator's own defaults (its cross-currents of 0.7–1.1 m/s exceed the sway limit
    along the straight line, which the quickstart shows).
    """
    return _embedded("default_trajectory.json")

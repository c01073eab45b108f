"""``lattice``: shortest travel time on a fine grid, the 2-D global reference for paths.

A grid over the search box, each node linked to its neighbours along a stencil of 8,
16 or 32 directions; every link's time is the exact time of a straight segment in the
locally uniform current (the current at the link's midpoint, flown by the ground-speed
rule of :mod:`riimpii.models.kinematics`); links that the current forbids, that touch
land or an obstacle's uncertainty disc, are dropped; Dijkstra
(``scipy.sparse.csgraph.dijkstra``) finds the fastest path. The graph path's error is
set by the directions, not the grid spacing (a path of grid links mixes the two
stencil directions that bracket the best heading): measured on a four-vortex case, 8
neighbours +7 %, 16 neighbours +1.5 %, 32 neighbours +0.5 %; in a uniform current the
worst case is 1/cos(Δ/2) − 1 for the largest angle Δ between stencil directions
(+2.8 % with 16, +1.3 % with 32; the ``zermelo`` bench suite's cross-current leg
measures +3.1 % and +1.2 %).

**Refinement.** That error is continuous, so the graph path is then refined under the
problem's own evaluator (:class:`RefinedPolyline`): vertices whose removal does not
worsen the path are dropped (a zigzag between two stencil directions straightens;
in a uniform current the straight line, the optimum, remains), then the remaining
vertices move (Powell, at most ``refine_evals`` evaluations). Every candidate is
compared by (violation, Eq. 10 cost), so refining never makes the path worse and a
feasible path stays feasible. On the ``zermelo`` suite the refined path is within
0.3 % of the closed forms with 16 directions and 0.2 % with 32 (0 % for the uniform
currents), where the graph paths are up to 3.1 % and 1.2 % above.

**Default stencil: 32.** Chosen by measurement on the paper OPP scenarios
(``paper_trajectory_problem(seed)``, seeds 1–20, both refined): 32 directions were
never slower than 16, 1.2 % faster in the median and up to 17.6 % (seed 1: 2,619 s
against 3,178 s; the sway limit in strong vortex currents leaves few admissible
headings, and 16 directions miss them), for 2.4 times the CPU time (median 7.9 s
against 3.3 s per leg here). Refinement cannot make up for a missed corridor (it
gained a median 0.8 % on the 16-direction paths, at most 6 %); more directions can.

Approximations, all checked afterwards by the problem's evaluator, which decides the
status:

- **Depth.** The graph is horizontal (currents are horizontal); the returned path
  changes depth linearly with horizontal arc length from the start's to the goal's.
  Obstacles are treated as vertical discs whatever their shape (conservative for
  spheres).
- **Time.** Links are timed and obstacles placed at the time the vehicle reaches the
  link's tail. In a steady current with static obstacles that time is not needed and
  the graph is exact. Otherwise the times come from the previous pass (the first pass
  takes the still-water time of the straight distance), for ``passes`` passes: the
  arrival times of the nodes on the fastest path are exact for the graph they were
  computed in, so moving obstacles are placed where they are when the vehicle passes.
- **Clearance.** The signed distance to land and the obstacle clearance are
  1-Lipschitz in space (√2 for the bilinear raster, used as the bound), so a link is
  clear when its ends are far enough from everything, and otherwise when samples δ
  apart along it keep δ·√2/2 clearance: no point between them can then touch.
- **Sway and yaw rate.** With ``sway_limit`` a link is dropped where the cross-current
  exceeds the vehicle's ``max_sway`` (the evaluator's sway, riimpii's reading of
  Eq. 1–2). The path has corners, which the graph does not see: the evaluator flies
  each as an arc within half of its segments and checks the sway over the headings it
  sweeps (``docs/physics.md``, Turns). The refinement drops and moves the vertices
  under that check, so a sharp zigzag between sway-safe headings straightens or stays
  flagged.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.errors import OptionError, ProblemError
from riimpii.models.kinematics import ground_speed
from riimpii.models.vehicle import Vehicle
from riimpii.options import option
from riimpii.problems.trajectory import TrajectoryProblem
from riimpii.registry import register_backend

STENCILS = {
    8: ((1, 0), (1, 1)),
    16: ((1, 0), (1, 1), (2, 1)),
    32: ((1, 0), (1, 1), (2, 1), (3, 1), (3, 2)),
}
"""Generating directions (di, dj) of each stencil; all sign changes and swaps are added."""

LIPSCHITZ = math.sqrt(2.0)
"""Bound on how fast a clearance (m) changes per metre (bilinear raster of a distance)."""

MIN_SAMPLE_SPACING_CELLS = 0.5
"""Samples along a link lie at most this many grid spacings apart."""


@dataclasses.dataclass(frozen=True)
class LatticeOptions:
    neighbours: int = option(32, "stencil size: 8, 16 or 32 directions per node", low=8, high=32)
    spacing: float | None = option(
        None, "grid spacing, m; None: the problem's sample_spacing, coarsened to at most "
        "max_nodes nodes", low=0.0, low_open=True)
    max_nodes: int = option(250_000, "largest number of grid nodes (memory and time bound)",
                            low=100, high=20_000_000)
    passes: int = option(3, "Dijkstra passes that refine the link times where currents or "
                         "obstacles change in time (one pass otherwise)", low=1, high=10)
    sway_limit: bool = option(True, "drop links whose cross-current exceeds the vehicle's max_sway")
    refine: bool = option(True, "refine the lattice polyline under the problem's evaluator: drop "
                          "vertices that do not pay, then move the rest (Powell)")
    refine_evals: int = option(2000, "most evaluations of the vertex-moving refinement", low=1)


@dataclasses.dataclass(frozen=True)
class _Grid:
    """Nodes at start + (i, j)·h inside the search box; the start is node ``start_index``."""

    x: np.ndarray
    y: np.ndarray
    spacing: float
    start_index: int

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.y), len(self.x)

    @property
    def size(self) -> int:
        return len(self.x) * len(self.y)

    def points(self) -> np.ndarray:
        """(size, 2) node positions, index = j·nx + i."""
        xx, yy = np.meshgrid(self.x, self.y)
        return np.column_stack([xx.ravel(), yy.ravel()])


@dataclasses.dataclass(frozen=True)
class LatticePath:
    """The best lattice path found: its solution, its evaluation and facts about the graph."""

    solution: dict | None
    evaluation: dict | None
    facts: dict


def lattice_path(problem: TrajectoryProblem, options: LatticeOptions | None = None,
                 deadline: float | None = None) -> LatticePath:
    """The fastest lattice path from start to goal (``solution`` None when there is none).

    Every pass's path is evaluated by the problem and the best (feasible first, then
    the Eq. 10 cost) is kept, then refined (:class:`RefinedPolyline`) unless
    ``options.refine`` is off. Past ``deadline`` (``time.perf_counter`` seconds; a
    caller's time limit) no further pass starts and the refinement stops with what
    it has. Raises :class:`~riimpii.errors.OptionError` for a
    stencil size other than 8, 16 or 32 and :class:`~riimpii.errors.ProblemError`
    when the grid would exceed ``max_nodes``, before building it.
    """
    options = options or LatticeOptions()
    if options.neighbours not in STENCILS:
        raise OptionError(f"neighbours: must be one of 8, 16, 32, got {options.neighbours}")
    grid = _grid(problem, options)
    points = np.vstack([grid.points(), problem.goal[None, :2]])
    goal_index = grid.size
    steady = problem.current.is_steady and not _moving(problem)
    passes = 1 if steady else options.passes
    offsets = np.linalg.norm(points - problem.start[:2], axis=1)
    arrival = problem.start_time + offsets / problem.vehicle.speed
    best: tuple[tuple[float, float], dict, dict] | None = None
    facts = {"nodes": grid.size, "spacing": grid.spacing, "neighbours": options.neighbours,
             "passes": passes}
    links = _links(grid, points, options.neighbours)
    table = _half_grid_current(problem, grid)
    usable = None
    for done in range(passes):
        if done and _past(deadline):
            break
        if usable is None or table is None:
            link_time, keep = _link_times(problem, table, links, points, arrival, options.sway_limit,
                                          grid.spacing)
            usable = (links.tail[keep], links.head[keep], link_time[keep], links.length[keep])
        graph = _graph(problem, grid, points, arrival, usable)
        times, predecessors = dijkstra(graph, indices=grid.start_index, return_predecessors=True)
        facts["edges"] = int(graph.nnz)
        if not np.isfinite(times[goal_index]):
            break
        chain = [goal_index]
        while chain[-1] != grid.start_index:
            chain.append(int(predecessors[chain[-1]]))
        vertices = _with_depth(problem, _simplified(points[chain[::-1]]))
        solution = {"waypoints": vertices[1:-1].tolist()}
        evaluation = problem.evaluate(solution, state=False)
        rank = path_rank(evaluation)
        if best is None or rank < best[0]:
            best = (rank, solution, evaluation)
            facts["graph_time"] = float(times[goal_index])
        # The next pass places obstacles and currents at these arrival times.
        arrival = np.where(np.isfinite(times), problem.start_time + times, arrival)
    if best is None:
        return LatticePath(None, None, facts)
    _, solution, evaluation = best
    facts["lattice_time"] = evaluation["time"]
    if options.refine:
        waypoints = np.reshape(solution["waypoints"], (-1, 3))
        vertices = np.vstack([problem.start, waypoints, problem.goal])[:, :2]
        refined = RefinedPolyline(problem, vertices, evaluation, deadline)
        refined.refine(grid.spacing, options.refine_evals)
        solution, evaluation = refined.solution, refined.evaluation
        facts["refine_evals"] = refined.evals
    return LatticePath(solution, evaluation, facts)


def _past(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


class _OutOfTime(Exception):
    """Raised inside the refinement when its deadline has passed."""


def path_rank(evaluation: dict) -> tuple[float, float]:
    """Feasibility first, then the Eq. 10 cost: how every candidate path is compared."""
    return evaluation["violation"], evaluation["cost"]


class RefinedPolyline:
    """A horizontal polyline (start, vertices, goal) improved under the problem's evaluator.

    The lattice path is the fastest in its graph, but its segments follow the stencil's
    directions: where the best heading lies between two of them it zigzags (in a
    uniform current its time is 1/cos(Δ/2) above the straight line's, Δ the angle
    between them), and where the best path curves its corners sit on grid nodes.
    Both are continuous errors that the evaluator, the single source of truth, can
    remove: :meth:`shortcut` drops every vertex whose removal does not worsen the
    path, :meth:`relax` then moves the remaining vertices. Every candidate is
    evaluated in full (time, currents and obstacles at the time the vehicle is
    there, every violation; depth linear in arc length) and compared by
    (violation, cost), so the polyline only ever gets better and a feasible lattice
    path stays feasible.
    """

    def __init__(self, problem: TrajectoryProblem, vertices: np.ndarray, evaluation: dict,
                 deadline: float | None = None):
        self.problem = problem
        self.vertices = np.array(vertices, dtype=float)
        self.evaluation = evaluation
        self.deadline = deadline
        self.evals = 0

    def refine(self, scale: float, max_evals: int) -> None:
        """:meth:`shortcut`, then :meth:`relax`; past the deadline the incumbent stays."""
        try:
            self.shortcut()
            self.relax(scale, max_evals)
        except _OutOfTime:
            pass

    @property
    def solution(self) -> dict:
        return self._solution(self.vertices)

    def _solution(self, vertices: np.ndarray) -> dict:
        return {"waypoints": self._waypoints(vertices).tolist()}

    def _waypoints(self, vertices: np.ndarray) -> np.ndarray:
        return _with_depth(self.problem, vertices)[1:-1]

    def _evaluate(self, vertices: np.ndarray) -> dict:
        if _past(self.deadline):
            raise _OutOfTime
        self.evals += 1
        # an array, not the solution's lists: no nested list to check entry by entry
        return self.problem.evaluate({"waypoints": self._waypoints(vertices)}, state=False)

    def _offer(self, vertices: np.ndarray) -> dict:
        """Evaluate ``vertices`` and keep them when they are no worse than the incumbent."""
        evaluation = self._evaluate(vertices)
        if path_rank(evaluation) <= path_rank(self.evaluation):
            self.vertices, self.evaluation = vertices, evaluation
        return evaluation

    def shortcut(self) -> None:
        """Drop interior vertices one at a time while that does not worsen the path.

        A zigzag between two stencil directions loses a corner at every accepted
        removal (the chord's heading lies between theirs); in a uniform current the
        straight line, the optimum, is what remains.
        """
        improved = True
        while improved:
            improved, i = False, 1
            while i < len(self.vertices) - 1:
                candidate = np.delete(self.vertices, i, axis=0)
                if self._offer(candidate) is self.evaluation:
                    improved = True
                else:
                    i += 1

    def relax(self, scale: float, max_evals: int) -> None:
        """Move the interior vertices to lower the Eq. 10 cost (Powell within the search box).

        ``scale`` (m, the grid spacing) is the unit of the moves: Powell's first line
        searches step about one grid spacing, its position tolerance is a thousandth of
        it. Powell needs no derivative, which the evaluator's sampling (chord counts
        change as a segment's length does) and its max-type violations do not have.
        """
        from scipy.optimize import minimize

        if len(self.vertices) <= 2:
            return
        origin = self.vertices.copy()
        interior = origin[1:-1]
        low = (self.problem.bounds_low[:2] - interior) / scale
        high = (self.problem.bounds_high[:2] - interior) / scale

        def cost(moves: np.ndarray) -> float:
            candidate = origin.copy()
            candidate[1:-1] = interior + scale * moves.reshape(-1, 2)
            return self._offer(candidate)["cost"]

        minimize(cost, np.zeros(interior.size), method="Powell",
                 bounds=list(zip(low.ravel(), high.ravel(), strict=True)),
                 options={"maxfev": max_evals, "xtol": 1e-3, "ftol": 1e-10})


def _moving(problem: TrajectoryProblem) -> bool:
    return any(any(o.velocity[:2]) or o.growth > 0 for o in problem.obstacles.obstacles)


def _grid(problem: TrajectoryProblem, options: LatticeOptions) -> _Grid:
    low, high, start = problem.bounds_low, problem.bounds_high, problem.start
    width, height = float(high[0] - low[0]), float(high[1] - low[1])
    # the smallest s with (width/s + 1)(height/s + 1) <= max_nodes: a grid holds at most that many
    n = options.max_nodes
    fits = ((width + height) + math.sqrt((width + height) ** 2 + 4 * n * width * height)) / (2 * n)
    spacing = options.spacing or max(problem.sample_spacing, fits)
    axes, offsets = [], []
    for axis in (0, 1):
        below = math.floor((start[axis] - low[axis]) / spacing + 1e-9)
        above = math.floor((high[axis] - start[axis]) / spacing + 1e-9)
        axes.append(start[axis] + spacing * np.arange(-below, above + 1))
        offsets.append(below)
    size = len(axes[0]) * len(axes[1])
    if size > options.max_nodes:
        raise ProblemError(f"bounds: a {spacing:g} m lattice over the search box has {size} nodes "
                           f"(max_nodes {options.max_nodes}); raise spacing or max_nodes")
    return _Grid(axes[0], axes[1], spacing, offsets[1] * len(axes[0]) + offsets[0])


def _directions(neighbours: int) -> np.ndarray:
    found = set()
    for di, dj in STENCILS[neighbours]:
        for a, b in ((di, dj), (dj, di)):
            for sa in (1, -1):
                for sb in (1, -1):
                    found.add((sa * a, sb * b))
    return np.array(sorted(found))


@dataclasses.dataclass(frozen=True)
class _Links:
    """Directed links tail → head: the grid links, one block per stencil direction, then the goal's.

    Block k holds the links along ``directions[k]`` = (di, dj) (columns, rows), from
    every node whose head stays on the grid, in node order: its tails are the nodes
    (j, i) of a rectangle, so the block's current on the half-spacing grid is three
    strided slices (:func:`_grid_link_times`). The goal's links (the last
    ``len(tail) − n_grid``) join it from every grid node within the stencil's reach.
    ``length``: each link's length, m.
    """

    tail: np.ndarray
    head: np.ndarray
    length: np.ndarray
    directions: np.ndarray
    n_grid: int


def _links(grid: _Grid, points: np.ndarray, neighbours: int) -> _Links:
    ny, nx = grid.shape
    jj, ii = np.divmod(np.arange(grid.size), nx)
    directions = _directions(neighbours)
    tails, heads, lengths = [], [], []
    for di, dj in directions:
        inside = (ii + di >= 0) & (ii + di < nx) & (jj + dj >= 0) & (jj + dj < ny)
        tail = np.flatnonzero(inside)
        tails.append(tail)
        heads.append(tail + dj * nx + di)
        lengths.append(np.full(len(tail), grid.spacing * math.hypot(di, dj)))
    n_grid = sum(len(tail) for tail in tails)
    reach = float(np.abs(directions).max()) * grid.spacing * math.sqrt(2.0)
    to_goal = np.linalg.norm(points[:-1] - points[-1], axis=1)
    near_goal = np.flatnonzero(to_goal <= reach)
    tails.append(near_goal)
    heads.append(np.full(len(near_goal), len(points) - 1))
    lengths.append(to_goal[near_goal])
    return _Links(np.concatenate(tails), np.concatenate(heads), np.concatenate(lengths), directions,
                  n_grid)


def _half_grid_current(problem: TrajectoryProblem, grid: _Grid) -> np.ndarray | None:
    """A steady current on the half-spacing grid (2ny−1, 2nx−1, 2), m/s; None if unsteady.

    Every grid link's ends and middle lie on it: about 4 evaluations a node instead
    of 3 a link.
    """
    if not problem.current.is_steady:
        return None
    half = 0.5 * grid.spacing
    xx, yy = np.meshgrid(grid.x[0] + half * np.arange(2 * len(grid.x) - 1),
                         grid.y[0] + half * np.arange(2 * len(grid.y) - 1))
    return problem.current.velocity(np.stack([xx, yy], axis=-1))


def _timed(tangent: np.ndarray, length: np.ndarray | float, currents: list[np.ndarray],
           vehicle: Vehicle, sway_limit: bool) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) of straight links of ``length`` (m) along unit ``tangent`` (E, 2) flown
    in the current (E, 2) at their tail, middle and head (``currents``, m/s), and
    which of them the vehicle can hold (see :func:`_link_times`); ``inf`` where not.

    The ground speed is :func:`~riimpii.models.kinematics.ground_speed`'s with the middle
    current (horizontal vectors); a zero-length link takes no time.
    """
    speed = ground_speed(tangent, currents[1], vehicle.speed)
    moving = np.broadcast_to(np.asarray(length) > 0, speed.shape)
    keep = np.isfinite(speed) | ~moving
    if sway_limit:
        tx, ty = tangent[:, 0], tangent[:, 1]
        for current in currents:
            keep &= np.abs(tx * current[:, 1] - ty * current[:, 0]) <= vehicle.max_sway
    time = np.where(moving, length / np.where(keep & moving, speed, 1.0), 0.0)
    return np.where(keep, time, np.inf), keep


def _grid_link_times(table: np.ndarray, links: _Links, spacing: float, vehicle: Vehicle,
                     sway_limit: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_timed` for the grid links, block by block, their currents read off ``table``.

    A block's links all have one direction and length, and their tails, middles and
    heads are the half-grid nodes (2j + f·dj, 2i + f·di), f = 0, 1, 2, over the
    rectangle of tails: three strided slices of the table, no gather.
    """
    ny, nx = (table.shape[0] + 1) // 2, (table.shape[1] + 1) // 2
    times, keeps = [], []
    for di, dj in links.directions:
        i0, i1 = max(0, -di), nx - max(0, di)
        j0, j1 = max(0, -dj), ny - max(0, dj)
        if i1 <= i0 or j1 <= j0:
            continue
        norm = math.hypot(di, dj)
        currents = [table[2 * j0 + f * dj:2 * (j1 - 1) + f * dj + 1:2,
                          2 * i0 + f * di:2 * (i1 - 1) + f * di + 1:2].reshape(-1, 2) for f in (0, 1, 2)]
        tangent = np.broadcast_to([di / norm, dj / norm], currents[0].shape)
        time, keep = _timed(tangent, spacing * norm, currents, vehicle, sway_limit)
        times.append(time)
        keeps.append(keep)
    return np.concatenate(times), np.concatenate(keeps)


def _link_currents(problem: TrajectoryProblem, a: np.ndarray, b: np.ndarray, t: np.ndarray,
                   duration: np.ndarray) -> list[np.ndarray]:
    """The current (E, 2) at the tail, middle and head of every link, at the time there."""
    return [problem.current.velocity(a + 0.5 * fraction * (b - a), t + 0.5 * fraction * duration)
            for fraction in (0, 1, 2)]


def _graph(problem: TrajectoryProblem, grid: _Grid, points: np.ndarray, arrival: np.ndarray,
           usable: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> csr_matrix:
    """The links the vehicle can fly (``usable``: their tails, heads, times and lengths)
    that stay clear, weighted by time, as a sparse matrix."""
    tail, head, time, length = usable
    clearance = _clearance(problem, points, arrival)
    clear = _links_clear(problem, points, tail, head, length, arrival[tail], time, clearance,
                         grid.spacing)
    n = len(points)
    return csr_matrix((np.maximum(time[clear], 1e-12), (tail[clear], head[clear])), shape=(n, n))


def _link_times(problem: TrajectoryProblem, table: np.ndarray | None, links: _Links,
                points: np.ndarray, arrival: np.ndarray, sway_limit: bool, spacing: float,
                ) -> tuple[np.ndarray, np.ndarray]:
    """Exact time of each straight link in the current at its midpoint (Eq. 2).

    Returns the times (s) and which links the vehicle can hold: a finite ground speed
    and, with ``sway_limit``, a cross-current within ``max_sway`` at the link's ends
    and middle (the evaluator takes the sway at chord midpoints all along it). With a
    steady current (``table``, the half-grid current) the grid links are timed block
    by block (:func:`_grid_link_times`); the rest read the current where and when the
    vehicle is on them.
    """
    first = 0 if table is None else links.n_grid
    tail, head, length = links.tail[first:], links.head[first:], links.length[first:]
    a, b = points[tail], points[head]
    delta = b - a
    tangent = np.divide(delta, length[:, None], out=np.zeros_like(delta), where=length[:, None] > 0)
    duration = length / problem.vehicle.speed
    currents = _link_currents(problem, a, b, arrival[tail], duration)
    time, keep = _timed(tangent, length, currents, problem.vehicle, sway_limit)
    if table is None:
        return time, keep
    grid_time, grid_keep = _grid_link_times(table, links, spacing, problem.vehicle, sway_limit)
    return np.concatenate([grid_time, time]), np.concatenate([grid_keep, keep])


def _clearance(problem: TrajectoryProblem, xy: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Distance (m) from land and every obstacle's disc at time ``t``; +inf when none."""
    clearance = np.full(len(xy), np.inf)
    if problem.land is not None:
        clearance = problem.land.signed_distance(xy)
    if len(problem.obstacles):
        discs = np.column_stack([xy, np.zeros(len(xy))])
        planar = [dataclasses.replace(o, center=(*o.center[:2], 0.0), shape="disc")
                  for o in problem.obstacles.obstacles]
        obstacles = type(problem.obstacles)(tuple(planar))
        clearance = np.minimum(clearance, obstacles.clearance(discs, t))
    return clearance


def _drift(problem: TrajectoryProblem) -> float:
    """Fastest change of an obstacle clearance in time, m/s (speed plus growth)."""
    return max((math.hypot(*o.velocity[:2]) + o.growth for o in problem.obstacles.obstacles),
               default=0.0)


def _links_clear(problem: TrajectoryProblem, points: np.ndarray, tail: np.ndarray, head: np.ndarray,
                 length: np.ndarray, t: np.ndarray, duration: np.ndarray, node_clearance: np.ndarray,
                 spacing: float) -> np.ndarray:
    """Which links (``length``, m) keep clear of land and obstacles (see the module notes)."""
    ends = np.minimum(node_clearance[tail], node_clearance[head])
    clear = ends >= LIPSCHITZ * 0.5 * length + _drift(problem) * duration
    doubtful = np.flatnonzero(~clear & (ends > 0))
    if len(doubtful) == 0:
        return clear
    step = MIN_SAMPLE_SPACING_CELLS * spacing
    count = max(2, math.ceil(float(length[doubtful].max()) / step) + 1)
    fraction = np.linspace(0.0, 1.0, count)
    a, b = points[tail[doubtful]], points[head[doubtful]]
    samples = a[:, None, :] + fraction[None, :, None] * (b - a)[:, None, :]
    times = t[doubtful, None] + fraction[None, :] * duration[doubtful, None]
    values = _clearance(problem, samples.reshape(-1, 2), times.ravel()).reshape(samples.shape[:2])
    need = LIPSCHITZ * 0.5 * length[doubtful] / (count - 1)
    clear[doubtful] = np.all(values >= need[:, None], axis=1)
    return clear


def _simplified(xy: np.ndarray) -> np.ndarray:
    """Drop interior vertices where the path goes straight on."""
    direction = np.diff(xy, axis=0)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    turning = np.abs(direction[1:, 0] * direction[:-1, 1] - direction[1:, 1] * direction[:-1, 0]) > 1e-9
    turning |= np.einsum("ij,ij->i", direction[1:], direction[:-1]) < 0
    return np.vstack([xy[:1], xy[1:-1][turning], xy[-1:]])


def _with_depth(problem: TrajectoryProblem, xy: np.ndarray) -> np.ndarray:
    """Vertices (n, 3) with depth linear in horizontal arc length from start to goal."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    fraction = arc / arc[-1] if arc[-1] > 0 else np.zeros(len(arc))
    depth = problem.start[2] + fraction * (problem.goal[2] - problem.start[2])
    vertices = np.column_stack([xy, depth])
    vertices[0], vertices[-1] = problem.start, problem.goal
    return np.clip(vertices, problem.bounds_low, problem.bounds_high)


@register_backend
class Lattice(Backend):
    """Dijkstra on a fine current-aware grid, then refined: the global travel-time reference.

    Deterministic; the graph is exact for a steady current and static obstacles (see
    the module notes for moving ones). The graph's fastest path is refined under the
    problem's evaluator (``refine``: vertices dropped where that does not worsen it,
    then moved by Powell's method), which removes the error of the stencil's
    directions (up to 3 % with 16 directions in a uniform current; the straight line
    comes back there) and never makes the path worse; ``raw`` keeps the graph's
    time (``graph_time``) and the unrefined path's evaluated time (``lattice_time``).
    No path through the lattice: status ``unknown`` with the reason.
    """

    name = "lattice"
    summary = ("Dijkstra on a fine current-aware grid, 8/16/32 directions, refined under the evaluator "
               "(deterministic reference)")
    capabilities = Capabilities(problem_kinds=frozenset({"trajectory"}))
    Options = LatticeOptions

    def solve(self, problem: TrajectoryProblem, options: LatticeOptions, context: SolveContext,
              ) -> Outcome:
        path = lattice_path(problem, options)
        if path.solution is None:
            return Outcome(status="unknown", stop_reason="converged", solution=None,
                           raw={**path.facts, "reason": "no lattice path reaches the goal"})
        context.record(path.solution, path.evaluation["cost"], path.evaluation["violation"],
                       evaluations=path.facts["passes"] + path.facts.get("refine_evals", 0))
        return Outcome(status="feasible", stop_reason="converged", solution=path.solution,
                       raw=path.facts)

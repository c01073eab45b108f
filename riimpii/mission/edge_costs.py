"""Expected edge times of the TAMP's waypoint graph from the sensed ocean (paper §3).

TAMP routes on expected edge times; a straight line through the current ignores the
coast, so an edge across an island would be cheap and a detour around it would be a
surprise. :func:`edge_costs` computes every edge's time on a coarse lattice over the
window's water instead:

- the vertices are one per cell of a square grid of ``spacing`` metres (its centre,
  or near the shore the point of the cell farthest from land, so that channels keep
  vertices; only those at least ``clearance`` from land) and the waypoints;
- an arc joins each grid vertex to its 16 neighbours (the 8 around it and the 8 a
  knight's move away), each waypoint to the grid vertices within
  ``CONNECTION_RADIUS`` spacings of it (the short connections) and, with ``direct``,
  every pair of waypoints by the straight line;
- an arc over land is left out, and so is one that meets the disc of a known obstacle
  as it is at the time the costs are read (a ``"disc"`` obstacle, a vertical cylinder
  through all depths; a sphere can be passed above or below and is left to the OPP),
  and one on which the sensed cross-current exceeds the vehicle's sway limit (Eq. 10:
  sway = −c·n̂, the current the vehicle must cancel across its heading) or beats the
  vehicle (no ground speed) at either end or the middle of the arc (of each
  ``spacing``-long chord on a direct arc); the others cost length / ground speed (the
  rule of :func:`riimpii.models.kinematics.ground_speed`) with the current at the
  arc's (chord's) middle;
- one :func:`scipy.sparse.csgraph.dijkstra` from all waypoints at once gives each
  edge's time and, through the predecessors, its water path.

An edge with no water path, or none that keeps the sway limit, gets an infinite time:
the mission leaves it out of TAMP's graph. The current and the obstacles are read at
one time (the start of the plan), as the sensed map is steady until the next update;
the grid's arcs keep ``clearance`` from an obstacle's disc as from land.

Accuracy: on open water with a uniform current the direct arc is the straight line,
which is then the fastest path, so the time is exact (to rounding). Without the direct
arcs (or where the straight line is blocked) a lattice path between two grid vertices
in still water is at most ``1/cos(θ/2) − 1`` longer than the straight line, θ =
atan(1/2) ≈ 26.6° the widest angle between two of the 16 headings: 2.75 %
(:data:`LATTICE_LENGTH_ERROR`). In a uniform current c (‖c‖ = u below the sway limit,
so every heading is allowed) its time T is at most R times the straight line's T₀,
``R = 1 / (1 − (1 − cos(γ/2)) V/(V − u))`` with ``γ = θ (1 + u/√(V² − u²))`` the
widest angle between the water-frame headings of two neighbouring arcs: through the
water the path is a polyline of length V T whose end is ‖d − cT‖ ≥ cos(γ/2) V T
away, and ‖d − cT‖ − VT falls by at least V − u per second of T. The two short
connections add at most ``(1 + R) √2 h / (V − u)`` for grid spacing h.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from riimpii.models.currents import CurrentField
from riimpii.models.kinematics import ground_speed
from riimpii.models.land import LandMask
from riimpii.models.obstacles import ObstacleSet
from riimpii.models.vehicle import Vehicle

LATTICE_SPACING = 250.0
"""Grid spacing of the lattice, metres (chosen by measurement: docs/tutorials/mission.md)."""
LATTICE_CLEARANCE = 50.0
"""Distance from land that a lattice vertex and arc keep, metres: the path the OPP is
seeded with then leaves room for the B-spline's rounding of its corners."""
CELL_SAMPLES = 8
"""Candidate positions per cell side for a vertex near the shore (:func:`_cell_vertices`)."""
CHORD_READINGS = np.array([0.0, 0.5, 1.0])
"""Where along each chord (fractions of it) the sensed current is read: the sway limit
and the ground speed must hold at each, the time is the middle's (``_MIDDLE``)."""
_MIDDLE = 1
CONNECTION_RADIUS = 1.5
"""A waypoint connects to the grid vertices within this many spacings of it."""
LATTICE_OFFSETS = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2))
"""Half of the 16-neighbourhood (the other half are the same arcs backwards), in cells."""
LATTICE_LENGTH_ERROR = 1.0 / math.cos(0.5 * math.atan(0.5)) - 1.0
"""Largest relative excess length of a 16-connected lattice path over the straight line
between two grid vertices (≈ 0.0275): the angle between neighbouring headings is at most
atan(1/2), and a direction between two of them is best made of both."""


@dataclasses.dataclass(frozen=True, eq=False)
class EdgeCosts:
    """Expected times and water paths between all waypoints in one sensed ocean.

    Attributes
    ----------
    times
        (k, k) fastest lattice time from waypoint i to waypoint j, seconds; ``inf``
        where no water path keeps the sway limit; 0 on the diagonal.
    vertices
        (n, 2) vertex positions, metres: the grid vertices, then the k waypoints.
    predecessors
        (k, n) the vertex before each vertex on the fastest path from waypoint i
        (scipy's −9999 where none).
    """

    times: np.ndarray
    vertices: np.ndarray
    predecessors: np.ndarray

    @property
    def n_waypoints(self) -> int:
        return len(self.times)

    @property
    def reachable(self) -> np.ndarray:
        """(k, k) whether a water path keeps the sway limit both ways (the TAMP's edges)."""
        finite = np.isfinite(self.times)
        return finite & finite.T

    def edges(self) -> np.ndarray:
        """(m, 2) the undirected edges i < j that :attr:`reachable` keeps."""
        return np.argwhere(np.triu(self.reachable, 1))

    def path(self, i: int, j: int) -> np.ndarray:
        """(n, 2) the water path from waypoint ``i`` to waypoint ``j``, metres.

        The polyline of vertex positions from ``i`` to ``j``, both included; an empty
        (0, 2) array where none exists.
        """
        k = self.n_waypoints
        first = len(self.vertices) - k
        source, vertex = first + i, first + j
        if i == j:
            return self.vertices[[source]]
        if not np.isfinite(self.times[i, j]):
            return np.zeros((0, 2))
        chain = [vertex]
        while vertex != source:
            vertex = int(self.predecessors[i, vertex])
            chain.append(vertex)
        return self.vertices[chain[::-1]]


@dataclasses.dataclass(frozen=True, eq=False)
class WaterLattice:
    """The lattice's geometry over one map: its vertices and the arcs over water.

    The coast does not change during a mission, the current does: built once per
    scenario, the lattice then prices its arcs in each sensed current map
    (:meth:`costs`), which needs no land check.

    Attributes
    ----------
    vertices
        (n, 2) vertex positions, metres: the grid vertices, then the waypoints.
    tails, heads
        (m,) the two vertex indices of each arc over water (flown both ways).
    chords
        (m,) chords each arc's current is read on (1 but on the direct arcs).
    margins
        (m,) the distance each arc keeps from land and from an obstacle's disc, metres:
        the lattice's ``clearance`` on the grid's arcs, 0 on the others.
    """

    vertices: np.ndarray
    tails: np.ndarray
    heads: np.ndarray
    chords: np.ndarray
    margins: np.ndarray
    n_waypoints: int

    @classmethod
    def build(
        cls,
        waypoints: np.ndarray,
        bounds: tuple[float, float, float, float],
        land: LandMask | None = None,
        spacing: float = LATTICE_SPACING,
        clearance: float = LATTICE_CLEARANCE,
        direct: bool = True,
    ) -> WaterLattice:
        """The lattice between ``waypoints`` (k, 2 or 3) over the window ``bounds``, metres.

        ``bounds`` is (xmin, ymin, xmax, ymax), cut into cells of about ``spacing``
        metres; ``land`` is the coast (``None``: open water). The grid vertices and
        their arcs keep ``clearance`` metres from land; the short connections and
        direct arcs need only water (the waypoints may lie closer to the shore).
        ``direct=False`` leaves the straight waypoint-to-waypoint arcs out (the
        lattice alone).
        """
        points = np.asarray(waypoints, dtype=float)[:, :2]
        k = len(points)
        xmin, ymin, xmax, ymax = bounds
        nx = max(1, round((xmax - xmin) / spacing))
        ny = max(1, round((ymax - ymin) / spacing))
        hx, hy = (xmax - xmin) / nx, (ymax - ymin) / ny
        gx, gy = np.meshgrid(xmin + (np.arange(nx) + 0.5) * hx, ymin + (np.arange(ny) + 0.5) * hy)
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        n_grid = len(grid)
        water = np.ones(n_grid, dtype=bool)
        if land is not None:
            grid, shore = _cell_vertices(land, grid, hx, hy)
            water = shore >= clearance
        vertices = np.concatenate([grid, points])

        tails, heads = [], []
        rows, cols = np.divmod(np.arange(n_grid), nx)
        for dx, dy in LATTICE_OFFSETS:
            r, c = rows + dy, cols + dx
            inside = (r >= 0) & (r < ny) & (c >= 0) & (c < nx) & water
            neighbour = r[inside] * nx + c[inside]
            keep = water[neighbour]
            tails.append(np.flatnonzero(inside)[keep])
            heads.append(neighbour[keep])
        radius = CONNECTION_RADIUS * max(hx, hy)
        near = np.linalg.norm(points[:, None, :] - grid[None, :, :], axis=-1) <= radius
        waypoint, node = np.nonzero(near & water[None, :])
        groups = [(np.concatenate(tails), np.concatenate(heads), clearance, False),
                  (n_grid + waypoint, node, 0.0, False)]
        if direct:
            first, second = np.triu_indices(k, 1)
            groups.append((n_grid + first, n_grid + second, 0.0, True))
        arcs = []
        for tail, head, need, long in groups:
            if land is not None:
                keep = _clear(land, vertices[tail], vertices[head], need)
                tail, head = tail[keep], head[keep]
            length = np.linalg.norm(vertices[head] - vertices[tail], axis=-1)
            chords = np.maximum(1, np.ceil(length / spacing)).astype(int) if long else np.ones(len(tail), int)
            arcs.append((tail, head, chords, np.full(len(tail), need)))
        tail, head, chords, margins = (np.concatenate(parts) for parts in zip(*arcs, strict=True))
        return cls(_frozen(vertices), _frozen(tail), _frozen(head), _frozen(chords), _frozen(margins), k)

    def costs(self, vehicle: Vehicle, current: CurrentField, at: float,
              obstacles: ObstacleSet | None = None) -> EdgeCosts:
        """Every edge's fastest time and water path in ``current`` and among
        ``obstacles`` (the known ones), both read at time ``at`` (s).

        Arcs whose sensed cross-current exceeds ``vehicle.max_sway``, and arcs that come
        nearer than their margin to a disc obstacle's uncertainty boundary at ``at``, are
        left out; one Dijkstra from all waypoints at once prices every edge.
        """
        n, k = len(self.vertices), self.n_waypoints
        tails, heads = self.vertices[self.tails], self.vertices[self.heads]
        forward, backward = _arc_times(tails, heads, current, at, vehicle, self.chords)
        blocked = ~_clear_of(obstacles, tails, heads, at, self.margins)
        forward[blocked] = backward[blocked] = np.inf
        tail = np.concatenate([self.tails, self.heads])
        head = np.concatenate([self.heads, self.tails])
        weight = np.concatenate([forward, backward])
        usable = np.isfinite(weight)
        graph = coo_matrix((weight[usable], (tail[usable], head[usable])), shape=(n, n)).tocsr()
        sources = n - k + np.arange(k)
        distance, predecessors = dijkstra(graph, directed=True, indices=sources,
                                          return_predecessors=True, min_only=False)
        times = distance[:, n - k:].copy()
        np.fill_diagonal(times, 0.0)
        return EdgeCosts(_frozen(times), self.vertices, _frozen(predecessors))


def edge_costs(
    waypoints: np.ndarray,
    vehicle: Vehicle,
    current: CurrentField,
    at: float,
    bounds: tuple[float, float, float, float],
    land: LandMask | None = None,
    spacing: float = LATTICE_SPACING,
    clearance: float = LATTICE_CLEARANCE,
    direct: bool = True,
    obstacles: ObstacleSet | None = None,
) -> EdgeCosts:
    """Every edge's expected time and water path between ``waypoints`` (k, 2 or 3), metres.

    :meth:`WaterLattice.build` with these arguments, priced by :meth:`WaterLattice.costs`
    in ``current`` and among ``obstacles`` at time ``at`` (s).
    """
    lattice = WaterLattice.build(waypoints, bounds, land, spacing, clearance, direct)
    return lattice.costs(vehicle, current, at, obstacles)


def _arc_times(a: np.ndarray, b: np.ndarray, current: CurrentField, at: float, vehicle: Vehicle,
               chords: int | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) from ``a`` to ``b`` and back along straight arcs (m, 2), each cut into ``chords``.

    Each chord costs its length over the ground speed with the current at its middle;
    an arc is ``inf`` where a chord's cross-current exceeds ``vehicle.max_sway``, or the
    current beats the vehicle, at the chord's middle or either end (a knight's-move arc
    is 2.2 spacings long: a current that varies along it can keep its middle within the
    limit and break it over hundreds of metres either side).
    """
    chords = np.broadcast_to(np.asarray(chords, dtype=int), (len(a),))
    arc = np.repeat(np.arange(len(a)), chords)
    first = np.concatenate([[0], np.cumsum(chords)[:-1]]).astype(int)
    fraction = ((np.arange(len(arc)) - np.repeat(first, chords))[:, None] + CHORD_READINGS) \
        / np.repeat(chords, chords)[:, None]
    delta = b - a
    length = np.linalg.norm(delta, axis=-1)
    tangent = np.divide(delta, length[:, None], out=np.zeros_like(delta), where=length[:, None] > 0)
    points = a[arc, None, :] + fraction[..., None] * delta[arc, None, :]
    flow = current.velocity(points.reshape(-1, 2), at).reshape(*points.shape)
    along = tangent[arc, None, :]
    across = np.abs(flow[..., 0] * along[..., 1] - flow[..., 1] * along[..., 0]).max(axis=1)
    chord = (length / chords)[arc]
    tangent3 = np.concatenate([np.broadcast_to(along, flow.shape), np.zeros((*flow.shape[:2], 1))], axis=-1)
    flow3 = np.concatenate([flow, np.zeros((*flow.shape[:2], 1))], axis=-1)
    times = []
    for sign in (1.0, -1.0):
        speed = ground_speed(sign * tangent3, flow3, vehicle.speed)
        flyable = np.isfinite(speed).all(axis=1) & (across <= vehicle.max_sway)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(flyable, chord / speed[:, _MIDDLE], np.inf)
        step[chord == 0] = 0.0
        times.append(np.add.reduceat(step, first) if len(step) else np.zeros(len(a)))
    return times[0], times[1]


def _clear_of(obstacles: ObstacleSet | None, a: np.ndarray, b: np.ndarray, at: float,
              need: np.ndarray) -> np.ndarray:
    """Whether each segment a→b (m, 2) keeps ``need`` (m,) metres from the uncertainty
    boundary of every disc obstacle as it is at time ``at`` (s)."""
    discs = ObstacleSet(tuple(o for o in (obstacles.obstacles if obstacles else ()) if o.shape == "disc"))
    if not len(discs):
        return np.ones(len(a), dtype=bool)
    flat = np.zeros((len(a), 1))
    now = np.full(len(a), float(at))
    gap = discs.chord_clearance(np.hstack([a, flat]), np.hstack([b, flat]), now, now)
    return gap >= need


def _cell_vertices(land: LandMask, centres: np.ndarray, hx: float, hy: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Each cell's vertex (n, 2) and its distance to the shore (n,), metres.

    The vertex is the cell's centre where the shore is a spacing away or more, else
    the point of the cell farthest from the shore among ``CELL_SAMPLES``² candidates:
    a channel narrower than a cell, or one that runs across the grid, then still has
    vertices along its middle.
    """
    shore = land.signed_distance(centres)
    vertices = centres.copy()
    near = np.flatnonzero(shore < max(hx, hy))
    offsets = (np.arange(CELL_SAMPLES) + 0.5) / CELL_SAMPLES - 0.5
    ox, oy = np.meshgrid(offsets * hx, offsets * hy)
    candidates = centres[near, None, :] + np.column_stack([ox.ravel(), oy.ravel()])[None, :, :]
    distance = land.signed_distance(candidates)
    best = np.argmax(distance, axis=1)
    rows = np.arange(len(near))
    vertices[near] = candidates[rows, best]
    shore[near] = distance[rows, best]
    return vertices, shore


def _clear(land: LandMask, a: np.ndarray, b: np.ndarray, need: float) -> np.ndarray:
    """Whether each segment a→b (m, 2) stays ``need`` metres or more from land.

    Sphere tracing on the signed distance d: from a point with d ≥ ``need`` the next
    ``d − need`` metres of the segment keep ``need`` too (the distance to the shore
    changes no faster than the position), so each step is that long, at least half a
    raster cell; the endpoint b is checked last. Open water takes a few long steps,
    a segment along the shore many short ones.
    """
    m = len(a)
    ok = np.ones(m, dtype=bool)
    if m == 0:
        return ok
    delta = b - a
    length = np.linalg.norm(delta, axis=-1)
    direction = np.divide(delta, length[:, None], out=np.zeros_like(delta), where=length[:, None] > 0)
    least = 0.5 * land.resolution
    active = np.arange(m)
    along = np.zeros(m)
    while len(active):
        distance = land.signed_distance(a[active] + along[:, None] * direction[active])
        blocked = distance < need
        ok[active[blocked]] = False
        finished = along >= length[active]
        step = np.maximum(distance - need, least)
        going = ~blocked & ~finished
        active, along = active[going], np.minimum(along[going] + step[going], length[active[going]])
    return ok


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array

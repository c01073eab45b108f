"""Separation of generalised subtour-elimination constraints (GSECs) on a support graph.

The orienteering polytope of Fischetti, Salazar-González & Toth (1998) asks, for every
node set S that does not contain the depot and every v ∈ S,

    x(δ(S)) ≥ 2 y_v,

where x(δ(S)) is the total value of the edges with exactly one end in S: a visited node
must be joined to the depot by two edge-disjoint paths. Given a fractional point (x*, y*)
on an undirected (multi)graph, this module finds such cuts that (x*, y*) violates:

- :func:`component_cuts` — the cheap heuristic: every connected component of the
  support graph {e : x*_e > 0} that misses the depot gives x*(δ(C)) = 0, so it is
  violated as soon as some y*_v > 0 in it (exact for integer points);
- :func:`min_cut_cuts` — the exact separation: for each candidate v, a minimum
  depot–v cut of the capacities x* (max-flow by shortest augmenting paths on the
  dense capacity matrix, compiled with numba; a generic sparse max-flow costs about
  2 ms a call here, through scipy's checks, against tens of µs); the cut is kept when
  its value is below 2 y*_v by more than the tolerance.

Both return :class:`Cut` objects carrying the node set and the node v of largest y*
in it (the strongest right-hand side for that set). Nothing here knows about SCIP.
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))

RESIDUAL_EPSILON = 1e-12
"""Residual capacities at or below this count as saturated in the max-flow."""


@dataclasses.dataclass(frozen=True)
class Cut:
    """The GSEC x(δ(S)) ≥ 2 y_node, with its violation at the point it was found for."""

    members: np.ndarray
    """Sorted node indices of S (never the depot)."""
    node: int
    """The node v ∈ S on the right-hand side."""
    violation: float
    """2 y*_v − x*(δ(S)) at the separated point (> 0)."""


def crossing(edges: np.ndarray, members: np.ndarray, n_nodes: int) -> np.ndarray:
    """Boolean mask of the edges with exactly one end in ``members`` (δ(S))."""
    inside = np.zeros(n_nodes, dtype=bool)
    inside[members] = True
    return inside[edges[:, 0]] != inside[edges[:, 1]]


def component_cuts(
    edges: np.ndarray, x: np.ndarray, y: np.ndarray, depot: int, tolerance: float = 1e-6
) -> list[Cut]:
    """GSECs from the connected components of the support graph that miss the depot.

    Parameters
    ----------
    edges
        (m, 2) node pairs of the (multi)graph's edges.
    x
        (m,) edge values x*_e in [0, 1].
    y
        (n,) node values y*_v in [0, 1].
    depot
        The node every visited node must be connected to.
    tolerance
        Edges with x*_e ≤ tolerance are not in the support; a cut is returned only
        when it is violated by more than this.

    Returns
    -------
    list of Cut
        One cut per violated component, S = the component.
    """
    n = len(y)
    labels = _components(edges, x > tolerance, n)
    cuts = []
    for label in np.unique(labels):
        if label == labels[depot]:
            continue
        members = np.flatnonzero(labels == label)
        cut = _cut_if_violated(edges, x, y, members, tolerance)
        if cut is not None:
            cuts.append(cut)
    return cuts


def min_cut_cuts(
    edges: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    depot: int,
    tolerance: float = 1e-6,
    max_cuts: int | None = None,
) -> list[Cut]:
    """Exact GSEC separation by minimum depot–v cuts, v in decreasing order of y*.

    Every node v with y*_v > tolerance is tried unless it already lies in the set of
    a cut found in this call (that cut's right-hand side uses the set's largest y*,
    which is at least y*_v). The returned sets are the sink sides of the minimum cuts.
    For each v the search is complete: if no cut is returned for v, then
    x*(δ(S)) ≥ 2 y*_v − tolerance for every S ∋ v missing the depot.

    Parameters
    ----------
    edges, x, y, depot, tolerance
        As for :func:`component_cuts`.
    max_cuts
        Stop after this many cuts (``None``: try every candidate).
    """
    n = len(y)
    capacity = np.zeros((n, n))
    np.add.at(capacity, (edges[:, 0], edges[:, 1]), x)
    capacity += capacity.T
    covered = np.zeros(n, dtype=bool)
    cuts: list[Cut] = []
    for v in np.argsort(-y, kind="stable"):
        if y[v] <= tolerance or v == depot or covered[v]:
            continue
        source_side = source_side_of_min_cut(capacity, depot, int(v))
        members = np.flatnonzero(~source_side)
        cut = _cut_if_violated(edges, x, y, members, tolerance)
        if cut is None:
            continue
        cuts.append(cut)
        covered[members] = True
        if max_cuts is not None and len(cuts) >= max_cuts:
            break
    return cuts


def is_connected_to_depot(edges: np.ndarray, chosen: np.ndarray, visited: np.ndarray, depot: int) -> bool:
    """True when every visited node and every chosen edge lies in the depot's component."""
    labels = _components(edges, chosen, len(visited))
    in_depot = labels == labels[depot]
    return bool(np.all(in_depot[visited]) and np.all(in_depot[edges[chosen, 0]]))


def _components(edges: np.ndarray, keep: np.ndarray, n: int) -> np.ndarray:
    ones = np.ones(int(keep.sum()), dtype=np.int8)
    graph = csr_matrix((ones, (edges[keep, 0], edges[keep, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


@numba.njit(cache=True)
def source_side_of_min_cut(capacity: np.ndarray, source: int, sink: int) -> np.ndarray:
    """The source side of a minimum source–sink cut (Edmonds–Karp on a dense matrix).

    ``capacity`` is a symmetric (n, n) matrix of undirected edge capacities ≥ 0.
    Augments along shortest residual paths until none is left; the nodes still
    reachable from the source then form the source side of a minimum cut.
    """
    n = capacity.shape[0]
    residual = capacity.copy()
    parent = np.empty(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    while True:
        parent[:] = -1
        parent[source] = source
        queue[0] = source
        head, tail = 0, 1
        while head < tail and parent[sink] < 0:
            u = queue[head]
            head += 1
            for w in range(n):
                if parent[w] < 0 and residual[u, w] > RESIDUAL_EPSILON:
                    parent[w] = u
                    queue[tail] = w
                    tail += 1
        if parent[sink] < 0:
            return parent >= 0
        bottleneck = np.inf
        w = sink
        while w != source:
            bottleneck = min(bottleneck, residual[parent[w], w])
            w = parent[w]
        w = sink
        while w != source:
            residual[parent[w], w] -= bottleneck
            residual[w, parent[w]] += bottleneck
            w = parent[w]


def _cut_if_violated(
    edges: np.ndarray, x: np.ndarray, y: np.ndarray, members: np.ndarray, tolerance: float
) -> Cut | None:
    node = int(members[np.argmax(y[members])])
    violation = 2.0 * y[node] - float(x[crossing(edges, members, len(y))].sum())
    if violation <= tolerance:
        return None
    return Cut(members=members, node=node, violation=violation)

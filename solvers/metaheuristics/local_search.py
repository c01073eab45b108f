"""The ``local_search`` option: task-aware moves that keep a route elementary and within budget.

With local search on (the default for routes) every route backend is memetic: after
each generation's evaluation the best individual's route descends to a local optimum
of the moves below, and ``kicks`` iterated-local-search steps shake and re-descend it;
the result is written back into the population (Lamarckian), so the algorithm breeds
from the polished route. The moves (:func:`descend`):

- *insert* an unvisited node, or a task edge u–v as an oriented pair (u → v or v → u),
  into the gap where it adds the most prize per second (its cheapest detour);
- *drop* one or two interior visits (frees time, or restores a task edge they split);
- *swap* one or two visits for an unvisited node or task, in place or at that
  segment's cheapest gap (a task for another task is one such swap);
- *2-opt* (reverse a stretch) and *or-opt* (move a stretch of up to three visits
  elsewhere, either way round) on the sequence;
- *split insert*: an unvisited node beside its task partner on the route and beside a
  route neighbour of its own, the stretch between the two reversed, so a long task edge
  whose one end the route already visits is driven once as part of the way instead of
  there and back from a single gap (:func:`split_insert_delta`);
- *insert and repair*: put an unvisited segment in over the budget (at its cheapest gap
  or split insert), then drop the visits of least prize per second saved until it fits,
  so a far-away task that no exchange of one or two visits pays for is still reached.

Every move is priced in O(1) from the problem's time matrix (prefix sums of the route's
forward and reversed times, so asymmetric times are exact) and its edge and node
prizes, never by re-evaluating the route; a move is taken only when it keeps the route
on existing edges and within the budget and improves the cost (equal cost and less
time counts: the time saved is what a later insert spends). Moves are tried only
between a node and its candidate list (its ``NEIGHBOURS`` nearest nodes by time plus
its task partners, however far), so a pass costs O(L · NEIGHBOURS) rather than O(n²);
a segment none of whose candidates is on the route tries every gap, so nothing
depends on tasks joining near neighbours.

What comes from the orienteering literature: from EA4OP (Kobeaga, Merino and Lozano,
"An efficient evolutionary algorithm for the orienteering problem", 2018; its public
``op-solver`` code) the *add* rule (insert by prize per unit of added length, the
positions taken next to the node's nearest route nodes), the *drop* rule (remove by
least prize per unit of length saved until feasible) and neighbour lists for the
sequence moves, and its mutation as a shake (:meth:`Neighbourhood.add_reorder_drop`:
add segments over the budget, shorten the sequence by 2-opt and or-opt, drop until it
fits); from the ILS of Vansteenwegen et al. (2009) the other shake (remove a run of
consecutive visits, then re-insert) and swap/replace moves. The descent returns to
Python every :func:`move_batch` moves (and the shake's reordering every ``MOVE_BATCH``)
to ask the solve's clock, so ``time_limit`` holds.
``local_search=False`` is the paper's plain algorithms.
"""

from __future__ import annotations

import dataclasses
import weakref
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.solvers.metaheuristics.encodings import Evaluated, RouteSpace, route_of

COST_TOLERANCE = 1e-12
TIME_TOLERANCE = 1e-9
"""Relative slack below which a cost or time change is rounding, not an improvement."""


INSERT, REMOVE, TWO_OPT, OR_OPT, SWAP, SPLIT_INSERT = 0, 1, 2, 3, 4, 5
"""Move kinds of :func:`move_delta` and :func:`apply_move`."""

MOVE_BATCH = 32
"""Moves one compiled :func:`descend` call applies before it returns to check the clock,
on problems of up to ``BATCH_NODES`` nodes (:func:`move_batch`)."""

BATCH_NODES = 100
"""Problem size (nodes) above which a descent returns to the clock after fewer moves."""


def move_batch(n_nodes: int) -> int:
    """Moves per compiled :func:`descend` call on a problem of ``n_nodes`` nodes.

    ``MOVE_BATCH`` up to ``BATCH_NODES`` nodes, then ∝ 1/n² (at least 1; 2 at 400 nodes):
    one move's pass prices every visit against every unvisited segment at its cheapest
    gap, O(L · segments) ∝ n², so a batch takes about as long at every size and the
    clock is asked as often (at 400 nodes 32 moves take about 0.09 s of CPU).
    """
    if n_nodes <= BATCH_NODES:
        return MOVE_BATCH
    return max(1, round(MOVE_BATCH * (BATCH_NODES / n_nodes) ** 2))


NEIGHBOURS = 8
"""Candidate-list length: the nearest nodes by travel time kept per node (task partners added)."""

MAX_OR_OPT = 3
"""Longest stretch of visits an or-opt move relocates."""

ADD_SHAKE_SHARE = 0.5
"""Share of the ``kicks`` that shake by add–reorder–drop rather than by removing a stretch."""

ADD_SHAKE_SEGMENTS = 3
"""Most segments one add–reorder–drop shake adds over the budget."""

REPAIR_TRIALS = 8
"""Segments an insert-and-repair step tries (those of most prize per second added)."""


@numba.njit(cache=True, inline="always")
def _cost(time, prize, paper, phi1, phi2, budget):
    if paper:
        return phi1 * abs(time - budget) / budget + phi2 / max(prize, 1.0)  # Eq. 7
    return -prize


@numba.njit(cache=True)
def _time_and_prize(route, length, times, edge_prize, node_prize):
    """Full evaluation of ``route[:length]`` (the closing node of a tour counted once)."""
    time = 0.0
    prize = node_prize[route[0]]
    for p in range(1, length):
        time += times[route[p - 1], route[p]]
        prize += edge_prize[route[p - 1], route[p]]
        if not (p == length - 1 and route[p] == route[0]):
            prize += node_prize[route[p]]
    return time, prize


@numba.njit(cache=True, inline="always")
def _better(cost, time, best_cost, best_time):
    slack = COST_TOLERANCE * (1.0 + abs(best_cost))
    if cost < best_cost - slack:
        return True
    return cost <= best_cost + slack and time < best_time - TIME_TOLERANCE * (1.0 + best_time)


@numba.njit(cache=True)
def _prefix_times(r, length, forward, backward, times):
    """forward[p]: time of r[0] → … → r[p]; backward[p]: of the same edges driven in reverse."""
    forward[0] = backward[0] = 0.0
    for p in range(1, length):
        forward[p] = forward[p - 1] + times[r[p - 1], r[p]]
        backward[p] = backward[p - 1] + times[r[p], r[p - 1]]


@numba.njit(cache=True, inline="always")
def _segment(x, y, times, edge_prize, node_prize):
    """Time and prize of the unvisited segment x (x = y) or of the oriented task x → y."""
    if x == y:
        return 0.0, node_prize[x]
    return times[x, y], node_prize[x] + node_prize[y] + edge_prize[x, y]


@numba.njit(cache=True, inline="always")
def insert_delta(r, g, x, y, times, edge_prize, node_prize):
    """(Δtime, Δprize) of putting segment x … y between r[g] and r[g + 1]."""
    a, b = r[g], r[g + 1]
    inner_time, inner_prize = _segment(x, y, times, edge_prize, node_prize)
    dt = times[a, x] + inner_time + times[y, b] - times[a, b]
    dw = inner_prize + edge_prize[a, x] + edge_prize[y, b] - edge_prize[a, b]
    return dt, dw


@numba.njit(cache=True, inline="always")
def _insert_ok(r, g, x, y, adjacency):
    return adjacency[r[g], x] and adjacency[y, r[g + 1]] and (x == y or adjacency[x, y])


@numba.njit(cache=True, inline="always")
def remove_delta(r, i, n, forward, times, edge_prize, node_prize):
    """(Δtime, Δprize) of dropping the ``n`` visits r[i … i + n − 1] (interior positions)."""
    p, q = r[i - 1], r[i + n]
    dt = times[p, q] - (forward[i + n] - forward[i - 1])
    dw = edge_prize[p, q] - edge_prize[p, r[i]]
    for s in range(i, i + n):
        dw -= node_prize[r[s]] + edge_prize[r[s], r[s + 1]]
    return dt, dw


@numba.njit(cache=True, inline="always")
def swap_in_place_delta(r, i, n, x, y, forward, times, edge_prize, node_prize):
    """(Δtime, Δprize) of replacing the visits r[i … i + n − 1] by segment x … y."""
    p, q = r[i - 1], r[i + n]
    dt, dw = remove_delta(r, i, n, forward, times, edge_prize, node_prize)
    inner_time, inner_prize = _segment(x, y, times, edge_prize, node_prize)
    dt += times[p, x] + inner_time + times[y, q] - times[p, q]
    dw += edge_prize[p, x] + inner_prize + edge_prize[y, q] - edge_prize[p, q]
    return dt, dw


@numba.njit(cache=True, inline="always")
def two_opt_delta(r, i, j, forward, backward, times, edge_prize):
    """(Δtime, Δprize) of reversing r[i + 1 … j] (asymmetric times: the stretch's reverse time)."""
    a, b, c, d = r[i], r[i + 1], r[j], r[j + 1]
    inner = (backward[j] - backward[i + 1]) - (forward[j] - forward[i + 1])
    dt = times[a, c] + times[b, d] - times[a, b] - times[c, d] + inner
    dw = edge_prize[a, c] + edge_prize[b, d] - edge_prize[a, b] - edge_prize[c, d]
    return dt, dw


@numba.njit(cache=True, inline="always")
def or_opt_delta(r, i, n, g, reverse, forward, backward, times, edge_prize):
    """(Δtime, Δprize) of moving r[i … i + n − 1] between r[g] and r[g + 1], reversed or not.

    The gap must not touch the stretch (g outside i − 1 … i + n − 1), so the removal
    and the insertion change disjoint edges and their deltas add.
    """
    first, last = r[i], r[i + n - 1]
    p, q, a, b = r[i - 1], r[i + n], r[g], r[g + 1]
    dt = times[p, q] - times[p, first] - times[last, q] - times[a, b]
    dw = edge_prize[p, q] - edge_prize[p, first] - edge_prize[last, q] - edge_prize[a, b]
    if reverse:
        dt += times[a, last] + times[first, b]
        dt += (backward[i + n - 1] - backward[i]) - (forward[i + n - 1] - forward[i])
        dw += edge_prize[a, last] + edge_prize[first, b]
    else:
        dt += times[a, first] + times[last, b]
        dw += edge_prize[a, first] + edge_prize[last, b]
    return dt, dw


@numba.njit(cache=True, inline="always")
def split_insert_delta(r, i, j, x, y, before, forward, backward, times, edge_prize, node_prize):
    """(Δtime, Δprize) of putting segment x … y in while reversing r[i + 1 … j].

    ``before`` true: r[i] → x … y → r[j] → … → r[i + 1] → r[j + 1]; false:
    r[i] → r[j] → … → r[i + 1] → x … y → r[j + 1]. The two ends of a long task edge
    then join two parts of the route that lie near them, where a single gap would make
    the vehicle drive the task edge and come back; so does a node whose task partner is
    on the route already (r[i] or r[i + 1] the partner, x = y the node).
    """
    a, b, c, d = r[i], r[i + 1], r[j], r[j + 1]
    inner = (backward[j] - backward[i + 1]) - (forward[j] - forward[i + 1])
    inner_time, inner_prize = _segment(x, y, times, edge_prize, node_prize)
    dt = inner_time + inner - times[a, b] - times[c, d]
    dw = inner_prize - edge_prize[a, b] - edge_prize[c, d]
    if before:
        dt += times[a, x] + times[y, c] + times[b, d]
        dw += edge_prize[a, x] + edge_prize[y, c] + edge_prize[b, d]
    else:
        dt += times[a, c] + times[b, x] + times[y, d]
        dw += edge_prize[a, c] + edge_prize[b, x] + edge_prize[y, d]
    return dt, dw


@numba.njit(cache=True)
def _split_insert(r, length, i, j, x, y, before):
    r[i + 1:j + 1] = r[i + 1:j + 1][::-1].copy()
    return _insert(r, length, i if before else j, x, y)


@numba.njit(cache=True)
def _insert(r, length, g, x, y):
    m = 1 if x == y else 2
    r[g + 1 + m:length + m] = r[g + 1:length].copy()
    r[g + 1] = x
    if m == 2:
        r[g + 2] = y
    return length + m


@numba.njit(cache=True)
def _remove(r, length, i, n):
    r[i:length - n] = r[i + n:length].copy()
    return length - n


@numba.njit(cache=True)
def apply_move(r, length, move):
    """Apply ``move`` = (kind, …) to ``r[:length]`` in place; returns the new length.

    INSERT (g, x, y); REMOVE (i, n); TWO_OPT (i, j); OR_OPT (i, n, g, reverse);
    SWAP (i, n, g, x, y): remove r[i … i + n − 1] and insert x … y in gap g, either in
    its place (g = i − 1) or in a gap that does not touch the removed stretch;
    SPLIT_INSERT (i, j, x, y, before): :func:`split_insert_delta`'s move (i + 2 ≤ j).
    """
    kind = move[0]
    if kind == INSERT:
        return _insert(r, length, move[1], move[2], move[3])
    if kind == SPLIT_INSERT:
        return _split_insert(r, length, move[1], move[2], move[3], move[4], move[5])
    if kind == REMOVE:
        return _remove(r, length, move[1], move[2])
    if kind == TWO_OPT:
        i, j = move[1], move[2]
        r[i + 1:j + 1] = r[i + 1:j + 1][::-1].copy()
        return length
    i, n, g = move[1], move[2], move[3]
    if kind == OR_OPT:
        stretch = r[i:i + n].copy()
        if move[4]:
            stretch = stretch[::-1].copy()
        length = _remove(r, length, i, n)
        if g > i:
            g -= n
        r[g + 1 + n:length + n] = r[g + 1:length].copy()
        r[g + 1:g + 1 + n] = stretch
        return length + n
    if g >= i + n:  # SWAP: the later edit first keeps the earlier positions valid
        length = _insert(r, length, g, move[4], move[5])
        return _remove(r, length, i, n)
    length = _remove(r, length, i, n)
    return _insert(r, length, g, move[4], move[5])


@numba.njit(cache=True)
def move_delta(r, length, move, times, edge_prize, node_prize):
    """(Δtime, Δprize) of ``move`` on ``r[:length]`` by the O(1) formulas of the move kinds."""
    forward = np.empty(length)
    backward = np.empty(length)
    _prefix_times(r, length, forward, backward, times)
    kind = move[0]
    if kind == INSERT:
        return insert_delta(r, move[1], move[2], move[3], times, edge_prize, node_prize)
    if kind == REMOVE:
        return remove_delta(r, move[1], move[2], forward, times, edge_prize, node_prize)
    if kind == TWO_OPT:
        return two_opt_delta(r, move[1], move[2], forward, backward, times, edge_prize)
    if kind == OR_OPT:
        return or_opt_delta(r, move[1], move[2], move[3], move[4], forward, backward, times, edge_prize)
    if kind == SPLIT_INSERT:
        return split_insert_delta(r, move[1], move[2], move[3], move[4], move[5], forward, backward, times,
                                  edge_prize, node_prize)
    if move[3] == move[1] - 1:
        return swap_in_place_delta(r, move[1], move[2], move[4], move[5], forward, times, edge_prize,
                                   node_prize)
    dt, dw = remove_delta(r, move[1], move[2], forward, times, edge_prize, node_prize)
    dt2, dw2 = insert_delta(r, move[3], move[4], move[5], times, edge_prize, node_prize)
    return dt + dt2, dw + dw2


@numba.njit(cache=True, inline="always")
def _gaps_near(node, position, length, tour, gaps):
    """The gaps (g: between r[g] and r[g + 1]) that touch the visit of ``node`` at ``position``."""
    count = 0
    if position >= 1:
        gaps[count] = position - 1
        count += 1
    elif tour:
        gaps[count] = length - 2
        count += 1
    if position <= length - 2:
        gaps[count] = position
        count += 1
    return count


@numba.njit(cache=True)
def descend(route, times, adjacency, edge_prize, node_prize, neighbours, seg_x, seg_y, by_end_ptr, by_end,
            budget, paper, phi1, phi2, max_moves, reorder_only=False):
    """At most ``max_moves`` improving moves from ``route``; returns (route, converged).

    ``reorder_only``: the rearrangements alone (2-opt, or-opt, drops that lose no prize),
    the sequence step of :func:`overfill`'s add–reorder–drop (call it with an infinite
    ``budget`` and ``paper`` false).

    Each step takes, in this order, the first kind that improves: the best of the
    rearrangements (2-opt, or-opt of up to ``MAX_OR_OPT`` visits either way round,
    dropping one or two visits), else the insertion of an unvisited node or oriented
    task x → y of best gain per second added (a node also by split insert beside its
    task partner, :func:`_try_split_inserts`), else the best swap of one or two visits
    for an unvisited segment (in place, or where that segment is cheapest to insert),
    else an insert-and-repair step (:func:`_insert_and_repair`), which reaches a
    far-away task that no exchange of one or two visits pays for.
    Every move is priced in O(1) from prefix times; only nodes on ``neighbours[c]``
    (c's nearest nodes and task partners) are tried next to c, with every gap tried
    for a segment none of whose neighbours is on the route.
    """
    k = times.shape[0]
    tour = route[0] == route[-1] and len(route) > 1
    min_length = 4 if tour else 2
    r = np.empty(k + 3, dtype=np.int64)
    length = len(route)
    r[:length] = route
    position = np.full(k, -1, dtype=np.int64)
    forward = np.empty(k + 3)
    backward = np.empty(k + 3)
    gaps = np.empty(2, dtype=np.int64)
    n_seg = len(seg_x)
    seg_gap = np.full(n_seg, -1, dtype=np.int64)
    seg_dt = np.empty(n_seg)
    seg_dw = np.empty(n_seg)
    split = np.zeros((n_seg, 3), dtype=np.int64)
    split_dt = np.full(n_seg, np.inf)
    split_dw = np.empty(n_seg)
    best_move = np.zeros(6, dtype=np.int64)
    trial = np.empty(k + 3, dtype=np.int64)
    best_trial = np.empty(k + 3, dtype=np.int64)
    width = neighbours.shape[1]
    for _ in range(max_moves):
        if length < min_length:
            return r[:length].copy(), True
        position[:] = -1
        for p in range(length - 1, -1, -1):
            position[r[p]] = p
        _prefix_times(r, length, forward, backward, times)
        time, prize = _time_and_prize(r, length, times, edge_prize, node_prize)
        cost = _cost(time, prize, paper, phi1, phi2, budget)
        best_cost, best_time, found = cost, time, False

        # rearrangements: 2-opt, a new edge r[i] → v or r[i + 1] → v for a neighbour v
        for i in range(length - 2):
            for side in range(2):
                for c in range(width):
                    v = neighbours[r[i + side], c]
                    if v < 0:
                        break
                    j = position[v] - side
                    if side == 1 and tour and v == r[0]:
                        j = length - 2
                    if j < i + 2 or j > length - 2:
                        continue
                    if not (adjacency[r[i], r[j]] and adjacency[r[i + 1], r[j + 1]]):
                        continue
                    dt, dw = two_opt_delta(r, i, j, forward, backward, times, edge_prize)
                    t = time + dt
                    if t > budget:
                        continue
                    value = _cost(t, prize + dw, paper, phi1, phi2, budget)
                    if _better(value, t, best_cost, best_time):
                        best_cost, best_time, found = value, t, True
                        best_move[0], best_move[1], best_move[2] = TWO_OPT, i, j
        # or-opt: a stretch of up to MAX_OR_OPT visits to a gap next to a neighbour of its ends
        for i in range(1, length - 1):
            for n in range(1, MAX_OR_OPT + 1):
                if i + n - 1 > length - 2:
                    break
                p, q = r[i - 1], r[i + n]
                if not adjacency[p, q]:
                    continue
                for end in range(2):  # the stretch's first (0) or last (1) visit meets v
                    anchor = r[i] if end == 0 else r[i + n - 1]
                    for c in range(width):
                        v = neighbours[anchor, c]
                        if v < 0:
                            break
                        if position[v] < 0:
                            continue
                        for reverse in range(2):
                            # v before the anchor (g at v), or after it (g just before v)
                            g = position[v] if (end == 0) != (reverse == 1) else position[v] - 1
                            if g == -1 and tour:
                                g = length - 2
                            if g < 0 or g > length - 2 or i - 1 <= g <= i + n - 1:
                                continue
                            first = r[i + n - 1] if reverse else r[i]
                            last = r[i] if reverse else r[i + n - 1]
                            if not (adjacency[r[g], first] and adjacency[last, r[g + 1]]):
                                continue
                            dt, dw = or_opt_delta(r, i, n, g, reverse, forward, backward, times,
                                                  edge_prize)
                            t = time + dt
                            if t > budget:
                                continue
                            value = _cost(t, prize + dw, paper, phi1, phi2, budget)
                            if _better(value, t, best_cost, best_time):
                                best_cost, best_time, found = value, t, True
                                best_move[0], best_move[1], best_move[2] = OR_OPT, i, n
                                best_move[3], best_move[4] = g, reverse
        # drop one or two visits (frees time; can restore a task edge they split)
        for i in range(1, length - 1):
            for n in range(1, 3):
                if i + n - 1 > length - 2 or length - n < min_length:
                    break
                if not adjacency[r[i - 1], r[i + n]]:
                    continue
                dt, dw = remove_delta(r, i, n, forward, times, edge_prize, node_prize)
                t = time + dt
                value = _cost(t, prize + dw, paper, phi1, phi2, budget)
                if t <= budget and _better(value, t, best_cost, best_time):
                    best_cost, best_time, found = value, t, True
                    best_move[0], best_move[1], best_move[2] = REMOVE, i, n
        if found:
            length = apply_move(r, length, best_move)
            continue
        if reorder_only:
            return r[:length].copy(), True

        # insertion of an unvisited segment, best gain per second added (EA4OP's add rule)
        best_rate = 0.0
        for s in range(n_seg):
            x, y = seg_x[s], seg_y[s]
            seg_gap[s], split_dt[s] = -1, np.inf
            if position[x] >= 0 or position[y] >= 0:
                continue
            tried = 0
            for end in range(2 if x != y else 1):
                anchor = x if end == 0 else y
                for c in range(width):
                    v = neighbours[anchor, c]
                    if v < 0:
                        break
                    if position[v] < 0:
                        continue
                    for h in range(_gaps_near(v, position[v], length, tour, gaps)):
                        tried += 1
                        best_rate = _try_insert(r, gaps[h], s, x, y, time, prize, cost, budget, paper,
                                                phi1, phi2, times, adjacency, edge_prize, node_prize,
                                                seg_gap, seg_dt, seg_dw, best_rate, best_move)
            if tried == 0:
                for g in range(length - 1):
                    best_rate = _try_insert(r, g, s, x, y, time, prize, cost, budget, paper, phi1, phi2,
                                            times, adjacency, edge_prize, node_prize, seg_gap, seg_dt,
                                            seg_dw, best_rate, best_move)
            if x == y:
                best_rate = _try_split_inserts(r, length, s, x, position, tour, time, prize, cost, budget,
                                               paper, phi1, phi2, times, adjacency, edge_prize, node_prize,
                                               neighbours, by_end_ptr, by_end, seg_y, forward, backward,
                                               split, split_dt, split_dw, best_rate, best_move)
        if best_rate > 0.0:
            length = apply_move(r, length, best_move)
            continue

        # swap one or two visits for an unvisited segment
        for i in range(1, length - 1):
            for n in range(1, 3):
                if i + n - 1 > length - 2:
                    break
                p, q = r[i - 1], r[i + n]
                dt_out, dw_out = remove_delta(r, i, n, forward, times, edge_prize, node_prize)
                # in place: p → x … y → q, x a neighbour of p or y of q
                for end in range(2):
                    anchor = p if end == 0 else q
                    for c in range(width):
                        v = neighbours[anchor, c]
                        if v < 0:
                            break
                        if position[v] >= 0:
                            continue
                        ptr = by_end_ptr[end]
                        for e in range(ptr[v], ptr[v + 1]):
                            s = by_end[end, e]
                            x, y = seg_x[s], seg_y[s]
                            if position[x] >= 0 or position[y] >= 0:
                                continue
                            if length - n + (1 if x == y else 2) < min_length:
                                continue
                            if not (adjacency[p, x] and adjacency[y, q] and (x == y or adjacency[x, y])):
                                continue
                            dt, dw = swap_in_place_delta(r, i, n, x, y, forward, times, edge_prize,
                                                         node_prize)
                            t = time + dt
                            if t > budget:
                                continue
                            value = _cost(t, prize + dw, paper, phi1, phi2, budget)
                            if _better(value, t, best_cost, best_time):
                                best_cost, best_time, found = value, t, True
                                best_move[0], best_move[1], best_move[2] = SWAP, i, n
                                best_move[3], best_move[4], best_move[5] = i - 1, x, y
                # elsewhere: where the segment is cheapest to insert
                if not adjacency[p, q]:
                    continue
                for s in range(n_seg):
                    g = seg_gap[s]
                    if g < 0 or i - 1 <= g <= i + n - 1:
                        continue
                    m = 1 if seg_x[s] == seg_y[s] else 2
                    if length - n + m < min_length:
                        continue
                    t = time + dt_out + seg_dt[s]
                    if t > budget:
                        continue
                    value = _cost(t, prize + dw_out + seg_dw[s], paper, phi1, phi2, budget)
                    if _better(value, t, best_cost, best_time):
                        best_cost, best_time, found = value, t, True
                        best_move[0], best_move[1], best_move[2] = SWAP, i, n
                        best_move[3], best_move[4], best_move[5] = g, seg_x[s], seg_y[s]
        if found:
            length = apply_move(r, length, best_move)
            continue

        # insert a segment over the budget, then drop the visits of least prize per second
        # saved until it fits (EA4OP's add and drop operators as one move)
        best_length = _insert_and_repair(r, length, time, cost, budget, paper, phi1, phi2, times,
                                         adjacency, edge_prize, node_prize, seg_x, seg_y, seg_gap,
                                         seg_dt, seg_dw, split, split_dt, split_dw, min_length, trial,
                                         best_trial, forward, backward)
        if best_length < 0:
            return r[:length].copy(), True
        length = best_length
        r[:length] = best_trial[:length]
    return r[:length].copy(), False


@numba.njit(cache=True)
def _insert_and_repair(r, length, time, cost, budget, paper, phi1, phi2, times, adjacency, edge_prize,
                       node_prize, seg_x, seg_y, seg_gap, seg_dt, seg_dw, split, split_dt, split_dw,
                       min_length, trial, best_trial, forward, backward):
    """The best route (into ``best_trial``) of REPAIR_TRIALS tries: insert one of the
    unvisited segments of best prize per second at its cheapest place (a gap, or a task
    split across two gaps by :func:`split_insert_delta`), then drop single visits of least
    prize lost per second saved until the route is within the budget.
    Returns its length, or −1 when no try beats ``(cost, time)``."""
    n_seg = len(seg_x)
    rate = np.full(n_seg, -np.inf)
    by_split = np.zeros(n_seg, dtype=np.bool_)
    for s in range(n_seg):
        by_split[s] = split_dt[s] < np.inf and (seg_gap[s] < 0 or split_dt[s] < seg_dt[s])
        dt, dw = (split_dt[s], split_dw[s]) if by_split[s] else (seg_dt[s], seg_dw[s])
        if (seg_gap[s] >= 0 or by_split[s]) and dw > 0.0 and time + dt > budget:
            rate[s] = dw / max(dt, TIME_TOLERANCE)
    order = np.argsort(-rate)
    best_cost, best_time, best_length = cost, time, -1
    for attempt in range(min(REPAIR_TRIALS, n_seg)):
        s = order[attempt]
        if rate[s] == -np.inf:
            break
        trial[:length] = r[:length]
        x, y = seg_x[s], seg_y[s]
        if by_split[s]:
            n = _split_insert(trial, length, split[s, 0], split[s, 1], x, y, split[s, 2])
        else:
            n = _insert(trial, length, seg_gap[s], x, y)
        n = _drop_to_budget(trial, n, x, y, budget, min_length, times, adjacency, edge_prize, node_prize,
                            forward, backward)
        t_now, w_now = _time_and_prize(trial, n, times, edge_prize, node_prize)
        if t_now > budget or n < min_length:
            continue
        value = _cost(t_now, w_now, paper, phi1, phi2, budget)
        if _better(value, t_now, best_cost, best_time):
            best_cost, best_time, best_length = value, t_now, n
            best_trial[:n] = trial[:n]
    return best_length


@numba.njit(cache=True)
def _drop_to_budget(trial, n, x, y, budget, min_length, times, adjacency, edge_prize, node_prize, forward,
                    backward):
    """Drop single visits of ``trial[:n]`` (never x or y) of least prize lost per second
    saved until it is within ``budget`` (EA4OP's drop rule); returns the new length,
    which may still be over the budget when no visit can go."""
    while True:
        _prefix_times(trial, n, forward, backward, times)
        if forward[n - 1] <= budget or n <= min_length:
            return n
        drop, drop_rate = -1, np.inf
        for i in range(1, n - 1):
            if trial[i] == x or trial[i] == y or not adjacency[trial[i - 1], trial[i + 1]]:
                continue
            dt, dw = remove_delta(trial, i, 1, forward, times, edge_prize, node_prize)
            if dt >= 0.0:
                continue
            lost = -dw / -dt
            if lost < drop_rate:
                drop, drop_rate = i, lost
        if drop < 0:
            return n
        n = _remove(trial, n, drop, 1)


@numba.njit(cache=True)
def overfill(route, uniforms, times, adjacency, edge_prize, node_prize, seg_x, seg_y, budget):
    """Add ``len(uniforms)`` unvisited segments to ``route`` ignoring the budget (EA4OP's
    add step): each at its cheapest gap, drawn by roulette ∝ prize per second added with
    the next uniform. Returns the longer route (over the budget, as a rule)."""
    k = times.shape[0]
    tour = route[0] == route[-1] and len(route) > 1
    r = np.empty(k + 3, dtype=np.int64)
    length = len(route)
    r[:length] = route
    on = np.zeros(k, dtype=np.bool_)
    n_seg = len(seg_x)
    rate = np.zeros(n_seg)
    where = np.full(n_seg, -1, dtype=np.int64)
    for u in uniforms:
        on[:] = False
        for p in range(length):
            on[r[p]] = True
        total = 0.0
        for s in range(n_seg):
            x, y = seg_x[s], seg_y[s]
            rate[s], where[s] = 0.0, -1
            if on[x] or on[y] or (tour and length < 3):
                continue
            best_dt = np.inf
            for g in range(length - 1):
                if not _insert_ok(r, g, x, y, adjacency):
                    continue
                dt, dw = insert_delta(r, g, x, y, times, edge_prize, node_prize)
                if dt < best_dt and dw > 0.0:
                    best_dt, where[s] = dt, g
                    rate[s] = dw / max(dt, TIME_TOLERANCE * (1.0 + budget))
            total += rate[s]
        if total <= 0.0:
            break
        pick, acc = -1, 0.0
        for s in range(n_seg):
            acc += rate[s]
            if rate[s] > 0.0 and acc >= u * total:
                pick = s
                break
        if pick < 0:
            break
        length = _insert(r, length, where[pick], seg_x[pick], seg_y[pick])
    return r[:length].copy()


@numba.njit(cache=True)
def drop_to_budget(route, times, adjacency, edge_prize, node_prize, budget):
    """``route`` after :func:`_drop_to_budget` (any visit may go)."""
    tour = route[0] == route[-1] and len(route) > 1
    trial = route.copy()
    forward = np.empty(len(route))
    backward = np.empty(len(route))
    n = _drop_to_budget(trial, len(route), -1, -1, budget, 4 if tour else 2, times, adjacency, edge_prize,
                        node_prize, forward, backward)
    return trial[:n].copy()


@numba.njit(cache=True, inline="always")
def _insertion_rate(time, dt, prize, dw, cost, budget, paper, phi1, phi2):
    """Cost gained per second added by an insertion that adds ``dt`` s and ``dw`` prize to
    a route of ``time`` s, ``prize`` and ``cost``; -inf when it breaks the budget or gains
    no more than the tolerance."""
    t = time + dt
    if t > budget:
        return -np.inf
    gain = cost - _cost(t, prize + dw, paper, phi1, phi2, budget)
    if not gain > COST_TOLERANCE * (1.0 + abs(cost)):
        return -np.inf
    return gain / max(dt, TIME_TOLERANCE * (1.0 + time))


@numba.njit(cache=True, inline="always")
def _try_split(r, length, s, x, y, v, w, before, position, tour, time, prize, cost, budget, paper, phi1,
               phi2, times, adjacency, edge_prize, node_prize, forward, backward, split, split_dt, split_dw,
               best_rate, best_move):
    """Price :func:`split_insert_delta`'s move of segment s = x … y with x next to route node
    v and y next to route node w; keep s's cheapest, return the best rate within the budget."""
    i = position[v] if before else position[v] - 1
    j = position[w] if before else position[w] - 1
    if not before and tour and w == r[0]:
        j = length - 2
    if i < 0 or j < i + 2 or j > length - 2:
        return best_rate
    if before:
        ok = adjacency[r[i], x] and adjacency[y, r[j]] and adjacency[r[i + 1], r[j + 1]]
    else:
        ok = adjacency[r[i], r[j]] and adjacency[r[i + 1], x] and adjacency[y, r[j + 1]]
    if not (ok and (x == y or adjacency[x, y])):
        return best_rate
    dt, dw = split_insert_delta(r, i, j, x, y, before, forward, backward, times, edge_prize, node_prize)
    if dt < split_dt[s]:
        split[s, 0], split[s, 1], split[s, 2] = i, j, before
        split_dt[s], split_dw[s] = dt, dw
    rate = _insertion_rate(time, dt, prize, dw, cost, budget, paper, phi1, phi2)
    if rate > best_rate:
        best_move[0], best_move[1], best_move[2] = SPLIT_INSERT, i, j
        best_move[3], best_move[4], best_move[5] = x, y, before
        return rate
    return best_rate


@numba.njit(cache=True)
def _try_split_inserts(r, length, s, x, position, tour, time, prize, cost, budget, paper, phi1, phi2,
                       times, adjacency, edge_prize, node_prize, neighbours, by_end_ptr, by_end, seg_y,
                       forward, backward, split, split_dt, split_dw, best_rate, best_move):
    """Price the unvisited node x (segment s) put in next to a task partner v on the route
    and next to a route neighbour w of x, in either order, with the stretch between them
    reversed (:func:`split_insert_delta`): the task edge v–x is collected without driving
    it back. Keeps s's cheapest such move (for the insert-and-repair step) and returns the
    best rate within the budget."""
    width = neighbours.shape[1]
    for before in range(2):
        for e in range(by_end_ptr[0, x], by_end_ptr[0, x + 1]):
            v = seg_y[by_end[0, e]]  # x's task partner
            if v == x or position[v] < 0:
                continue
            for c in range(width):
                w = neighbours[x, c]
                if w < 0:
                    break
                if position[w] < 0 or w == v:
                    continue
                for first in range(2):
                    a, b = (v, w) if first == 0 else (w, v)
                    best_rate = _try_split(r, length, s, x, x, a, b, before, position, tour, time, prize,
                                           cost, budget, paper, phi1, phi2, times, adjacency, edge_prize,
                                           node_prize, forward, backward, split, split_dt, split_dw,
                                           best_rate, best_move)
    return best_rate


@numba.njit(cache=True, inline="always")
def _try_insert(r, g, s, x, y, time, prize, cost, budget, paper, phi1, phi2, times, adjacency,
                edge_prize, node_prize, seg_gap, seg_dt, seg_dw, best_rate, best_move):
    """Price inserting segment s in gap g: keep its cheapest gap (for swaps), and the best rate."""
    if not _insert_ok(r, g, x, y, adjacency):
        return best_rate
    dt, dw = insert_delta(r, g, x, y, times, edge_prize, node_prize)
    if seg_gap[s] < 0 or dt < seg_dt[s]:
        seg_gap[s], seg_dt[s], seg_dw[s] = g, dt, dw
    rate = _insertion_rate(time, dt, prize, dw, cost, budget, paper, phi1, phi2)
    if rate > best_rate:
        best_move[0], best_move[1], best_move[2], best_move[3] = INSERT, g, x, y
        return rate
    return best_rate


@dataclasses.dataclass(frozen=True)
class Neighbourhood:
    """The arrays :func:`descend` reads, derived once per problem (memory O(k · NEIGHBOURS)).

    ``neighbours[c]`` lists c's ``NEIGHBOURS`` nearest nodes by travel time (either
    direction) over existing edges, then c's task partners, padded with −1: a task's
    far end is always a candidate, however far. The segments are every node but the
    start and end, and every task both ways round (x → y and y → x); ``by_end[0]``
    holds them grouped by first node, ``by_end[1]`` by last node (CSR, pointers in
    ``by_end_ptr``).
    """

    times: np.ndarray
    adjacency: np.ndarray
    edge_prize: np.ndarray
    node_prize: np.ndarray
    neighbours: np.ndarray
    seg_x: np.ndarray
    seg_y: np.ndarray
    by_end_ptr: np.ndarray
    by_end: np.ndarray
    budget: float
    paper: bool
    phi1: float
    phi2: float

    @classmethod
    def of(cls, problem: Any, size: int = NEIGHBOURS) -> Neighbourhood:
        cached = _NEIGHBOURHOODS.get(problem)
        if cached is not None:
            return cached
        k = problem.n_nodes
        times = np.ascontiguousarray(problem.time_matrix, dtype=np.float64)
        adjacency = np.ascontiguousarray(problem.adjacency)
        closeness = np.where(adjacency, np.minimum(times, times.T), np.inf)
        near = np.argsort(closeness, axis=1, kind="stable")[:, :min(size, k)]
        near = np.where(np.take_along_axis(closeness, near, axis=1) < np.inf, near, -1)
        tasks = np.argwhere(np.triu(problem.task_matrix))
        partners: list[list[int]] = [[] for _ in range(k)]
        for u, v in tasks:
            partners[u].append(int(v))
            partners[v].append(int(u))
        width = near.shape[1] + max(map(len, partners), default=0)
        neighbours = np.full((k, width), -1, dtype=np.int64)
        for c in range(k):
            row = [int(v) for v in near[c] if v >= 0]
            row += [v for v in partners[c] if v not in row]
            neighbours[c, :len(row)] = row
        fixed = {problem.start, problem.end}
        singles = np.array([c for c in range(k) if c not in fixed], dtype=np.int64)
        pairs = tasks[~np.isin(tasks, list(fixed)).any(axis=1)]
        seg_x = np.concatenate([singles, pairs[:, 0], pairs[:, 1]]).astype(np.int64)
        seg_y = np.concatenate([singles, pairs[:, 1], pairs[:, 0]]).astype(np.int64)
        by_end_ptr = np.zeros((2, k + 1), dtype=np.int64)
        by_end = np.zeros((2, len(seg_x)), dtype=np.int64)
        for side, ends in enumerate((seg_x, seg_y)):
            by_end[side] = np.argsort(ends, kind="stable")
            by_end_ptr[side, 1:] = np.cumsum(np.bincount(ends, minlength=k))
        weights = problem.weights or {"phi1": 0.0, "phi2": 0.0}
        made = cls(times, adjacency, np.ascontiguousarray(problem.edge_prize_matrix),
                   np.ascontiguousarray(problem.node_prizes), neighbours, seg_x, seg_y, by_end_ptr,
                   by_end, float(problem.budget), problem.objective == "paper", float(weights["phi1"]),
                   float(weights["phi2"]))
        _NEIGHBOURHOODS[problem] = made
        return made

    def score(self, route: list[int] | np.ndarray) -> tuple[float, float]:
        """(cost, time) of a feasible ``route``, what the descent compares."""
        array = np.asarray(route, dtype=np.int64)
        time, prize = _time_and_prize(array, len(array), self.times, self.edge_prize, self.node_prize)
        return _cost(time, prize, self.paper, self.phi1, self.phi2, self.budget), time

    def descend(self, route: np.ndarray, max_moves: int) -> tuple[np.ndarray, bool]:
        """:func:`descend` from ``route`` for at most ``max_moves`` moves: (route, converged).

        ``reorder_only`` is passed, not left to its default: an omitted argument is a type
        of its own to numba, and one compiled specialisation then serves this call and
        :meth:`add_reorder_drop`'s.
        """
        return descend(np.asarray(route, dtype=np.int64), self.times, self.adjacency, self.edge_prize,
                       self.node_prize, self.neighbours, self.seg_x, self.seg_y, self.by_end_ptr,
                       self.by_end, self.budget, self.paper, self.phi1, self.phi2, max_moves, False)

    def add_reorder_drop(self, route: list[int], uniforms: np.ndarray,
                         time_up: Callable[[], bool] | None = None) -> list[int]:
        """EA4OP's mutation as one shake: add ``len(uniforms)`` segments over the budget
        (:func:`overfill`), shorten the sequence by 2-opt and or-opt (at most 4 moves per
        visit, ``time_up`` asked every ``MOVE_BATCH`` moves: once it answers true the
        reordering stops there), drop the visits of least prize per second saved until it
        fits. Returns a feasible route."""
        filled = overfill(np.asarray(route, dtype=np.int64), uniforms, self.times, self.adjacency,
                          self.edge_prize, self.node_prize, self.seg_x, self.seg_y, self.budget)
        shorter, left = filled, 4 * len(filled)
        while left > 0:
            shorter, converged = descend(shorter, self.times, self.adjacency, self.edge_prize,
                                         self.node_prize, self.neighbours, self.seg_x, self.seg_y,
                                         self.by_end_ptr, self.by_end, np.inf, False, 0.0, 0.0,
                                         min(MOVE_BATCH, left), True)
            left -= MOVE_BATCH
            if converged or (time_up is not None and time_up()):
                break
        return [int(v) for v in drop_to_budget(shorter, self.times, self.adjacency, self.edge_prize,
                                               self.node_prize, self.budget)]


_NEIGHBOURHOODS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def improve(problem: Any, route: list[int] | np.ndarray,
            time_up: Callable[[], bool] | None = None) -> list[int]:
    """The route after descent, for ``problem`` (a :class:`~riimpii.RouteProblem`).

    ``time_up`` is asked between batches of :func:`move_batch` moves; when it answers
    true the descent stops there, with the route improved so far.
    """
    return _descent(problem, route, time_up)[0]


def _descent(problem: Any, route: list[int] | np.ndarray,
             time_up: Callable[[], bool] | None) -> tuple[list[int], bool]:
    """:func:`improve`'s route, and whether the descent reached its local optimum (false:
    the clock stopped it)."""
    neighbourhood = Neighbourhood.of(problem)
    current = np.asarray(route, dtype=np.int64)
    batch = move_batch(len(neighbourhood.times))
    while True:
        current, converged = neighbourhood.descend(current, batch)
        if converged or (time_up is not None and time_up()):
            return [int(v) for v in current], converged


POLISHED_CACHE = 10_000
"""Routes remembered with their polished form (the oldest forgotten first): at most a few
tens of MB for routes of hundreds of nodes."""


def _remembered(problem: Any, route: list[int], cache: dict[tuple[int, ...], tuple[int, ...]] | None,
                time_up: Callable[[], bool] | None) -> list[int]:
    """:func:`improve` of ``route``, looked up in ``cache`` (route → its local optimum) first
    (None: nothing remembered).

    The descent is deterministic, so a remembered optimum is the one it would reach
    again; a descent the clock cut short is not remembered. The shakes of the iterated
    local search often give a route seen before (the same stretch dropped, the same
    segments added), and each such repeat costs a look-up instead of a descent.
    """
    if cache is None:
        return improve(problem, route, time_up)
    key = tuple(route)
    known = cache.get(key)
    if known is not None:
        return list(known)
    improved, converged = _descent(problem, route, time_up)
    if converged:
        if len(cache) >= POLISHED_CACHE:
            cache.pop(next(iter(cache)))
        cache[key] = tuple(improved)
    return improved


def polish(search: RouteSpace, candidates: np.ndarray, evaluated: Evaluated, index: int,
           time_up: Callable[[], bool] | None = None, rng: np.random.Generator | None = None,
           kicks: int = 0) -> int:
    """Improve individual ``index`` in place; returns the evaluations spent (0 or 1).

    The route descends to a local optimum (remembered in ``search.polished``, so a route
    descends once); then ``kicks`` iterated-local-search steps each shake it and descend
    again, keeping the result when it is better (Vansteenwegen et al.'s ILS for the
    orienteering problem shakes a route the same way; :func:`_kicked`). The shaken
    routes' descents are remembered in the same table.
    """
    route = route_of(evaluated.routes[index])
    improved = _remembered(search.problem, route, search.polished, time_up)
    if kicks and rng is not None:
        improved = _kicked(search.problem, improved, rng, kicks, time_up, search.polished)
    if improved == route:
        return 0
    search.replace(candidates, evaluated, index, improved)
    return 1


def _kicked(problem: Any, route: list[int], rng: np.random.Generator, kicks: int,
            time_up: Callable[[], bool] | None,
            cache: dict[tuple[int, ...], tuple[int, ...]] | None = None) -> list[int]:
    """``route`` after ``kicks`` shake-and-descend steps, each kept only when it is better.
    ``cache``: descents remembered across calls (:func:`_remembered`; None: none).

    A shake is, with probability ``ADD_SHAKE_SHARE``, EA4OP's add–reorder–drop of 1 to
    ``ADD_SHAKE_SEGMENTS`` segments (:meth:`Neighbourhood.add_reorder_drop`), else the
    ILS's removal of 1 to ⌈L/3⌉ consecutive interior visits of the L-node route (where the
    nodes around the gap are joined by an edge and a tour keeps three other nodes).
    """
    nb = Neighbourhood.of(problem)
    best, best_score = route, nb.score(route)
    for _ in range(kicks):
        if time_up is not None and time_up():
            break
        if rng.random() < ADD_SHAKE_SHARE:
            shaken = nb.add_reorder_drop(best, rng.random(int(rng.integers(1, ADD_SHAKE_SEGMENTS + 1))),
                                         time_up)
            candidate = _remembered(problem, shaken, cache, time_up)
            score = nb.score(candidate)
            if _better(score[0], score[1], best_score[0], best_score[1]):
                best, best_score = candidate, score
            continue
        interior = len(best) - 2
        if interior < 1:
            break
        count = int(rng.integers(1, max(1, -(-len(best) // 3)) + 1))
        count = min(count, interior)
        first = int(rng.integers(1, interior - count + 2))
        shaken = best[:first] + best[first + count:]
        if not nb.adjacency[best[first - 1], best[first + count]]:
            continue
        if problem.is_tour and len(shaken) < 4:
            continue
        candidate = _remembered(problem, shaken, cache, time_up)
        score = nb.score(candidate)
        if _better(score[0], score[1], best_score[0], best_score[1]):
            best, best_score = candidate, score
    return best

"""One vehicle's visiting order: open paths from a start through a set of cargo cells.

:func:`held_karp` is Held & Karp's (1962) subset DP, vectorised by subset size; it orders
a tour exactly up to :data:`SINGLE_VEHICLE_EXACT` cargoes. Longer tours are improved with
``networkx.algorithms.approximation`` (greedy cycle, then threshold accepting) on the tour
closed through a dummy node (:func:`reorder`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import networkx as nx
import numpy as np
from networkx.algorithms import approximation as nx_approx

UNREACHABLE_COST = 10**9
"""The distance the tour code gives an unreachable pair (large, but sums stay int64)."""
SINGLE_VEHICLE_EXACT = 13
"""Tours up to this many cargoes are ordered exactly."""
_BRUTE_FORCE = 5
"""Tours up to this many cargoes are ordered by trying every permutation (faster than the DP
for so few)."""


def tour_length(start_row: np.ndarray, dcc: np.ndarray, tour: Sequence[int]) -> int:
    """Lattice length of visiting ``tour`` in order from the start (``start_row``: its
    distances to every cargo)."""
    if not tour:
        return 0
    return int(start_row[tour[0]] + sum(dcc[a, b] for a, b in zip(tour, tour[1:], strict=False)))


def held_karp(start_row: np.ndarray, dcc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shortest open path from a start through every subset of ``k`` cargoes.

    Vectorised by subset size: all subsets of one size and one last cargo at once.

    Returns:
        ``(cost, prev)``: ``cost[S, j]`` is the shortest path through subset ``S`` ending at
        ``j`` (``UNREACHABLE_COST`` where impossible) and ``prev[S, j]`` the cargo before ``j``.
    """
    k = len(start_row)
    full = 1 << k
    cost = np.full((full, k), UNREACHABLE_COST, dtype=np.int64)
    prev = np.full((full, k), -1, dtype=np.int64)
    singles = 1 << np.arange(k)
    cost[singles, np.arange(k)] = np.minimum(start_row, UNREACHABLE_COST)
    masks = np.arange(full)
    size = np.bitwise_count(masks)
    for p in range(2, k + 1):
        layer = masks[size == p]
        for j in range(k):
            sel = layer[(layer >> j) & 1 == 1]
            cand = cost[sel ^ (1 << j)] + dcc[:, j][None, :]
            i = np.argmin(cand, axis=1)
            best = cand[np.arange(len(sel)), i]
            ok = best < UNREACHABLE_COST
            cost[sel[ok], j] = best[ok]
            prev[sel[ok], j] = i[ok]
    return cost, prev


def subset_order(cost: np.ndarray, prev: np.ndarray, mask: int) -> list[int]:
    """The cheapest visiting order of subset ``mask`` from a :func:`held_karp` table."""
    if mask == 0:
        return []
    last = int(np.argmin(cost[mask]))
    order = []
    while mask:
        order.append(last)
        nxt = int(prev[mask, last])
        mask ^= 1 << last
        last = nxt
    return order[::-1]


def reorder(start_row: np.ndarray, dcc: np.ndarray, tour: Sequence[int], seed: int) -> list[int]:
    """The best visiting order found for one vehicle's cargo (exact when short).

    Never longer than ``tour``'s own order.
    """
    if len(tour) <= 1:
        return list(tour)
    if len(tour) <= _BRUTE_FORCE:
        first, legs = start_row.tolist(), dcc.tolist()
        orders: list[tuple[int, ...]] = list(itertools.permutations(tour))
        costs = [first[p[0]] + sum(legs[a][b] for a, b in zip(p, p[1:], strict=False))
                 for p in orders]
        return list(orders[costs.index(min(costs))])
    sub_start = start_row[list(tour)]
    sub = dcc[np.ix_(tour, tour)]
    if len(tour) <= SINGLE_VEHICLE_EXACT:
        order = subset_order(*held_karp(sub_start, sub), (1 << len(tour)) - 1)
        return [tour[i] for i in order]
    # An open path from the start is a cycle through a dummy node joined to every cargo at
    # the start's distance, which networkx's (symmetric) TSP heuristics can improve.
    graph = nx.Graph()
    dummy = len(tour)
    for a in range(len(tour)):
        graph.add_edge(dummy, a, weight=float(sub_start[a]))
        for b in range(a + 1, len(tour)):
            graph.add_edge(a, b, weight=float(min(sub[a, b], sub[b, a])))
    cycle = nx_approx.greedy_tsp(graph, source=dummy)
    cycle = nx_approx.threshold_accepting_tsp(graph, cycle, source=dummy, seed=seed)
    forward = [tour[i] for i in cycle[1:-1]]
    return min((forward, forward[::-1], list(tour)), key=lambda t: tour_length(start_row, dcc, t))

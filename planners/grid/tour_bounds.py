"""Lower bounds on cargo tours: a Held-Karp style Lagrangian bound on the total length.

Every assignment of ``k`` cargoes to ``m`` vehicles is a forest of open paths, one per
vehicle, from its start through its cargo. Merging all starts into one root turns it into
a spanning tree of ``root + cargo`` in which every cargo has degree at most 2 and the root
at most ``m``; an edge from the root to a cargo is worth at least the cargo's distance to
its nearest vehicle. So the minimum spanning tree is a lower bound on the total (the
1-tree idea of Held & Karp 1970), and so is, for any penalties ``pi >= 0``,

    L(pi) = MST(w_ij + pi_i + pi_j) - 2 * sum_c pi_c - m * pi_root,

since a feasible forest's degrees make the penalty terms non-positive. Subgradient ascent
(Held, Wolfe & Crowder 1974; Polyak steps towards the heuristic's total) raises ``L`` from
the plain spanning tree to within a few percent of the optimum on lattice instances.
"""

from __future__ import annotations

import math

import numpy as np

_STALL = 5
"""Subgradient rounds without progress before the step is halved."""


def _spanning_tree(weights: np.ndarray) -> tuple[float, np.ndarray]:
    """Weight and node degrees of the minimum spanning tree of a dense symmetric matrix
    (Prim's algorithm, one numpy pass per node)."""
    n = len(weights)
    inside = np.zeros(n, dtype=bool)
    inside[0] = True
    best = weights[0].astype(np.float64)
    parent = np.zeros(n, dtype=np.int64)
    degree = np.zeros(n, dtype=np.int64)
    total = 0.0
    for _ in range(n - 1):
        j = int(np.argmin(np.where(inside, np.inf, best)))
        total += float(best[j])
        degree[j] += 1
        degree[parent[j]] += 1
        inside[j] = True
        closer = weights[j] < best
        best = np.where(closer, weights[j], best)
        parent = np.where(closer, j, parent)
    return total, degree


def total_lower_bound(
    dvc: np.ndarray, dcc: np.ndarray, upper: float | None = None, rounds: int = 60
) -> int:
    """A lower bound on the least total length of any assignment and order (see module).

    Args:
        dvc: ``(m, k)`` vehicle to cargo distances.
        dcc: ``(k, k)`` cargo to cargo distances (need not be symmetric).
        upper: the total of a known assignment: the target of the Polyak steps, and a bound
            met means the search can stop.
        rounds: subgradient rounds (0: the plain spanning tree bound).
    """
    m, k = dvc.shape
    if k == 0:
        return 0
    weights = np.empty((k + 1, k + 1), dtype=np.float64)
    weights[0, 1:] = weights[1:, 0] = dvc.min(axis=0)
    weights[1:, 1:] = np.minimum(dcc, dcc.T)
    np.fill_diagonal(weights, np.inf)
    limit = np.full(k + 1, 2.0)
    limit[0] = m
    penalty = np.zeros(k + 1)
    tree, degree = _spanning_tree(weights)
    best = tree
    target = upper if upper is not None else 1.05 * tree + 1.0
    step, stall = 2.0, 0
    for _ in range(rounds):
        slack = degree - limit
        grad = np.where((penalty > 0) | (slack > 0), slack, 0.0)
        norm = float(grad @ grad)
        if norm == 0 or best >= target - 1e-6:
            break
        penalty = np.maximum(penalty + step * (target - best) / norm * grad, 0.0)
        tree, degree = _spanning_tree(weights + penalty[:, None] + penalty[None, :])
        value = tree - float(penalty @ limit)
        if value > best + 1e-9:
            best, stall = value, 0
        else:
            stall += 1
            if stall >= _STALL:
                step, stall = step / 2, 0
    # every total is an integer, so the bound rounds up (less a hair for float error)
    return max(0, math.ceil(best - 1e-6))


def makespan_lower_bound(dvc: np.ndarray, total_bound: int) -> int:
    """A lower bound on the least makespan: the farthest cargo's nearest-vehicle distance,
    and the total's bound shared over the vehicles."""
    m, k = dvc.shape
    if k == 0:
        return 0
    return max(int(dvc.min(axis=0).max()), -(-total_bound // m))

"""Cargo assignment and visiting order: a multi-vehicle open-path TSP on lattice distances.

Every cargo goes to one vehicle; each vehicle visits its cargoes in order from its start and
may stop anywhere (an open path). The objective is lexicographic: the longest tour first
(the episode ends when the last cargo is collected), then the total length.

* **Exact** for small sets: Held & Karp's (1962) subset DP gives, for every vehicle and
  subset, its shortest open path; a second DP over submasks splits the cargo among the
  vehicles. Used when ``k <= exact_cargo`` (and up to 13 for a single vehicle).
* **Heuristic** otherwise (:mod:`planners.grid.tour_search`, on arrays, so it scales to
  hundreds of vehicles and cargoes): farthest-first cheapest insertion, relocate and swap
  moves between tours, each tour reordered (exactly up to 13 cargoes, with networkx's TSP
  heuristics beyond), then ruin-and-recreate rounds.

The lower bounds (:mod:`planners.grid.tour_bounds`) hold for every assignment: a
Lagrangian spanning-tree bound on the total length, and for the makespan the farthest
cargo's nearest-vehicle distance or that total shared over the vehicles.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planners.errors import InstanceError
from planners.grid.tour_bounds import makespan_lower_bound, total_lower_bound
from planners.grid.tour_search import TourSearch
from planners.grid.tsp import (
    SINGLE_VEHICLE_EXACT,
    UNREACHABLE_COST,
    held_karp,
    subset_order,
    tour_length,
)


@dataclass(frozen=True)
class TourAssignment:
    """Which vehicle visits which cargo, in which order.

    Attributes:
        tours: per vehicle, cargo indices in visiting order.
        lengths: per vehicle, the lattice length of its tour (start to last cargo).
        makespan: the longest tour length.
        total: the sum of the tour lengths.
        makespan_lower_bound: a proved lower bound on the best possible makespan.
        total_lower_bound: a proved lower bound on the best possible total length.
        exact: True when the assignment is proved optimal for (makespan, total).
    """

    tours: tuple[tuple[int, ...], ...]
    lengths: tuple[int, ...]
    makespan: int
    total: int
    makespan_lower_bound: int
    total_lower_bound: int
    exact: bool


def _subset_costs(cost: np.ndarray) -> list[int]:
    best = cost.min(axis=1)
    best[0] = 0
    return [int(c) for c in best]


def _subset_dp(
    costs: list[list[int]], full: int, combine, allowed
) -> tuple[list[float], list[list[int]]]:
    """Best value per cargo subset over the vehicles so far, and the subset each one takes."""
    score = [float(c) if allowed(c) else float("inf") for c in costs[0]]
    choice: list[list[int]] = [list(range(full))]
    for v in range(1, len(costs)):
        best_v = costs[v]
        new_score, new_choice = [], []
        for mask in range(full):
            top, pick = score[mask], 0
            sub = mask
            while sub:
                if allowed(best_v[sub]):
                    cand = combine(score[mask ^ sub], best_v[sub])
                    if cand < top:
                        top, pick = cand, sub
                sub = (sub - 1) & mask
            new_score.append(top)
            new_choice.append(pick)
        score = new_score
        choice.append(new_choice)
    return score, choice


def _exact(dvc: np.ndarray, dcc: np.ndarray) -> list[list[int]]:
    m, k = dvc.shape
    full = 1 << k
    tables = [held_karp(dvc[v], dcc) for v in range(m)]
    costs = [_subset_costs(cost) for cost, _ in tables]
    # (makespan, total) does not decompose over vehicles lexicographically, so solve it in
    # two passes: the least makespan (min-max decomposes), then the least total under it.
    makespans, _ = _subset_dp(costs, full, max, lambda c: True)
    cap = makespans[full - 1]
    _, choice = _subset_dp(costs, full, lambda a, b: a + b, lambda c: c <= cap)
    tours: list[list[int]] = [[] for _ in range(m)]
    mask = full - 1
    for v in range(m - 1, 0, -1):
        sub = choice[v][mask]
        tours[v] = subset_order(*tables[v], sub)
        mask ^= sub
    tours[0] = subset_order(*tables[0], mask)
    return tours


def assign_tours(
    dvc: np.ndarray,
    dcc: np.ndarray,
    *,
    exact_cargo: int = 10,
    time_limit: float = 5.0,
    restarts: int = 16,
    rng: np.random.Generator | None = None,
) -> TourAssignment:
    """Assign and order cargo visits.

    Args:
        dvc: ``(m, k)`` lattice distances from each vehicle start to each cargo (``-1`` if
            unreachable).
        dcc: ``(k, k)`` distances between cargoes (``-1`` if unreachable).
        exact_cargo: solve exactly when there are at most this many cargoes (a single
            vehicle is solved exactly up to 13).
        time_limit: budget of the heuristic's local search, seconds.
        restarts: ruin-and-recreate rounds of the heuristic (a random cargo and its nearest
            neighbours removed and reinserted, then the local search again; the best
            assignment is kept).
        rng: the ruin draws, and the seeds of networkx's threshold accepting.

    Raises:
        InstanceError: if the shapes disagree or some cargo is unreachable from every vehicle.
    """
    dvc = np.where(np.asarray(dvc) < 0, UNREACHABLE_COST, np.asarray(dvc)).astype(np.int64)
    dcc = np.where(np.asarray(dcc) < 0, UNREACHABLE_COST, np.asarray(dcc)).astype(np.int64)
    m, k = dvc.shape
    if dcc.shape != (k, k) or m == 0:
        raise InstanceError(f"need (m, k) and (k, k) distances, got {dvc.shape} and {dcc.shape}")
    lost = np.flatnonzero(dvc.min(axis=0) >= UNREACHABLE_COST) if k else np.array([], int)
    if len(lost):
        raise InstanceError(f"cargo {int(lost[0])} cannot be reached by any vehicle")
    rng = rng if rng is not None else np.random.default_rng(0)
    exact = k <= exact_cargo or (m == 1 and k <= SINGLE_VEHICLE_EXACT)
    if exact:
        tours = _exact(dvc, dcc) if k else [[] for _ in range(m)]
    else:
        search = TourSearch(dvc, dcc, rng)
        tours = search.run(time.perf_counter() + time_limit, restarts)
    lengths = tuple(tour_length(dvc[v], dcc, t) for v, t in enumerate(tours))
    makespan, total = max(lengths), sum(lengths)
    total_lb = total if exact and m == 1 else total_lower_bound(dvc, dcc, upper=total)
    return TourAssignment(
        tours=tuple(tuple(t) for t in tours), lengths=lengths, makespan=makespan, total=total,
        makespan_lower_bound=makespan if exact else makespan_lower_bound(dvc, total_lb),
        total_lower_bound=total_lb, exact=exact,
    )

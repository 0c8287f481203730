"""Cargo assignment and visiting order: a multi-vehicle open-path TSP on lattice distances.

Every cargo goes to one vehicle; each vehicle visits its cargoes in order from its start and
may stop anywhere (an open path). The objective is lexicographic: the longest tour first
(the episode ends when the last cargo is collected), then the total length.

* **Exact** for small sets: Held & Karp's (1962) subset DP gives, for every vehicle and
  subset, its shortest open path; a second DP over submasks splits the cargo among the
  vehicles. Used when ``k <= exact_cargo`` (and up to 13 for a single vehicle).
* **Heuristic** otherwise: farthest-first cheapest insertion, then relocate and swap moves
  between tours (ranked leximax: longest tour first, then the next), each tour reordered
  exactly (Held-Karp) when it is short enough or with ``networkx.algorithms.approximation``
  (greedy cycle then threshold accepting, on the tour closed through a zero-cost dummy node)
  when it is long; then iterated local search (a few cargoes moved at random, descend
  again, keep the best). The reported lower bound is the
  larger of the farthest cargo's nearest-vehicle distance and the minimum spanning forest
  of the cargo rooted at the vehicles divided by the number of vehicles.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import networkx as nx
import numpy as np
from networkx.algorithms import approximation as nx_approx

from planners.errors import InstanceError

UNREACHABLE_COST = 10**9
SINGLE_VEHICLE_EXACT = 13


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


def _tour_length(start_row: np.ndarray, dcc: np.ndarray, tour: list[int]) -> int:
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
    size = np.array([bin(x).count("1") for x in range(full)])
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


def _order(cost: np.ndarray, prev: np.ndarray, mask: int) -> list[int]:
    """The cheapest visiting order of subset ``mask`` from a Held-Karp table."""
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
        tours[v] = _order(*tables[v], sub)
        mask ^= sub
    tours[0] = _order(*tables[0], mask)
    return tours


def _reorder(start_row: np.ndarray, dcc: np.ndarray, tour: list[int], seed: int) -> list[int]:
    """The best visiting order found for one vehicle's cargo (exact when short)."""
    if len(tour) <= 1:
        return list(tour)
    sub_start = start_row[tour]
    sub = dcc[np.ix_(tour, tour)]
    if len(tour) <= SINGLE_VEHICLE_EXACT:
        order = _order(*held_karp(sub_start, sub), (1 << len(tour)) - 1)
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
    return min((forward, forward[::-1], list(tour)), key=lambda t: _tour_length(start_row, dcc, t))


def _score(lengths: list[int]) -> tuple[int, int]:
    return max(lengths), sum(lengths)


def _rank(lengths: list[int]) -> tuple[int, ...]:
    """Local-search order: lengths longest first (leximax), then the total.

    Finer than (makespan, total): a move that shortens the second-longest tour counts, so
    the search does not stall on plateaus of the makespan.
    """
    return (*sorted(lengths, reverse=True), sum(lengths))


def _insertion(dvc: np.ndarray, dcc: np.ndarray) -> list[list[int]]:
    """Farthest-first cheapest insertion for the (makespan, total) objective."""
    m, k = dvc.shape
    tours: list[list[int]] = [[] for _ in range(m)]
    lengths = [0] * m
    for c in sorted(range(k), key=lambda c: -int(dvc[:, c].min())):
        best: tuple[tuple[int, int], int, int] | None = None
        for v in range(m):
            for pos in range(len(tours[v]) + 1):
                trial = lengths.copy()
                trial[v] = _tour_length(dvc[v], dcc, [*tours[v][:pos], c, *tours[v][pos:]])
                cand = (_score(trial), v, pos)
                if best is None or cand < best:
                    best = cand
        assert best is not None
        _, v, pos = best
        tours[v].insert(pos, c)
        lengths[v] = _tour_length(dvc[v], dcc, tours[v])
    return tours


def _improve(dvc: np.ndarray, dcc: np.ndarray, tours: list[list[int]], deadline: float) -> bool:
    """One improving relocate or swap move (first found); True if there was one.

    Relocations are scored with O(1) length deltas, so a pass costs O(k^2 m).
    """
    m = len(tours)
    dv, dc = dvc.tolist(), dcc.tolist()
    lengths = [_tour_length(dvc[v], dcc, tours[v]) for v in range(m)]
    current = _rank(lengths)

    def leg(v: int, x: int, y: int) -> int:
        return dv[v][y] if x < 0 else dc[x][y]

    for v in range(m):
        tv = tours[v]
        for i, c in enumerate(tv):
            prev = tv[i - 1] if i else -1
            nxt = tv[i + 1] if i + 1 < len(tv) else -1
            removed = lengths[v] - leg(v, prev, c)
            if nxt >= 0:
                removed += leg(v, prev, nxt) - dc[c][nxt]
            rest = tv[:i] + tv[i + 1 :]
            for w in range(m):
                base = rest if w == v else tours[w]
                base_len = removed if w == v else lengths[w]
                others = [lengths[u] for u in range(m) if u not in (v, w)]
                if w != v:
                    others.append(removed)
                for pos in range(len(base) + 1):
                    p = base[pos - 1] if pos else -1
                    q = base[pos] if pos < len(base) else -1
                    grown = base_len + leg(w, p, c) + (dc[c][q] - leg(w, p, q) if q >= 0 else 0)
                    if _rank([*others, grown]) < current:
                        if w != v:
                            tours[v] = rest
                        tours[w] = [*base[:pos], c, *base[pos:]]
                        return True
        if time.perf_counter() > deadline:
            return False
    for v in range(m):
        for w in range(v + 1, m):
            for i in range(len(tours[v])):
                for j in range(len(tours[w])):
                    a, b = tours[v].copy(), tours[w].copy()
                    a[i], b[j] = b[j], a[i]
                    trial = lengths.copy()
                    trial[v], trial[w] = _tour_length(dvc[v], dcc, a), _tour_length(dvc[w], dcc, b)
                    if _rank(trial) < current:
                        tours[v], tours[w] = a, b
                        return True
    return False


def _descend(dvc: np.ndarray, dcc: np.ndarray, tours: list[list[int]], deadline: float,
             rng: np.random.Generator) -> list[list[int]]:
    """Local search to a local optimum: moves between tours, then each tour reordered."""
    best: tuple[int, ...] | None = None
    while time.perf_counter() < deadline:
        while _improve(dvc, dcc, tours, deadline):
            pass
        seed = int(rng.integers(1 << 31))
        tours = [_reorder(dvc[v], dcc, t, seed) for v, t in enumerate(tours)]
        score = _rank([_tour_length(dvc[v], dcc, t) for v, t in enumerate(tours)])
        if best is not None and score >= best:
            break
        best = score
    return tours


def _perturb(tours: list[list[int]], rng: np.random.Generator) -> list[list[int]]:
    """A copy with a few random cargoes moved to random positions of random tours."""
    out = [list(t) for t in tours]
    cargo = [c for t in out for c in t]
    for c in rng.choice(cargo, size=min(len(cargo), max(2, len(cargo) // 5)), replace=False):
        for t in out:
            if c in t:
                t.remove(int(c))
        dest = out[int(rng.integers(len(out)))]
        dest.insert(int(rng.integers(len(dest) + 1)), int(c))
    return out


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
        restarts: perturb-and-descend rounds of the heuristic (iterated local search: a few
            random cargo moved to random tours, then the local search again; the best
            assignment is kept).
        rng: the perturbations, and the seeds of networkx's threshold accepting.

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
        deadline = time.perf_counter() + time_limit
        tours = _descend(dvc, dcc, _insertion(dvc, dcc), deadline, rng)
        best = _score([_tour_length(dvc[v], dcc, t) for v, t in enumerate(tours)])
        for _ in range(restarts):
            if time.perf_counter() > deadline:
                break
            trial = _descend(dvc, dcc, _perturb(tours, rng), deadline, rng)
            score = _score([_tour_length(dvc[v], dcc, t) for v, t in enumerate(trial)])
            if score < best:
                tours, best = trial, score
    lengths = tuple(_tour_length(dvc[v], dcc, t) for v, t in enumerate(tours))
    mk_lb, total_lb = _lower_bounds(dvc, dcc) if k else (0, 0)
    makespan, total = _score(list(lengths))
    return TourAssignment(
        tours=tuple(tuple(t) for t in tours), lengths=lengths, makespan=makespan, total=total,
        makespan_lower_bound=makespan if exact else mk_lb,
        total_lower_bound=total if exact and m == 1 else total_lb, exact=exact,
    )


def _lower_bounds(dvc: np.ndarray, dcc: np.ndarray) -> tuple[int, int]:
    m, k = dvc.shape
    nearest = dvc.min(axis=0)
    graph = nx.Graph()
    graph.add_nodes_from(range(k + 1))
    for c in range(k):
        graph.add_edge(k, c, weight=int(nearest[c]))
        for d in range(c + 1, k):
            graph.add_edge(c, d, weight=int(min(dcc[c, d], dcc[d, c])))
    forest = int(nx.minimum_spanning_tree(graph).size(weight="weight"))
    return max(int(nearest.max()), -(-forest // m)), forest

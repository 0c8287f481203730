"""Heuristic cargo assignment for many vehicles and cargoes, on arrays.

The objective is the one of :mod:`planners.grid.assign`: the makespan (longest tour), then
the total length. The search:

* **Construction**: farthest-first cheapest insertion (the cargo farthest from every vehicle
  first; each goes where it raises the makespan least, then where it adds the least length).
  The cost of inserting one cargo at every position of every tour is one numpy expression
  over the padded ``(vehicles, positions)`` tour array.
* **Local search**: relocate one cargo to another tour, or swap two cargoes of two tours,
  all ``k x m`` relocations and ``k x k`` swaps scored at once with O(1) length deltas; the
  best move that lowers ``(makespan, tours at the makespan, total)`` is applied (counting
  the tours at the makespan lets the search cross plateaus where several tours share it;
  once the makespan is at its floor, the farthest cargo's distance, only the total counts).
  Only the insertion costs into the two tours a move touched are recomputed. At a local
  optimum every changed tour is reordered (:func:`planners.grid.tsp.reorder`, remembered
  per cargo set) and the search goes on while that helps.
* **Ruin and recreate** (Schrimpf et al. 2000): remove a cargo (of the longest tour half of
  the time) and its nearest neighbours, up to a third of all, reinsert them greedily in a
  random order, descend again, and go on from the result unless it is worse; until the
  restarts or the time run out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planners.grid.tsp import UNREACHABLE_COST, reorder, tour_length

Tours = list[list[int]]
_BIG = np.int64(1) << 50


@dataclass(frozen=True)
class _Layout:
    """The tours as arrays: ``pad[v]`` is ``[start node, cargo..., -1...]`` (node ``k + v`` is
    vehicle ``v``'s start, node ``c < k`` cargo ``c``), their ``lengths``, and per cargo its
    tour (``owner``) and the nodes before and after it there (``nxt`` ``-1``: none)."""

    pad: np.ndarray
    lengths: np.ndarray
    owner: np.ndarray
    prev: np.ndarray
    nxt: np.ndarray


class TourSearch:
    """Assignment search over ``dvc (m, k)`` and ``dcc (k, k)`` integer distances.

    Args:
        dvc: vehicle start to cargo distances (unreachable: :data:`UNREACHABLE_COST`).
        dcc: cargo to cargo distances.
        rng: the ruin-and-recreate draws and the seeds of the long-tour reordering.
    """

    def __init__(self, dvc: np.ndarray, dcc: np.ndarray, rng: np.random.Generator):
        self.m, self.k = dvc.shape
        self.dvc, self.dcc, self.rng = dvc, dcc, rng
        self.to_cargo = np.concatenate([dcc, dvc])  # node -> cargo, nodes as in _Layout
        self.near = np.argsort(dcc + dcc.T, axis=1, kind="stable")
        self.floor = int(dvc.min(axis=0).max())  # no makespan is below the farthest cargo
        self.orders: dict[tuple[int, frozenset[int]], list[int]] = {}
        self.seed = int(rng.integers(1 << 31))

    def lengths(self, tours: Tours) -> list[int]:
        """Tour lengths, vehicle by vehicle."""
        dist = self.to_cargo
        return [int(dist[[self.k + v, *t[:-1]], t].sum()) if t else 0
                for v, t in enumerate(tours)]

    def score(self, tours: Tours) -> tuple[int, int]:
        """``(makespan, total)`` of an assignment."""
        lengths = self.lengths(tours)
        return max(lengths), sum(lengths)

    def _pad(self, tours: Tours, rows: list[int]) -> np.ndarray:
        """The padded array of the tours ``rows`` (see :class:`_Layout`)."""
        pad = np.full((len(rows), max(len(tours[v]) for v in rows) + 2), -1, dtype=np.int64)
        pad[:, 0] = self.k + np.asarray(rows)
        for i, v in enumerate(rows):
            pad[i, 1 : len(tours[v]) + 1] = tours[v]
        return pad

    def _arrays(self, tours: Tours) -> _Layout:
        k = self.k
        pad = self._pad(tours, list(range(self.m)))
        owner = np.full(k, -1, dtype=np.int64)
        prev = np.full(k, -1, dtype=np.int64)
        nxt = np.full(k, -1, dtype=np.int64)
        for v, t in enumerate(tours):
            if t:
                owner[t] = v
                prev[t] = pad[v, : len(t)]
                nxt[t] = pad[v, 2 : len(t) + 2]
        return _Layout(pad, np.asarray(self.lengths(tours), dtype=np.int64), owner, prev, nxt)

    def insertion(self, pad: np.ndarray, cargo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cheapest insertion of each of ``cargo`` into each tour of ``pad``: ``(cost,
        column)``, both ``(len(cargo), len(pad))``; the cargo goes after ``column``."""
        before, after = pad[:, :-1], pad[:, 1:]
        valid, tail = before >= 0, after >= 0
        b, a = np.where(valid, before, 0), np.where(tail, after, 0)
        cost = self.to_cargo[b[:, :, None], cargo]  # (tours, positions, cargo)
        detour = self.dcc[cargo, a[:, :, None]] - self.to_cargo[b, a][:, :, None]
        cost = np.where(tail[:, :, None], cost + detour, cost)
        cost = np.where(valid[:, :, None], cost, _BIG)
        where = cost.argmin(axis=1)
        return np.take_along_axis(cost, where[:, None, :], axis=1)[:, 0].T, where.T

    def insert(self, tours: Tours, cargo: list[int]) -> Tours:
        """``tours`` with ``cargo`` inserted one by one, each where it raises the makespan
        least, then where it adds the least length."""
        tours = [list(t) for t in tours]
        lay = self._arrays(tours)
        pad, lengths = lay.pad, lay.lengths.copy()
        for c in cargo:
            cost, where = self.insertion(pad, np.array([c]))
            grown = lengths + cost[0]
            v = int(np.lexsort((cost[0], np.maximum(grown, lengths.max())))[0])
            tour = tours[v]
            tour.insert(int(where[0, v]), c)
            if len(tour) + 2 > pad.shape[1]:
                pad = np.pad(pad, ((0, 0), (0, 1)), constant_values=-1)
            pad[v, 1 : len(tour) + 1] = tour
            lengths[v] = grown[v]
        return tours

    def construct(self) -> Tours:
        """Farthest-first cheapest insertion from empty tours."""
        order = np.argsort(-self.dvc.min(axis=0), kind="stable")
        return self.insert([[] for _ in range(self.m)], order.tolist())

    def _best_move(self, tours: Tours, insertion: tuple[np.ndarray, np.ndarray]
                   ) -> tuple[str, int, int, int] | None:
        """The best improving relocate ``("move", cargo, tour, column)`` or swap
        ``("swap", cargo, cargo, 0)``, or None at a local optimum; ``insertion`` is
        :meth:`insertion` of every cargo into every tour."""
        lay = self._arrays(tours)
        dist, dcc, k = self.to_cargo, self.dcc, self.k
        cargo = np.arange(k)
        length, top = lay.lengths, lay.lengths.max()
        # at the makespan's floor only the total can still improve, so the count is moot
        count = int((length == top).sum()) if top > self.floor else 0
        has_next = lay.nxt >= 0
        nxt = np.where(has_next, lay.nxt, 0)
        # what each cargo costs where it is, and in the slot of every other cargo
        here = dist[lay.prev, cargo] + np.where(has_next, dcc[cargo, nxt] - dist[lay.prev, nxt], 0)
        slot = dist[lay.prev] + np.where(has_next[:, None], dcc[:, nxt].T, 0)
        own = slot[cargo, cargo]
        ins, col = insertion[0].copy(), insertion[1]
        ins[cargo, lay.owner] = _BIG
        a = length[lay.owner]
        moved = (a - here)[:, None], length[None, :] + ins, a[:, None], length[None, :]
        swap_a = a[:, None] + slot - own[:, None]  # cargo i's tour with j in i's slot
        swapped = swap_a, swap_a.T, a[:, None], a[None, :]
        best: tuple[int, str, int, int, int] | None = None
        for kind, (x2, y2, x, y) in (("move", moved), ("swap", swapped)):
            rank = count - (x == top) - (y == top) + (x2 == top) + (y2 == top) if count else 0
            delta = (x2 - x) + (y2 - y)
            bad = (np.maximum(x2, y2) > top) | (rank > count) | ((rank == count) & (delta >= 0))
            if kind == "swap":
                bad |= lay.owner[:, None] == lay.owner[None, :]
            else:
                bad |= ins >= _BIG
            key = np.where(bad, _BIG, rank * (4 * UNREACHABLE_COST) + delta)
            i, j = np.unravel_index(int(key.argmin()), key.shape)
            if key[i, j] < _BIG and (best is None or key[i, j] < best[0]):
                column = int(col[i, j]) if kind == "move" else 0
                best = (int(key[i, j]), kind, int(i), int(j), column)
        return None if best is None else best[1:]

    def descend(self, tours: Tours, deadline: float) -> Tours:
        """Moves between tours, then each changed tour reordered, to a local optimum (or the
        deadline)."""
        tours = [list(t) for t in tours]
        cargo = np.arange(self.k)
        # insertion costs change only in the tours a move touches, so only those are redone
        ins, col = self.insertion(self._pad(tours, list(range(self.m))), cargo)

        def refresh(rows: set[int]) -> None:
            ins[:, sorted(rows)], col[:, sorted(rows)] = self.insertion(
                self._pad(tours, sorted(rows)), cargo)

        changed = set(range(self.m))
        while True:
            while time.perf_counter() < deadline and (move := self._best_move(tours, (ins, col))):
                kind, i, j, column = move
                v = next(u for u, t in enumerate(tours) if i in t)
                if kind == "move":
                    tours[v].remove(i)
                    tours[j].insert(column, i)
                    touched = {v, j}
                else:
                    w = next(u for u, t in enumerate(tours) if j in t)
                    a, b = tours[v].index(i), tours[w].index(j)
                    tours[v][a], tours[w][b] = j, i
                    touched = {v, w}
                refresh(touched)
                changed |= touched
            shorter: set[int] = set()
            for v in changed:
                order = self._reorder(v, tours[v])
                if tour_length(self.dvc[v], self.dcc, order) < tour_length(
                        self.dvc[v], self.dcc, tours[v]):
                    tours[v], shorter = order, shorter | {v}
            if not shorter or time.perf_counter() >= deadline:
                return tours
            refresh(shorter)
            changed = set()

    def _reorder(self, v: int, tour: list[int]) -> list[int]:
        """Vehicle ``v``'s best order of ``tour``, remembered by its cargo set (ruin and
        recreate meets the same tours again and again); exact orders depend on the set
        alone, long tours' on the search's one seed too."""
        key = (v, frozenset(tour))
        if key not in self.orders:
            self.orders[key] = reorder(self.dvc[v], self.dcc, tour, self.seed)
        return list(self.orders[key])  # a copy: the caller edits its tours in place

    def ruin_and_recreate(self, tours: Tours) -> Tours:
        """``tours`` with a random cargo and its nearest neighbours removed and reinserted."""
        size = int(self.rng.integers(2, max(3, self.k // 3) + 1))
        lengths = self.lengths(tours)
        longest = tours[int(np.argmax(lengths))]
        if self.rng.random() < 0.5 and longest:
            centre = int(longest[int(self.rng.integers(len(longest)))])
        else:
            centre = int(self.rng.integers(self.k))
        removed = set(self.near[centre, :size].tolist())
        kept = [[c for c in t if c not in removed] for t in tours]
        return self.insert(kept, self.rng.permutation(sorted(removed)).tolist())

    def run(self, deadline: float, restarts: int) -> Tours:
        """Construction, descent, then ruin-and-recreate rounds; the best assignment found."""
        tours = self.descend(self.construct(), deadline)
        best = self.score(tours)
        for _ in range(restarts):
            if time.perf_counter() >= deadline:
                break
            trial = self.descend(self.ruin_and_recreate(tours), deadline)
            score = self.score(trial)
            if score <= best:  # equal scores move on, across plateaus
                tours, best = trial, score
        return tours

"""Safe-interval path planning against a reservation table (Phillips & Likhachev 2011).

The low level of prioritized planning. Each cell's timeline splits into *safe intervals*
between the times other (already planned) agents occupy it; a search state is ``(cell,
goals reached, safe interval)`` and its ``g`` is the earliest arrival in that interval, so a
wait of any length is one successor instead of one state per time step. That keeps long
waits (an agent whose goal is crossed late by another) cheap, where space-time A* would
expand every time layer. Moves that would swap with a reserved move are skipped.

An agent may finish only in the unbounded last safe interval of its final goal (it stays
there); a cell on which an earlier agent parks has no such interval.
"""

from __future__ import annotations

import bisect
import heapq
import time
from collections.abc import Sequence

from planners.grid.spacetime import SearchTimeout, Task

_CHECK_EVERY = 128
"""Expansions between deadline checks: an expansion can scan many safe intervals in a
crowded reservation table, so the check is frequent (it costs a clock read)."""
INF = 1 << 60


class Reservations:
    """Cells and moves taken by already planned agents, over ``n`` cell ids."""

    def __init__(self, n: int):
        self.n = n
        self.times: dict[int, list[int]] = {}
        self.parked: dict[int, int] = {}
        self.moves: set[int] = set()
        self._intervals: dict[int, list[tuple[int, int]]] = {}

    def add_path(self, path: Sequence[int]) -> None:
        """Reserve a path; its agent parks on the last cell from its last time step on."""
        n = self.n
        end = len(path) - 1
        for t, v in enumerate(path[:-1]):
            bisect.insort(self.times.setdefault(v, []), t)
            self._intervals.pop(v, None)
            if t and path[t - 1] != v:
                self.moves.add((t * n + path[t - 1]) * n + v)
        if end:
            prev, last = path[end - 1], path[end]
            if prev != last:
                self.moves.add((end * n + prev) * n + last)
        v = path[-1]
        self.parked[v] = min(end, self.parked.get(v, INF))
        self._intervals.pop(v, None)

    def intervals(self, v: int) -> list[tuple[int, int]]:
        """Safe intervals ``[lo, hi]`` of cell ``v`` in time order (``hi == INF``: unbounded)."""
        cached = self._intervals.get(v)
        if cached is not None:
            return cached
        out: list[tuple[int, int]] = []
        lo = 0
        park = self.parked.get(v, INF)
        for t in self.times.get(v, ()):
            if t >= park:
                break
            if t > lo:
                out.append((lo, t - 1))
            lo = max(lo, t + 1)
        if park > lo:
            out.append((lo, park - 1 if park < INF else INF))
        self._intervals[v] = out
        return out

    def swap_blocked(self, v: int, u: int, arrive: int) -> bool:
        """True if a reserved agent moves ``u -> v`` arriving at ``arrive`` (a swap)."""
        n = self.n
        return ((arrive * n + u) * n + v) in self.moves


def sipp(
    nbrs: Sequence[Sequence[int]],
    task: Task,
    res: Reservations,
    deadline: float = float("inf"),
    stats: dict[str, float] | None = None,
) -> list[int] | None:
    """The earliest-finishing path of ``task`` that avoids ``res``, as cell ids per step.

    Returns ``None`` if no such path exists. Raises :class:`SearchTimeout` at the deadline.
    """
    goals = task.goals
    kk = len(goals)
    final = goals[-1]
    k0 = task.first_k
    start = task.start
    first = res.intervals(start)
    if not first or first[0][0] > 0:
        return None
    heap = [(task.h(start, k0), 0, start, k0, 0)]  # (f, -arrival, ...): deeper first
    parent: dict[tuple[int, int, int], tuple[tuple[int, int, int] | None, int]] = {
        (start, k0, 0): (None, 0)
    }
    best: dict[tuple[int, int, int], int] = {(start, k0, 0): 0}
    closed: set[tuple[int, int, int]] = set()
    expanded = 0
    try:
        while heap:
            _, neg_t, v, k, idx = heapq.heappop(heap)
            t = -neg_t
            state = (v, k, idx)
            if state in closed:
                continue
            hi = res.intervals(v)[idx][1]
            if k == kk and v == final and hi == INF:
                return _unfold(parent, state)
            closed.add(state)
            expanded += 1
            if expanded % _CHECK_EVERY == 0 and time.perf_counter() > deadline:
                raise SearchTimeout
            for u in nbrs[v]:
                nk = k + 1 if k < kk and u == goals[k] else k
                hu = task.h(u, nk)
                if hu < 0:
                    continue
                for j, (lo_u, hi_u) in enumerate(res.intervals(u)):
                    if lo_u > hi + 1:
                        break
                    arrive = max(t + 1, lo_u)
                    if hi_u < arrive:
                        continue
                    last = min(hi + 1, hi_u)
                    while arrive <= last and res.swap_blocked(v, u, arrive):
                        arrive += 1
                    if arrive > last:
                        continue
                    nstate = (u, nk, j)
                    if nstate in closed or best.get(nstate, INF) <= arrive:
                        continue
                    best[nstate] = arrive
                    parent[nstate] = (state, arrive)
                    heapq.heappush(heap, (arrive + hu, -arrive, u, nk, j))
        return None
    finally:
        if stats is not None:
            stats["low_level_expanded"] = stats.get("low_level_expanded", 0) + expanded


def _unfold(
    parent: dict[tuple[int, int, int], tuple[tuple[int, int, int] | None, int]],
    state: tuple[int, int, int],
) -> list[int]:
    chain: list[tuple[int, int]] = []
    walk: tuple[int, int, int] | None = state
    while walk is not None:
        prev, arrive = parent[walk]
        chain.append((walk[0], arrive))
        walk = prev
    chain.reverse()
    path: list[int] = []
    for (v, arrive), nxt in zip(chain, [*chain[1:], None], strict=True):
        leave = nxt[1] - 1 if nxt is not None else arrive
        path.extend([v] * (leave - arrive + 1))
    return path

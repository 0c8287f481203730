"""Rectangle and corridor symmetry reasoning for CBS on 4-connected grids (Li et al. 2021).

Li, Harabor, Stuckey, Ma, Gange and Koenig, "Pairwise symmetry reasoning for multi-agent
path finding search", AIJ 2021. A vertex conflict can be one of very many equivalent ones:
forbidding one cell at one time only shifts it by a step, and CBS expands a plateau of
equal-cost nodes. Both reasonings split the pair once, with constraint sets that every
conflict-free pair of paths satisfies on at least one side, so optimality is kept.

* **Rectangle** (Li et al. 2019, "Symmetry-breaking constraints for grid-based multi-agent
  path finding", generalised as RM is in the AIJ paper): two agents on Manhattan-optimal
  stretches of their paths that meet at a cell at the same time cross a rectangle, one
  from its left side to its right, the other from its top to its bottom, both on time, so
  any such pair of paths collides inside it. Each child gets a *barrier*: vertex
  constraints along its agent's exit side at the times it would reach them on time. A
  stretch may start later than time 0 only where the agent provably cannot be early (its
  BFS distances around the stretch, :func:`_cannot_overtake`), which keeps the split
  sound; RM's MDD-singleton starts are not needed for that.
* **Corridor**: agents crossing a chain of degree-2 cells (ends ``a`` and ``b``, ``k``
  steps apart) in opposite directions cannot both be through before the other leaves.
  With ``t1(b)`` the earliest arrival of the agent heading for ``b`` and ``t1'(b)`` its
  earliest arrival avoiding the corridor (both plain BFS distances, lower bounds), one
  child forbids ``b`` to it during ``[0, min(t1'(b) - 1, t2(a) + k)]``, the other forbids
  ``a`` to the second agent during ``[0, min(t2'(a) - 1, t1(b) + k)]``: a *range* constraint.

Both are applied only when the current pair of paths violates both children, so every
split makes progress.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

from planners.grid.conflicts import VERTEX, IdConflict

Side = tuple[int, tuple[tuple[int, int], ...]]
"""``(agent, ((cell, t), ...))``: the agent one child replans and its new vertex constraints."""


def _at(path: Sequence[int], t: int) -> int:
    return path[t] if t < len(path) else path[-1]


def _manhattan(xy: np.ndarray, u: int, v: int) -> int:
    return int(abs(xy[u, 0] - xy[v, 0]) + abs(xy[u, 1] - xy[v, 1]))


def _on_time_run(path: Sequence[int], t: int, xy: np.ndarray, index: np.ndarray,
                 earliest: np.ndarray) -> tuple[int, int] | None:
    """Times ``(s, e)`` of a Manhattan-optimal stretch ``path[s..e]`` with ``s < t <= e``
    that no path of the agent can get ahead of (:func:`_cannot_overtake`), earliest ``s``
    first; ``None`` if there is none."""
    if t >= len(path):
        return None  # parked on its goal: waiting, not on a Manhattan-optimal stretch
    v = path[t]
    first = t
    while first > 0 and _manhattan(xy, path[first - 1], v) == t - first + 1:
        first -= 1
    for s in range(first, t):
        e = t
        while e + 1 < len(path) and _manhattan(xy, path[e + 1], path[s]) == e + 1 - s:
            e += 1
        if _cannot_overtake(path[s], s, path[e], xy, index, earliest):
            return s, e
    return None


def _cannot_overtake(start: int, t0: int, end: int, xy: np.ndarray, index: np.ndarray,
                     earliest: np.ndarray) -> bool:
    """True if the agent is never early in the box spanned by ``start`` and ``end``.

    "On time" at cell ``c`` is ``t0 + |c - start|``. With ``earliest`` (BFS distances from
    the agent's start, a lower bound on its arrival anywhere) no earlier than on time inside
    the box, and no earlier than one step before on time on the cells around it (next to a
    free box cell other than ``start``), a path on
    time at a box cell got there on time along a Manhattan-optimal path from ``start`` at
    ``t0``: stepping back from it, a wait or a step away from ``start`` would make it early
    by one step (inside) or two (outside). Starts at ``t0 = 0`` always pass.
    """
    sx, sy = (int(c) for c in xy[start])
    ex, ey = (int(c) for c in xy[end])
    c0, c1, r0, r1 = min(sx, ex), max(sx, ex), min(sy, ey), max(sy, ey)
    rows, cols = index.shape
    cells = [(c, r, 0) for r in range(r0, r1 + 1) for c in range(c0, c1 + 1)]
    for r in range(r0, r1 + 1):  # beside the box, next to a free cell of it but the start
        cells += [(c, r, 1) for c, inner in ((c0 - 1, c0), (c1 + 1, c1))
                  if 0 <= c < cols and (inner, r) != (sx, sy) and index[r, inner] >= 0]
    for c in range(c0, c1 + 1):
        cells += [(c, r, 1) for r, inner in ((r0 - 1, r0), (r1 + 1, r1))
                  if 0 <= r < rows and (c, inner) != (sx, sy) and index[inner, c] >= 0]
    arr = np.array(cells, dtype=np.int64)
    ids = index[arr[:, 1], arr[:, 0]]
    free = ids >= 0
    due = t0 + np.abs(arr[:, 0] - sx) + np.abs(arr[:, 1] - sy) - arr[:, 2]
    return bool(np.all(earliest[ids[free]] >= due[free]))


def rectangle_split(conflict: IdConflict, paths: Sequence[Sequence[int]], xy: np.ndarray,
                    index: np.ndarray, earliest: np.ndarray) -> tuple[Side, Side] | None:
    """Barrier constraints for a rectangle conflict, or ``None`` if this is not one.

    Args:
        conflict: a vertex conflict ``(t, VERTEX, i, j, v, v)``.
        paths: every agent's path (cell ids per time step).
        xy: ``(N, 2)`` ``(col, row)`` of each cell id.
        index: ``(rows, cols)`` cell id of each lattice cell, ``-1`` if blocked.
        earliest: ``(agents, N)`` lower bounds on each agent's arrival at each cell.
    """
    t, kind, i, j, _, _ = conflict
    if kind != VERTEX or t == 0:
        return None
    runs = {}
    for a in (i, j):
        run = _on_time_run(paths[a], t, xy, index, earliest[a])
        if run is None:
            return None
        runs[a] = run
    s = {a: xy[paths[a][runs[a][0]]].astype(int) for a in (i, j)}
    g = {a: xy[paths[a][runs[a][1]]].astype(int) for a in (i, j)}
    d = {a: np.sign(g[a] - s[a]) for a in (i, j)}
    if np.any(d[i] * d[j] < 0):
        return None  # not moving in the same directions
    sign = np.where(d[i] != 0, d[i], np.where(d[j] != 0, d[j], 1))
    cs = {a: s[a] * sign for a in (i, j)}
    cg = {a: g[a] * sign for a in (i, j)}
    rs = np.maximum(cs[i], cs[j])
    rg = np.minimum(cg[i], cg[j])
    if np.any(rg < rs) or np.array_equal(rs, rg):
        return None
    horizontal = [a for a in (i, j) if cs[a][1] == rs[1] and cs[a][0] < rs[0]]
    vertical = [a for a in (i, j) if cs[a][0] == rs[0] and cs[a][1] < rs[1]]
    if len(horizontal) != 1 or len(vertical) != 1 or horizontal == vertical:
        return None
    h, v = horizontal[0], vertical[0]
    # h leaves through the column x = rg[0], v through the row y = rg[1]
    side_h = _barrier(h, [(rg[0], y) for y in range(rs[1], rg[1] + 1)], cs[h], runs[h][0],
                      sign, index)
    side_v = _barrier(v, [(x, rg[1]) for x in range(rs[0], rg[0] + 1)], cs[v], runs[v][0],
                      sign, index)
    if not (_violates(paths[h], side_h) and _violates(paths[v], side_v)):
        return None
    return side_h, side_v


def _barrier(agent: int, cells: list[tuple[int, int]], start: np.ndarray, t0: int,
             sign: np.ndarray, index: np.ndarray) -> Side:
    out = []
    for cx, cy in cells:
        col, row = int(cx * sign[0]), int(cy * sign[1])
        vid = int(index[row, col])
        if vid >= 0:
            out.append((vid, t0 + abs(cx - int(start[0])) + abs(cy - int(start[1]))))
    return agent, tuple(out)


def _violates(path: Sequence[int], side: Side) -> bool:
    return any(_at(path, t) == v for v, t in side[1])


class CorridorFinder:
    """Corridor conflicts on one grid, with the BFS distances they need cached."""

    def __init__(self, nbrs: Sequence[Sequence[int]]):
        self.nbrs = nbrs
        self._dist: dict[tuple[int, frozenset[int]], dict[int, int]] = {}

    def chain(self, seed: int) -> tuple[int, int, frozenset[int]] | None:
        """Ends ``(a, b)`` and interior of the degree-2 chain through ``seed``, if any."""
        nbrs = self.nbrs
        if len(nbrs[seed]) != 2:
            return None
        inner = {seed}
        ends = []
        for first in nbrs[seed]:
            prev, cur = seed, first
            while len(nbrs[cur]) == 2:
                if cur == seed:
                    return None  # a cycle of degree-2 cells has no ends
                inner.add(cur)
                prev, cur = cur, next(u for u in nbrs[cur] if u != prev)
            ends.append(cur)
        if ends[0] == ends[1]:
            return None
        return ends[0], ends[1], frozenset(inner)

    def distance(self, source: int, target: int, removed: frozenset[int]) -> int:
        """BFS steps from ``source`` to ``target`` avoiding ``removed`` (a large value if none)."""
        key = (source, removed)
        dist = self._dist.get(key)
        if dist is None:
            dist = {source: 0}
            queue = deque([source])
            while queue:
                v = queue.popleft()
                for u in self.nbrs[v]:
                    if u not in dist and u not in removed:
                        dist[u] = dist[v] + 1
                        queue.append(u)
            self._dist[key] = dist
        return dist.get(target, 1 << 30)

    def split(self, conflict: IdConflict, paths: Sequence[Sequence[int]]
              ) -> tuple[Side, Side] | None:
        """Range constraints for a corridor conflict, or ``None`` if this is not one."""
        t, kind, i, j, a, b = conflict
        seeds = [a] if kind == VERTEX else [a, b]
        found = next((c for c in map(self.chain, seeds) if c is not None), None)
        if found is None:
            return None
        end_l, end_r, inner = found
        k = len(inner) + 1
        heading = {}
        for agent in (i, j):
            path = paths[agent]
            inside = next((u for u in (t, t - 1) if _at(path, u) in inner), None)
            if path[0] in inner or inside is None:
                return None
            entry = next((_at(path, u) for u in range(inside, -1, -1)
                          if _at(path, u) in (end_l, end_r)), None)
            exit_ = next((_at(path, u) for u in range(inside, len(path))
                          if _at(path, u) in (end_l, end_r)), None)
            if entry is None or exit_ is None or entry == exit_:
                return None
            heading[agent] = exit_
        if heading[i] == heading[j]:
            return None
        sides = []
        for agent, other in ((i, j), (j, i)):
            exit_, back = heading[agent], heading[other]
            s, so = paths[agent][0], paths[other][0]
            around = self.distance(s, exit_, inner)
            through_other = self.distance(so, back, frozenset())
            last = min(around - 1, through_other + k)
            side = agent, tuple((exit_, u) for u in range(last + 1))
            if not _violates(paths[agent], side):
                return None
            sides.append(side)
        return sides[0], sides[1]

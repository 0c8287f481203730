"""Space-time A* with constraints, a reservation table and goal sequences (Silver 2005).

The low level of CBS (Sharon et al. 2015) and of prioritized planning. A state is
``(cell, goals reached, time)`` packed into one int; moves are the four lattice moves plus
wait, each costing one step, and a path's cost is its last arrival at the final goal. The
:class:`SpaceTimeTable` holds what the agent must avoid: vertex constraints ``(cell, t)``,
edge constraints (a move ``u -> w`` arriving at ``t``) and cells blocked from some time on
(vehicles parked at their goals). After the table's horizon the world is static, so states
later than the horizon are merged per ``(cell, goals reached)``: the search space is finite
and an impossible agent is reported, not searched forever.

Goal-holding rule: an agent may finish at its final goal at time ``t`` only if no later
vertex constraint or reservation touches that cell, since it stays there afterwards.
Ties on ``f`` prefer fewer conflicts with a conflict-avoidance table of the other agents'
paths (ICBS, Boyarski et al. 2015), then later time steps. :func:`build_mdd` builds the
multi-valued decision diagram of all cost-optimal paths (Sharon et al. 2013) used to find
cardinal conflicts.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

_CHECK_EVERY = 2048
_SPAN = 1 << 24
"""Packing base of the low level's heap keys: conflict counts and times stay below it."""


class SearchTimeout(Exception):
    """Raised inside a search when its deadline passes (caught by the planners)."""


@dataclass
class SpaceTimeTable:
    """What one agent must avoid, as packed integer codes over ``n`` cells.

    Attributes:
        n: number of cell ids.
        vertex: codes ``t * n + v``: cell ``v`` is forbidden at time ``t``.
        edge: codes ``(t * n + u) * n + w``: the move ``u -> w`` arriving at ``t`` is forbidden.
        blocked_from: cell -> first time from which it is forbidden forever.
        last_vertex: cell -> latest ``t`` of a vertex entry on it (the goal-holding rule).
        horizon: latest time any entry mentions; after it nothing changes.
        finish_by: the agent must make its final arrival no later than this.
        finish_after: the agent must make its final arrival later than this.
    """

    n: int
    vertex: set[int] = field(default_factory=set)
    edge: set[int] = field(default_factory=set)
    blocked_from: dict[int, int] = field(default_factory=dict)
    last_vertex: dict[int, int] = field(default_factory=dict)
    horizon: int = 0
    finish_by: int = 1 << 60
    finish_after: int = -1

    def forbid_vertex(self, v: int, t: int) -> None:
        """Forbid standing on ``v`` at time ``t``."""
        self.vertex.add(t * self.n + v)
        if t > self.last_vertex.get(v, -1):
            self.last_vertex[v] = t
        self.horizon = max(self.horizon, t)

    def forbid_move(self, u: int, w: int, t: int) -> None:
        """Forbid moving ``u -> w`` so as to arrive at ``w`` at time ``t``."""
        self.edge.add((t * self.n + u) * self.n + w)
        self.horizon = max(self.horizon, t)

    def finish_later_than(self, t: int) -> None:
        """Require the final arrival after ``t`` (the goal may still be crossed before)."""
        self.finish_after = max(self.finish_after, t)
        self.horizon = max(self.horizon, t)

    def block_from(self, v: int, t: int) -> None:
        """Forbid ``v`` at every time from ``t`` on."""
        self.blocked_from[v] = min(t, self.blocked_from.get(v, t))
        self.horizon = max(self.horizon, t)

    def reserve_path(self, path: Sequence[int], park: bool = True) -> None:
        """Reserve another agent's path: its cells, its reversed moves and (``park``) its goal."""
        for t, v in enumerate(path):
            self.forbid_vertex(v, t)
            if t and path[t - 1] != v:
                self.forbid_move(v, path[t - 1], t)
        if park:
            self.block_from(path[-1], len(path) - 1)

    def goal_hold(self, v: int) -> int:
        """Latest time an agent may not finish on ``v`` (last vertex entry or ``finish_after``)."""
        if v in self.blocked_from:
            return 1 << 60
        return max(self.last_vertex.get(v, -1), self.finish_after)


@dataclass(frozen=True)
class Task:
    """One agent's start, goal sequence and heuristic tables.

    Attributes:
        start: start cell id.
        goals: goal ids in visiting order (consecutive repeats removed); the last is final.
        htabs: for each goal, the step distance of every cell id to it.
        suffix: ``suffix[k]`` is the distance from goal ``k`` through the remaining goals.
    """

    start: int
    goals: tuple[int, ...]
    htabs: tuple[Sequence[int], ...]
    suffix: tuple[int, ...]

    @property
    def first_k(self) -> int:
        """Goals reached at time 0 (the start may be the first goal)."""
        return 1 if self.goals[0] == self.start else 0

    def h(self, v: int, k: int) -> int:
        """Admissible remaining cost from cell ``v`` with ``k`` goals reached."""
        if k >= len(self.goals):
            return self.htabs[-1][v]
        return self.htabs[k][v] + self.suffix[k]


def make_task(start: int, goals: Sequence[int], dist: Mapping[int, Sequence[int]]) -> Task:
    """A :class:`Task` whose heuristic rows come from ``dist[goal]`` (step distances)."""
    seq: list[int] = []
    for g in goals:
        if not seq or seq[-1] != g:
            seq.append(g)
    htabs = tuple(dist[g] for g in seq)
    suffix = [0] * len(seq)
    for k in range(len(seq) - 2, -1, -1):
        suffix[k] = suffix[k + 1] + int(dist[seq[k + 1]][seq[k]])
    return Task(start, tuple(seq), htabs, tuple(suffix))


@dataclass
class ConflictTable:
    """Where the other agents are, for tie-breaking on conflicts.

    ``at``: ``t * n + v`` -> agents there; ``moves``: ``(t * n + u) * n + w`` -> agents moving
    ``u -> w`` arriving at ``t`` (a move ``w -> u`` then swaps with them); ``parked``: cell ->
    first time an agent stays there for good (``ends`` holds every agent's such time).
    Paths can be added and removed again, so one table can follow a changing set of paths.
    """

    n: int
    at: dict[int, int] = field(default_factory=dict)
    moves: dict[int, int] = field(default_factory=dict)
    parked: dict[int, int] = field(default_factory=dict)
    ends: dict[int, list[int]] = field(default_factory=dict)
    horizon: int = 0

    def add(self, path: Sequence[int]) -> None:
        """Count another agent's path (it parks on its last cell)."""
        n = self.n
        at, moves = self.at, self.moves
        prev = path[0]
        for t, v in enumerate(path):
            key = t * n + v
            at[key] = at.get(key, 0) + 1
            if v != prev:
                move = (t * n + prev) * n + v
                moves[move] = moves.get(move, 0) + 1
            prev = v
        end, v = len(path) - 1, path[-1]
        self.ends.setdefault(v, []).append(end)
        self.parked[v] = min(end, self.parked.get(v, end))
        self.horizon = max(self.horizon, end)

    def remove(self, path: Sequence[int]) -> None:
        """Undo :meth:`add` of the same path (``horizon`` keeps its maximum)."""
        n = self.n
        at, moves = self.at, self.moves
        prev = path[0]
        for t, v in enumerate(path):
            key = t * n + v
            left = at[key] - 1
            if left:
                at[key] = left
            else:
                del at[key]
            if v != prev:
                move = (t * n + prev) * n + v
                left = moves[move] - 1
                if left:
                    moves[move] = left
                else:
                    del moves[move]
            prev = v
        v = path[-1]
        ends = self.ends[v]
        ends.remove(len(path) - 1)
        if ends:
            self.parked[v] = min(ends)
        else:
            del self.ends[v], self.parked[v]


def space_time_astar(
    nbrs: Sequence[Sequence[int]],
    task: Task,
    table: SpaceTimeTable,
    cat: ConflictTable | None = None,
    deadline: float = float("inf"),
    stats: dict[str, float] | None = None,
    min_cost: int = 0,
) -> list[int] | None:
    """The cheapest path for ``task`` that respects ``table``.

    Args:
        nbrs: 4-neighbour ids of each id.
        task: start, goals and heuristic tables.
        table: constraints and reservations.
        cat: other agents' paths for tie-breaking (fewest conflicts among optimal paths).
        deadline: a ``time.perf_counter`` value.
        stats: if given, ``"low_level_expanded"`` is increased by the expansions.
        min_cost: a known lower bound on the cost (CBS: the agent's cost before the new
            constraint); states below it tie at it, so the search dives instead of
            exhausting them.

    Returns:
        The path as cell ids per time step, ending at its final arrival, or ``None`` if no
        path exists.

    Raises:
        SearchTimeout: when the deadline passes.
    """
    n = table.n
    goals = task.goals
    kk = len(goals)
    stride = kk + 1
    final = goals[-1]
    hold = table.goal_hold(final)
    vertex, edge, blocked = table.vertex, table.edge, table.blocked_from
    static = table.horizon + 1
    htab = [task.htabs[min(k, kk - 1)] for k in range(stride)]
    suffix = [*task.suffix, 0]
    cat_at = cat.at if cat is not None else {}
    cat_moves = cat.moves if cat is not None else {}
    cat_park = cat.parked if cat is not None else {}
    finish_by = table.finish_by
    k0 = task.first_k
    start = task.start
    # The final arrival comes after ``hold`` and costs at least ``min_cost``: every f is at
    # least ``floor``, which lets the search dive depth-first through the tied states of a
    # long wait (target reasoning and range constraints delay agents by many steps).
    floor = max(hold + 1, min_cost)
    h0 = htab[k0][start] + suffix[k0]
    if h0 < 0:
        return None
    h0 = max(h0, floor)
    if h0 > finish_by:
        return None
    sid0 = k0 * n + start
    parent = {sid0: -1}
    # Heap keys pack (f, conflicts, -t) into one int, best-so-far (f, conflicts) too: int
    # comparisons are what this loop spends its time on.
    best = {sid0: h0 * _SPAN}
    heap = [(h0 * _SPAN * _SPAN + _SPAN - 1, sid0)]
    closed: set[int] = set()
    expanded = 0
    layer = stride * n
    try:
        while heap:
            packed, sid = heapq.heappop(heap)
            conf = packed // _SPAN % _SPAN
            t, rest = divmod(sid, layer)
            k, v = divmod(rest, n)
            key = (static * stride + k) * n + v if t > static else sid
            if key in closed:
                continue
            if k == kk and v == final and t > hold:
                path = []
                while sid >= 0:
                    path.append(sid % n)
                    sid = parent[sid]
                return path[::-1]
            closed.add(key)
            expanded += 1
            if expanded % _CHECK_EVERY == 0 and time.perf_counter() > deadline:
                raise SearchTimeout
            nt = t + 1
            base = nt * n
            late = _SPAN - 1 - nt
            for u in (*nbrs[v], v):
                vk = base + u
                if vk in vertex or (u != v and ((base + v) * n + u) in edge):
                    continue
                if blocked:
                    bf = blocked.get(u)
                    if bf is not None and nt >= bf:
                        continue
                nk = k + 1 if k < kk and u == goals[k] else k
                hu = htab[nk][u]
                if hu < 0:
                    continue
                nsid = nt * layer + nk * n + u
                nkey = (static * stride + nk) * n + u if nt > static else nsid
                if nkey in closed:
                    continue
                nf = nt + hu + suffix[nk]
                if nf < floor:
                    nf = floor
                if nf > finish_by:
                    continue
                nc = conf
                if cat_at:
                    nc += cat_at.get(vk, 0)
                    if u != v:
                        nc += cat_moves.get((vk * n) + v, 0)
                    p = cat_park.get(u)
                    if p is not None and nt > p:
                        nc += 1
                score = nf * _SPAN + nc
                old = best.get(nkey)
                if old is not None and old <= score:
                    continue
                best[nkey] = score
                parent[nsid] = sid
                heapq.heappush(heap, (score * _SPAN + late, nsid))
        return None
    finally:
        if stats is not None:
            stats["low_level_expanded"] = stats.get("low_level_expanded", 0) + expanded


def build_mdd(
    nbrs: Sequence[Sequence[int]], task: Task, table: SpaceTimeTable, cost: int
) -> tuple[frozenset[int], ...]:
    """Cells of every cost-``cost`` path of ``task`` under ``table``, one set per time step.

    ``cost`` must be the optimal cost under ``table``. A level with a single cell means
    every optimal path is there at that time (a cardinal conflict candidate).
    """
    n = table.n
    goals = task.goals
    kk = len(goals)
    final = goals[-1]
    vertex, edge, blocked = table.vertex, table.edge, table.blocked_from
    htab = [task.htabs[min(k, kk - 1)] for k in range(kk + 1)]
    suffix = [*task.suffix, 0]
    goal_state = kk * n + final
    # States are ``k * n + cell``; each level maps a state to its successors one step on.
    levels: list[dict[int, list[int]]] = []
    frontier = {task.first_k * n + task.start}
    for t in range(cost):
        nt = t + 1
        base = nt * n
        left = cost - nt
        succ: dict[int, list[int]] = {}
        nxt: set[int] = set()
        for state in frontier:
            k, v = divmod(state, n)
            outs = []
            for u in (*nbrs[v], v):
                vk = base + u
                if vk in vertex or (u != v and ((base + v) * n + u) in edge):
                    continue
                if blocked:
                    bf = blocked.get(u)
                    if bf is not None and nt >= bf:
                        continue
                nk = k + 1 if k < kk and u == goals[k] else k
                hu = htab[nk][u]
                if hu < 0 or hu + suffix[nk] > left:
                    continue
                ns = nk * n + u
                if left == 0 and ns != goal_state:
                    continue
                outs.append(ns)
            succ[state] = outs
            nxt.update(outs)
        levels.append(succ)
        frontier = nxt
    alive = {goal_state} if goal_state in frontier else set()
    cells = [frozenset(s % n for s in alive)]
    for succ in reversed(levels):
        alive = {state for state, outs in succ.items() if any(o in alive for o in outs)}
        cells.append(frozenset(s % n for s in alive))
    return tuple(reversed(cells))

"""Enhanced CBS, bounded-suboptimal (Barer, Sharon, Stern & Felner 2014).

Both levels are focal searches with the same weight ``w >= 1``. The low level keeps the
open list ordered by ``f`` and expands, among states with ``f <= w * f_min``, the one with
the fewest conflicts with the other agents' paths; it returns a path of cost at most
``w`` times its lower bound ``f_min``. The high level keeps constraint-tree nodes ordered by
the sum of those lower bounds ``LB`` and expands, among nodes of cost at most ``w * LB``,
the one with the fewest conflicts. A conflict-free node therefore costs at most ``w`` times
the optimum, and ``LB`` is returned as the proved lower bound.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planners.checks import check_budget, check_weight
from planners.gc_pause import without_gc
from planners.grid.cbs import (
    Constraint,
    CTNode,
    apply_constraint,
    conflicts_with,
    constraint_table,
    split,
)
from planners.grid.conflicts import IdConflict
from planners.grid.graph import GridMap
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.grid.spacetime import (
    ConflictTable,
    SearchTimeout,
    SpaceTimeTable,
    Task,
)
from planners.result import PlanResult, PlanStatus

_CHECK_EVERY = 2048


def focal_astar(
    nbrs: Sequence[Sequence[int]], task: Task, table: SpaceTimeTable, cat: ConflictTable,
    weight: float, deadline: float, stats: dict[str, float],
) -> tuple[list[int], int] | None:
    """A path of cost at most ``weight * f_min`` with few conflicts, and that ``f_min``.

    ``f_min`` (the least ``f`` on the open list when the goal is taken) is a lower bound on
    the agent's optimal cost under ``table``. Returns ``None`` if no path exists; raises
    :class:`SearchTimeout` at the deadline.
    """
    n, goals = table.n, task.goals
    kk = len(goals)
    stride, final = kk + 1, goals[-1]
    hold = table.goal_hold(final)
    vertex, edge, blocked = table.vertex, table.edge, table.blocked_from
    static = max(table.horizon, cat.horizon) + 1
    htab = [task.htabs[min(k, kk - 1)] for k in range(stride)]
    suffix = [*task.suffix, 0]
    cat_at, cat_moves, cat_park = cat.at, cat.moves, cat.parked
    finish_by = table.finish_by
    k0, start = task.first_k, task.start
    h0 = htab[k0][start] + suffix[k0]
    if h0 < 0 or h0 > finish_by:
        return None
    sid0 = k0 * n + start
    parent = {sid0: -1}
    seen = {sid0: (0, 0)}
    closed: dict[int, int] = {}
    count = {h0: 1}
    fheap = [h0]
    focal = [(0, h0, 0, sid0)]  # (conflicts, h, -t, state): fewest conflicts, then greedy
    buckets: dict[int, list[tuple[int, int, int, int]]] = {}
    bucket_keys: list[int] = []
    expanded = 0
    try:
        while True:
            while fheap and count[fheap[0]] == 0:
                heapq.heappop(fheap)
            if not fheap:
                return None
            f_min = fheap[0]
            bound = int(weight * f_min + 1e-9)
            while bucket_keys and bucket_keys[0] <= bound:
                for entry in buckets.pop(heapq.heappop(bucket_keys)):
                    heapq.heappush(focal, entry)
            conf, h, neg_t, sid = heapq.heappop(focal)
            t = -neg_t
            count[h + t] -= 1
            rest, v = divmod(sid, n)
            k = rest - t * stride
            key = (static * stride + k) * n + v if t > static else sid
            if closed.get(key, 1 << 60) <= t:
                continue
            if k == kk and v == final and t > hold:
                path = []
                while sid >= 0:
                    path.append(sid % n)
                    sid = parent[sid]
                return path[::-1], f_min
            closed[key] = t
            expanded += 1
            if expanded % _CHECK_EVERY == 0 and time.perf_counter() > deadline:
                raise SearchTimeout
            nt = t + 1
            base = nt * n
            for u in (*nbrs[v], v):
                vk = base + u
                if vk in vertex or (u != v and ((base + v) * n + u) in edge):
                    continue
                bf = blocked.get(u) if blocked else None
                if bf is not None and nt >= bf:
                    continue
                nk = k + 1 if k < kk and u == goals[k] else k
                hu = htab[nk][u]
                if hu < 0:
                    continue
                nsid = (nt * stride + nk) * n + u
                nkey = (static * stride + nk) * n + u if nt > static else nsid
                if closed.get(nkey, 1 << 60) <= nt:
                    continue
                nf = nt + hu + suffix[nk]
                if nf > finish_by:
                    continue
                nc = conf + cat_at.get(vk, 0)
                if u != v:
                    nc += cat_moves.get(vk * n + v, 0)
                p = cat_park.get(u)
                if p is not None and nt > p:
                    nc += 1
                old = seen.get(nkey)
                if old is not None and old <= (nt, nc):
                    continue
                seen[nkey] = (nt, nc)
                parent[nsid] = sid
                if count.get(nf, 0) == 0:
                    heapq.heappush(fheap, nf)
                count[nf] = count.get(nf, 0) + 1
                entry = (nc, nf - nt, -nt, nsid)
                if nf <= bound:
                    heapq.heappush(focal, entry)
                else:
                    if nf not in buckets:
                        buckets[nf] = []
                        heapq.heappush(bucket_keys, nf)
                    buckets[nf].append(entry)
    finally:
        stats["low_level_expanded"] = stats.get("low_level_expanded", 0) + expanded


class _ENode(CTNode):
    """A node that also keeps each agent's low-level lower bound."""

    __slots__ = ("lbs", "done")
    lbs: list[int]
    done: bool


class _Ecbs:
    def __init__(self, instance: Instance, weight: float, deadline: float):
        self.inst, self.w, self.deadline = instance, weight, deadline
        self.nbrs, self.n = instance.grid.nbrs4, instance.grid.n
        self.stats: dict[str, float] = {"generated": 0, "low_level_expanded": 0,
                                        "weight": weight}

    def check_clock(self) -> None:
        """Raise :class:`SearchTimeout` past the deadline (once per agent in the root's loops,
        which with hundreds of agents outlast a short limit on their own)."""
        if time.perf_counter() > self.deadline:
            raise SearchTimeout

    def plan(self, paths: list[list[int]], agent: int, table: SpaceTimeTable,
             cat: ConflictTable | None = None) -> tuple[list[int], int] | None:
        """Replan ``agent``; ``cat`` (when given) already holds the others' paths."""
        if cat is None:
            cat = ConflictTable(self.n)
            for other, path in enumerate(paths):
                if other != agent and path:
                    cat.add(path)
        return focal_astar(self.nbrs, self.inst.tasks[agent], table, cat, self.w,
                           self.deadline, self.stats)

    def make(self, parent: CTNode | None, constraints: tuple[Constraint, ...],
             paths: list[list[int]], lbs: list[int], conflicts: list[IdConflict]) -> _ENode:
        node = _ENode(parent, constraints, paths, [frozenset(p) for p in paths], conflicts,
                      [None] * len(paths))
        node.f = sum(lbs)
        node.lbs, node.done = lbs, False
        return node

    def child(self, node: _ENode, conflict: IdConflict, side: int) -> _ENode | None:
        agent, constraints = split(conflict, side, node.paths, self.inst.finals, True)
        table = constraint_table(node, agent, self.n)
        for c in constraints:
            if c[0] == agent:
                apply_constraint(table, c)
        found = self.plan(node.paths, agent, table)
        if found is None:
            return None
        self.stats["generated"] += 1
        paths, sets = list(node.paths), list(node.sets)
        paths[agent], sets[agent] = found[0], frozenset(found[0])
        lbs = list(node.lbs)
        lbs[agent] = max(lbs[agent], found[1])
        kept = [c for c in node.conflicts if c[2] != agent and c[3] != agent]
        return self.make(node, constraints, paths, lbs,
                         kept + conflicts_with(agent, paths, sets))

    def solve(self, began: float) -> PlanResult:
        inst = self.inst
        floor = float(inst.lower_bound())
        lower, expanded = floor, 0
        try:
            paths: list[list[int]] = [[] for _ in range(inst.n)]
            lbs = [0] * inst.n
            cat = ConflictTable(self.n)  # the root's others are the agents planned so far
            for agent in range(inst.n):
                self.check_clock()
                found = self.plan(paths, agent, SpaceTimeTable(self.n), cat)
                if found is None:
                    return make_result(inst, "ecbs", PlanStatus.INFEASIBLE, began,
                                       message="an agent has no path")
                paths[agent], lbs[agent] = found
                cat.add(found[0])
            sets = [frozenset(p) for p in paths]
            conflicts: list[IdConflict] = []
            for agent in range(inst.n):
                self.check_clock()
                conflicts += [c for c in conflicts_with(agent, paths, sets) if c[2] == agent]
            root = self.make(None, (), paths, lbs, conflicts)
            seq = 0
            by_lb: list[tuple[int, int, _ENode]] = [(root.f, 0, root)]
            pending: list[tuple[int, int, _ENode]] = [(root.cost, 0, root)]
            focal: list[tuple[int, int, int, _ENode]] = []
            while True:
                if time.perf_counter() > self.deadline:
                    raise SearchTimeout
                while by_lb and by_lb[0][2].done:
                    heapq.heappop(by_lb)
                if not by_lb:
                    return make_result(inst, "ecbs", PlanStatus.INFEASIBLE, began,
                                       nodes=expanded, stats=self.stats,
                                       message="the constraint tree is exhausted")
                lower = max(lower, float(by_lb[0][0]))
                while pending and pending[0][0] <= self.w * lower + 1e-9:
                    cost, s, node = heapq.heappop(pending)
                    heapq.heappush(focal, (len(node.conflicts), cost, s, node))
                _, _, _, node = heapq.heappop(focal)
                if node.done:
                    continue
                node.done = True
                if not node.conflicts:
                    status = PlanStatus.OPTIMAL if node.cost <= lower else PlanStatus.SOLVED
                    return make_result(inst, "ecbs", status, began, paths=node.paths,
                                       nodes=expanded, lower_bound=lower, stats=self.stats)
                expanded += 1
                conflict = min(node.conflicts)
                for side in (0, 1):
                    kid = self.child(node, conflict, side)
                    if kid is not None:
                        seq += 1
                        heapq.heappush(by_lb, (kid.f, seq, kid))
                        heapq.heappush(pending, (kid.cost, seq, kid))
        except SearchTimeout:
            return make_result(inst, "ecbs", PlanStatus.TIMEOUT, began, nodes=expanded,
                               lower_bound=lower, message="time limit reached", stats=self.stats)


@dataclass(frozen=True)
class ECBSConfig:
    """The suboptimality bound of ECBS."""

    weight: float = 1.5
    """The bound ``w``: a plan costs at most ``w`` times the optimum; in [1, 1000]."""

    def __post_init__(self) -> None:
        check_weight(self.weight)


@without_gc
def solve_ecbs(instance: Instance, *, time_limit: float = 10.0, weight: float = 1.5) -> PlanResult:
    """ECBS on a prepared :class:`Instance`: cost at most ``weight`` times the optimum.

    Raises:
        InstanceError: if the time limit is not in ``[0, checks.MAX_TIME_LIMIT]`` seconds
            (0, a spent budget, times out at once) or the weight not in ``[1,
            checks.MAX_WEIGHT]``.
    """
    check_budget(time_limit)
    check_weight(weight)
    began = time.perf_counter()
    failed = infeasible_result(instance, "ecbs", began)
    if failed is not None:
        return failed
    return _Ecbs(instance, weight, began + time_limit).solve(began)


def ecbs(
    grid: GridMap,
    starts: np.ndarray | Sequence[Sequence[int]],
    goals: np.ndarray | Sequence[Sequence[int]],
    *,
    time_limit: float = 10.0,
    weight: float = 1.5,
) -> PlanResult:
    """ECBS for agents with ``(n, 2)`` start and goal cells (see :func:`solve_ecbs`)."""
    goal_arr = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    instance = Instance(grid, starts, [goal_arr[i : i + 1] for i in range(len(goal_arr))])
    return solve_ecbs(instance, time_limit=time_limit, weight=weight)

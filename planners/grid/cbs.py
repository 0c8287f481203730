"""Conflict-based search, optimal for the sum of costs (Sharon et al. 2015).

The high level is a best-first search over a constraint tree: a node holds one path per
agent, each optimal under the constraints on its branch; the lowest node is split on one of
its conflicts into two children, each forbidding one agent that conflict (a vertex or an
edge constraint), and only that agent is replanned with space-time A*. The first
conflict-free node popped is optimal. Conventions are MovingAI's (Stern et al. 2019):
4-connected moves plus wait, unit costs, an agent's cost is its last arrival at its goal,
vertex and swap conflicts. Goal sequences (an agent visiting several goals in order) work
the same way, which is how cargo tours are planned.

Improvements, each switchable in :class:`CBSConfig` so the benchmark can measure it:

* **Conflict prioritisation** (ICBS, Boyarski et al. 2015): conflicts are classified with
  MDDs as cardinal (both children cost more), semi-cardinal or non-cardinal, and cardinal
  ones are split first.
* **Bypass** (Boyarski et al. 2015b): a child with the parent's cost and fewer conflicts
  gives its path to the parent instead of being added to the tree.
* **CG heuristic** (Felner et al. 2018): the minimum vertex cover of the graph of agents
  with cardinal conflicts is an admissible high-level heuristic; it is evaluated lazily
  when a node is popped and inherited by children (pathmax).
* **Target reasoning** (Li et al. 2021, target symmetry): a vertex conflict on the goal of
  an agent already parked there splits on that agent's final arrival (after ``t``, or by
  ``t`` with the cell closed to the other agent from ``t`` on) instead of on one time step,
  which otherwise repeats at every later step the other agent tries.
* **Consistent tie-breaking**: the low level prefers, among optimal paths, the one with the
  fewest vertex and swap conflicts with the other agents' paths (a conflict-avoidance
  table); the high level breaks ``f`` ties on fewer conflicts, then depth-first,
  deterministically.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planners.checks import check_budget
from planners.gc_pause import without_gc
from planners.grid.conflicts import EDGE, VERTEX, IdConflict, pair_conflicts
from planners.grid.graph import GridMap
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.grid.spacetime import (
    ConflictTable,
    SearchTimeout,
    SpaceTimeTable,
    build_mdd,
    space_time_astar,
)
from planners.result import PlanResult, PlanStatus

Constraint = tuple[int, int, int, int, int]
"""``(agent, kind, t, a, b)``: kind ``VERTEX`` forbids ``a`` at ``t``; ``EDGE`` the move
``a -> b`` arriving at ``t``; ``BLOCK`` forbids ``a`` from ``t`` on; ``FINISH`` makes the
agent's final arrival no later than ``t``, ``LATE`` later than ``t``."""
BLOCK, FINISH, LATE = 2, 3, 4

_NON, _CARDINAL = 0, 2
"""Conflict classes: how many of the two agents' MDDs are one cell wide there (1: semi)."""
_EXACT_COVER_EDGES = 24


@dataclass(frozen=True)
class CBSConfig:
    """Which CBS improvements are on (all by default; the benchmark switches them off)."""

    prioritize: bool = True
    """Split cardinal, then semi-cardinal conflicts first (MDD-based, ICBS)."""
    bypass: bool = True
    """Adopt a child's path when it keeps the cost and lowers the conflict count."""
    heuristic: bool = True
    """Use the CG heuristic (minimum vertex cover of the cardinal conflict graph)."""
    conflict_avoidance: bool = True
    """Low-level tie-breaking on fewest conflicts with the other agents' paths."""
    target_reasoning: bool = True
    """Split a conflict on a parked agent's goal by its arrival time (Li et al. 2021)."""


class CTNode:
    """A constraint-tree node: its branch's newest constraints, paths and conflicts."""

    __slots__ = ("parent", "constraints", "paths", "sets", "cost", "f", "conflicts", "mdds",
                 "classes", "h")

    def __init__(self, parent: CTNode | None, constraints: tuple[Constraint, ...],
                 paths: list[list[int]], sets: list[frozenset[int]],
                 conflicts: list[IdConflict], mdds: list[tuple[frozenset[int], ...] | None]):
        self.parent = parent
        self.constraints = constraints
        self.paths = paths
        self.sets = sets
        self.cost = sum(len(p) - 1 for p in paths)
        self.f = self.cost
        self.conflicts = conflicts
        self.mdds = mdds
        self.classes: list[int] | None = None
        self.h = 0


def constraint_table(node: CTNode | None, agent: int, n: int) -> SpaceTimeTable:
    """The constraints on ``agent`` along the branch from the root to ``node``."""
    table = SpaceTimeTable(n)
    while node is not None:
        for c in node.constraints:
            if c[0] == agent:
                apply_constraint(table, c)
        node = node.parent
    return table


def apply_constraint(table: SpaceTimeTable, c: Constraint) -> None:
    """Add one constraint (of any kind) to an agent's table."""
    _, kind, t, a, b = c
    if kind == VERTEX:
        table.forbid_vertex(a, t)
    elif kind == EDGE:
        table.forbid_move(a, b, t)
    elif kind == BLOCK:
        table.block_from(a, t)
    elif kind == FINISH:
        table.finish_by = min(table.finish_by, t)
    else:
        table.finish_later_than(t)


def split(conflict: IdConflict, side: int, paths: list[list[int]], finals: list[int],
          target_reasoning: bool) -> tuple[int, tuple[Constraint, ...]]:
    """The agent to replan and the constraints of child ``side`` (0 or 1) of a conflict.

    A vertex conflict on the goal of an agent already parked there (a target conflict) is
    split on that agent's final arrival: after ``t`` (left; it may still pass its goal
    earlier), or by ``t`` and then the other agent never stands on the cell from ``t`` on
    (right). Otherwise, the standard split.
    """
    t, kind, i, j, a, b = conflict
    if kind == VERTEX:
        if target_reasoning:
            for parked, other in ((i, j), (j, i)):
                if finals[parked] == a and t >= len(paths[parked]) - 1:
                    if side == 0:
                        return parked, ((parked, LATE, t, a, a),)
                    return other, ((other, BLOCK, t, a, a), (parked, FINISH, t, a, a))
        agent = (i, j)[side]
        return agent, ((agent, VERTEX, t, a, a),)
    if side == 0:
        return i, ((i, EDGE, t, a, b),)
    return j, ((j, EDGE, t, b, a),)


def conflicts_with(agent: int, paths: list[list[int]], sets: list[frozenset[int]]) -> list:
    """All conflicts between ``agent``'s path and the others' (lower agent index first)."""
    out: list[IdConflict] = []
    pa, sa = paths[agent], sets[agent]
    for other, (po, so) in enumerate(zip(paths, sets, strict=True)):
        if other < agent:
            out += pair_conflicts(other, po, so, agent, pa, sa)
        elif other > agent:
            out += pair_conflicts(agent, pa, sa, other, po, so)
    return out


def min_vertex_cover(edges: set[tuple[int, int]]) -> int:
    """Size of a minimum vertex cover (exact for small graphs, else a matching lower bound).

    Both are admissible as the CG heuristic: a maximal matching never exceeds the optimum.
    """
    if len(edges) > _EXACT_COVER_EDGES:
        covered: set[int] = set()
        for a, b in sorted(edges):
            if a not in covered and b not in covered:
                covered.update((a, b))
        return len(covered) // 2

    def cover(es: frozenset[tuple[int, int]], budget: int) -> bool:
        if not es:
            return True
        if budget == 0:
            return False
        a, b = min(es)
        return any(cover(frozenset(e for e in es if x not in e), budget - 1) for x in (a, b))

    frozen = frozenset(edges)
    k = 0
    while not cover(frozen, k):
        k += 1
    return k


class _Search:
    def __init__(self, instance: Instance, config: CBSConfig, deadline: float):
        self.inst = instance
        self.cfg = config
        self.deadline = deadline
        self.nbrs = instance.grid.nbrs4
        self.n = instance.grid.n
        self.stats: dict[str, float] = {
            "generated": 0, "low_level_expanded": 0, "bypasses": 0, "mdds": 0,
        }

    def check_clock(self) -> None:
        """Raise :class:`SearchTimeout` past the deadline: once per agent in the root's loops
        and per child and MDD, since with hundreds of agents those alone outlast a short
        limit (the low level checks only every few thousand expansions)."""
        if time.perf_counter() > self.deadline:
            raise SearchTimeout

    def plan(self, node_paths: list[list[int]], agent: int, table: SpaceTimeTable,
             cat: ConflictTable | None = None) -> list | None:
        """Replan ``agent``; ``cat`` (when given) already holds the others' paths."""
        if cat is None and self.cfg.conflict_avoidance:
            cat = ConflictTable(self.n)
            for other, path in enumerate(node_paths):
                if other != agent and path:
                    cat.add(path)
        task = self.inst.tasks[agent]
        return space_time_astar(self.nbrs, task, table, cat, self.deadline, self.stats)

    def root(self) -> CTNode | None:
        paths: list[list[int]] = [[] for _ in range(self.inst.n)]
        # At the root the others' paths are those planned so far: one table grows with them
        # (the same counts as rebuilding it per agent, in linear instead of quadratic time).
        cat = ConflictTable(self.n) if self.cfg.conflict_avoidance else None
        for agent in range(self.inst.n):
            self.check_clock()
            path = self.plan(paths, agent, SpaceTimeTable(self.n), cat)
            if path is None:
                return None
            paths[agent] = path
            if cat is not None:
                cat.add(path)
        sets = [frozenset(p) for p in paths]
        conflicts: list[IdConflict] = []
        for agent in range(self.inst.n):
            self.check_clock()
            conflicts += [c for c in conflicts_with(agent, paths, sets) if c[2] == agent]
        return CTNode(None, (), paths, sets, conflicts, [None] * self.inst.n)

    def mdd(self, node: CTNode, agent: int) -> tuple[frozenset[int], ...]:
        mdd = node.mdds[agent]
        if mdd is None:
            self.check_clock()
            table = constraint_table(node, agent, self.n)
            mdd = build_mdd(self.nbrs, self.inst.tasks[agent], table, len(node.paths[agent]) - 1)
            node.mdds[agent] = mdd
            self.stats["mdds"] += 1
        return mdd

    def cardinal_for(self, node: CTNode, agent: int, t: int, a: int, b: int, kind: int) -> bool:
        mdd = self.mdd(node, agent)
        if kind == VERTEX:
            return t >= len(mdd) or len(mdd[t]) == 1
        return t < len(mdd) and mdd[t - 1] == {a} and mdd[t] == {b}

    def classify(self, node: CTNode) -> None:
        classes = []
        for t, kind, i, j, a, b in node.conflicts:
            ci = self.cardinal_for(node, i, t, a, b, kind)
            cj = self.cardinal_for(node, j, t, b, a, kind)
            classes.append(int(ci) + int(cj))
        node.classes = classes
        if self.cfg.heuristic:
            edges = {(c[2], c[3]) for c, k in zip(node.conflicts, classes, strict=True)
                     if k == _CARDINAL}
            node.h = min_vertex_cover(edges)

    def choose(self, node: CTNode) -> tuple[IdConflict, int]:
        if node.classes is None or not self.cfg.prioritize:
            return min(node.conflicts), _NON
        k = min(range(len(node.conflicts)),
                key=lambda x: (-node.classes[x], node.conflicts[x]))  # type: ignore[index]
        return node.conflicts[k], node.classes[k]

    def child(self, node: CTNode, conflict: IdConflict, side: int) -> tuple[CTNode, int] | None:
        self.check_clock()  # bypasses expand a node again and again without popping the heap
        agent, constraints = split(conflict, side, node.paths, self.inst.finals,
                                   self.cfg.target_reasoning)
        table = constraint_table(node, agent, self.n)
        for c in constraints:
            if c[0] == agent:
                apply_constraint(table, c)
        path = self.plan(node.paths, agent, table)
        if path is None:
            return None
        self.stats["generated"] += 1
        paths, sets = list(node.paths), list(node.sets)
        paths[agent], sets[agent] = path, frozenset(path)
        kept = [c for c in node.conflicts if c[2] != agent and c[3] != agent]
        mdds = list(node.mdds)
        mdds[agent] = None
        kid = CTNode(node, constraints, paths, sets, kept + conflicts_with(agent, paths, sets),
                     mdds)
        return kid, agent

    def solve(self, began: float) -> PlanResult:
        inst, cfg = self.inst, self.cfg
        use_mdd = cfg.prioritize or cfg.heuristic
        lower = float(inst.lower_bound())
        expanded = 0
        try:
            root = self.root()
            if root is None:
                return make_result(inst, "cbs", PlanStatus.INFEASIBLE, began,
                                   message="an agent has no path", stats=self.stats)
            seq = 0
            heap: list[tuple[int, int, int, CTNode]] = [(root.f, len(root.conflicts), 0, root)]
            while heap:
                if time.perf_counter() > self.deadline:
                    raise SearchTimeout
                f, _, _, node = heapq.heappop(heap)
                lower = max(lower, float(f))
                while True:
                    if not node.conflicts:
                        return make_result(
                            inst, "cbs", PlanStatus.OPTIMAL, began, paths=node.paths,
                            nodes=expanded, lower_bound=float(node.cost), stats=self.stats,
                        )
                    if use_mdd and node.classes is None:
                        self.classify(node)
                        if node.cost + node.h > node.f:
                            node.f = node.cost + node.h
                            if heap and heap[0][0] < node.f:
                                seq += 1
                                heapq.heappush(heap, (node.f, len(node.conflicts), -seq, node))
                                break
                    conflict, klass = self.choose(node)
                    expanded += 1
                    kids = [k for k in (self.child(node, conflict, s) for s in (0, 1)) if k]
                    if cfg.bypass and klass != _CARDINAL and self.bypass(node, kids):
                        continue
                    for kid, _ in kids:
                        kid.f = max(kid.cost, node.f)
                        seq += 1
                        heapq.heappush(heap, (kid.f, len(kid.conflicts), -seq, kid))
                    break
            return make_result(inst, "cbs", PlanStatus.INFEASIBLE, began, nodes=expanded,
                               message="the constraint tree is exhausted", stats=self.stats)
        except SearchTimeout:
            return make_result(inst, "cbs", PlanStatus.TIMEOUT, began, nodes=expanded,
                               lower_bound=lower, message="time limit reached", stats=self.stats)

    def bypass(self, node: CTNode, kids: list[tuple[CTNode, int]]) -> bool:
        for kid, agent in kids:
            if kid.cost == node.cost and len(kid.conflicts) < len(node.conflicts):
                node.paths[agent], node.sets[agent] = kid.paths[agent], kid.sets[agent]
                node.conflicts = kid.conflicts
                node.classes = None
                self.stats["bypasses"] += 1
                return True
        return False


@without_gc
def solve_cbs(
    instance: Instance, *, time_limit: float = 60.0, config: CBSConfig | None = None
) -> PlanResult:
    """CBS on a prepared :class:`Instance` (single goals or goal sequences).

    Returns:
        ``OPTIMAL`` with the optimal sum of costs, ``INFEASIBLE`` when a cheap proof exists
        or the constraint tree is exhausted, else ``TIMEOUT`` with the best proved
        ``lower_bound``. Never a non-optimal plan.

    Raises:
        InstanceError: if the time limit is not in ``[0, checks.MAX_TIME_LIMIT]`` seconds
            (0, a spent budget, times out at once).
    """
    check_budget(time_limit)
    began = time.perf_counter()
    failed = infeasible_result(instance, "cbs", began)
    if failed is not None:
        return failed
    search = _Search(instance, config or CBSConfig(), began + time_limit)
    return search.solve(began)


def cbs(
    grid: GridMap,
    starts: np.ndarray | Sequence[Sequence[int]],
    goals: np.ndarray | Sequence[Sequence[int]],
    *,
    time_limit: float = 60.0,
    config: CBSConfig | None = None,
) -> PlanResult:
    """Optimal MAPF (sum of costs) for agents with ``(n, 2)`` start and goal cells.

    Raises:
        InstanceError: on cells off the grid or blocked, or different numbers of starts and
            goals.
    """
    goal_arr = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    instance = Instance(grid, starts, [goal_arr[i : i + 1] for i in range(len(goal_arr))])
    return solve_cbs(instance, time_limit=time_limit, config=config)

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
* **Heuristics** (:mod:`planners.grid.cbs_heuristics`): CG (Felner et al. 2018), DG and
  WDG (Li et al. 2019, "Improved heuristics for multi-agent path finding with
  conflict-based search"), admissible lower bounds evaluated lazily when a node is popped
  and inherited by children (pathmax); WDG solves each dependent pair with a small CBS.
* **Rectangle and corridor reasoning** (:mod:`planners.grid.cbs_symmetry`; Li et al. 2021,
  "Pairwise symmetry reasoning for multi-agent path finding search"): a rectangle conflict
  is split with barrier constraints, a corridor conflict with range constraints, both
  expressed as sets of vertex constraints, so the low level needs nothing new.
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
from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np

from planners.checks import check_budget
from planners.errors import InstanceError
from planners.gc_pause import without_gc
from planners.grid.cbs_heuristics import dependent, min_vertex_cover, min_weighted_vertex_cover
from planners.grid.cbs_symmetry import CorridorFinder, rectangle_split
from planners.grid.cbs_tree import (
    Constraint,
    CTNode,
    apply_constraint,
    branch_constraints,
    conflicts_with,
    constraint_table,
    is_target_conflict,
    split,
)
from planners.grid.conflicts import VERTEX, IdConflict, pair_conflicts
from planners.grid.graph import GridMap
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.grid.spacetime import (
    ConflictTable,
    SearchTimeout,
    SpaceTimeTable,
    Task,
    build_mdd,
    space_time_astar,
)
from planners.result import PlanResult, PlanStatus

_NON, _CARDINAL = 0, 2
"""Conflict classes: how many of the two agents' MDDs are one cell wide there (1: semi)."""
_PAIR_NODE_LIMIT = 64
"""Expansions a WDG pair search may use before its lower bound stands in for the optimum."""
Heuristic = Literal["none", "cg", "dg", "wdg"]


@dataclass(frozen=True)
class CBSConfig:
    """Which CBS improvements are on (all by default; the benchmark switches them off).

    Raises:
        InstanceError: on an unknown ``heuristic`` (names the valid ones).
    """

    prioritize: bool = True
    """Split cardinal, then semi-cardinal conflicts first (MDD-based, ICBS)."""
    bypass: bool = True
    """Adopt a child's path when it keeps the cost and lowers the conflict count."""
    heuristic: Heuristic = "wdg"
    """High-level heuristic: ``"none"``, ``"cg"`` (cardinal conflict graph), ``"dg"``
    (dependency graph) or ``"wdg"`` (weighted dependency graph, the strongest and dearest)."""
    conflict_avoidance: bool = True
    """Low-level tie-breaking on fewest conflicts with the other agents' paths."""
    target_reasoning: bool = True
    """Split a conflict on a parked agent's goal by its arrival time (Li et al. 2021)."""
    rectangle_reasoning: bool = True
    """Split a rectangle conflict with barrier constraints (Li et al. 2019, 2021)."""
    corridor_reasoning: bool = True
    """Split a conflict in a corridor of degree-2 cells with range constraints (Li et al.
    2021)."""

    def __post_init__(self) -> None:
        if self.heuristic not in get_args(Heuristic):
            raise InstanceError(f"CBSConfig.heuristic must be one of {get_args(Heuristic)}, "
                                f"got {self.heuristic!r}")


class _Search:
    """One best-first search over a constraint tree (the whole instance, or a WDG pair)."""

    def __init__(self, grid: GridMap, tasks: Sequence[Task], finals: Sequence[int],
                 config: CBSConfig, deadline: float):
        self.grid = grid
        self.tasks = tasks
        self.finals = list(finals)
        self.cfg = config
        self.deadline = deadline
        self.nbrs = grid.nbrs4
        self.n = grid.n
        self.use_mdd = config.prioritize or config.heuristic != "none"
        self.corridors = CorridorFinder(self.nbrs) if config.corridor_reasoning else None
        self.pairs: dict[tuple, int] = {}
        self.cat = ConflictTable(self.n) if config.conflict_avoidance else None
        self.cat_paths: list[list[int]] = []
        self._earliest: np.ndarray | None = None
        self.lower = 0.0
        self.expanded = 0
        self.exhausted = False
        self.stats: dict[str, float] = {
            "generated": 0, "low_level_expanded": 0, "bypasses": 0, "mdds": 0,
            "target_splits": 0, "corridor_splits": 0, "rectangle_splits": 0,
            "pair_searches": 0,
        }

    def check_clock(self) -> None:
        """Raise :class:`SearchTimeout` past the deadline: once per agent in the root's loops
        and per child and MDD, since with hundreds of agents those alone outlast a short
        limit (the low level checks only every few thousand expansions)."""
        if time.perf_counter() > self.deadline:
            raise SearchTimeout

    def plan(self, paths: list[list[int]], agent: int, table: SpaceTimeTable) -> list | None:
        """Replan ``agent`` against the others' ``paths`` (tie-breaking on conflicts).

        ``table`` only adds to the constraints the agent's current path is optimal under,
        so that path's cost bounds the new one from below.
        """
        cat = self.cat
        floor = len(paths[agent]) - 1
        if cat is None:
            return space_time_astar(self.nbrs, self.tasks[agent], table, None, self.deadline,
                                    self.stats, floor)
        self.sync(paths)
        cat.remove(paths[agent])
        try:
            return space_time_astar(self.nbrs, self.tasks[agent], table, cat, self.deadline,
                                    self.stats, floor)
        finally:
            cat.add(paths[agent])

    def sync(self, paths: list[list[int]]) -> None:
        """Make the conflict-avoidance table hold ``paths``: one table follows the search,
        and consecutive nodes differ in few paths, so only those are swapped."""
        assert self.cat is not None
        held = self.cat_paths
        for agent, path in enumerate(paths):
            old = held[agent]
            if old is not path:
                self.cat.remove(old)
                self.cat.add(path)
                held[agent] = path

    def root(self) -> CTNode | None:
        count = len(self.tasks)
        paths: list[list[int]] = [[] for _ in range(count)]
        # At the root the others' paths are those planned so far: the table grows with them.
        for agent in range(count):
            self.check_clock()
            path = space_time_astar(self.nbrs, self.tasks[agent], SpaceTimeTable(self.n),
                                    self.cat, self.deadline, self.stats)
            if path is None:
                return None
            paths[agent] = path
            if self.cat is not None:
                self.cat.add(path)
        self.cat_paths = list(paths)
        sets = [frozenset(p) for p in paths]
        conflicts: list[IdConflict] = []
        for agent in range(count):
            self.check_clock()
            conflicts += [c for c in conflicts_with(agent, paths, sets) if c[2] == agent]
        return CTNode(None, (), paths, sets, conflicts, [None] * count)

    def mdd(self, node: CTNode, agent: int) -> tuple[frozenset[int], ...]:
        mdd = node.mdds[agent]
        if mdd is None:
            self.check_clock()
            table = constraint_table(node, agent, self.n)
            mdd = build_mdd(self.nbrs, self.tasks[agent], table, len(node.paths[agent]) - 1)
            node.mdds[agent] = mdd
            self.stats["mdds"] += 1
        return mdd

    def cardinal_for(self, node: CTNode, agent: int, t: int, a: int, b: int, kind: int) -> bool:
        mdd = self.mdd(node, agent)
        if kind == VERTEX:
            return t >= len(mdd) or len(mdd[t]) == 1
        return t < len(mdd) and mdd[t - 1] == {a} and mdd[t] == {b}

    def classify(self, node: CTNode) -> None:
        """Class of each conflict (MDD widths) and the node's heuristic value."""
        classes = []
        for t, kind, i, j, a, b in node.conflicts:
            ci = self.cardinal_for(node, i, t, a, b, kind)
            cj = self.cardinal_for(node, j, t, b, a, kind)
            classes.append(int(ci) + int(cj))
        node.classes = classes
        if self.cfg.heuristic != "none":
            node.h = self.heuristic(node, classes)

    def heuristic(self, node: CTNode, classes: list[int]) -> int:
        """CG, DG or WDG value of ``node`` (see :mod:`planners.grid.cbs_heuristics`)."""
        cardinal = {(c[2], c[3]) for c, k in zip(node.conflicts, classes, strict=True)
                    if k == _CARDINAL}
        if self.cfg.heuristic == "cg":
            return min_vertex_cover(cardinal)
        pairs = sorted({(c[2], c[3]) for c in node.conflicts})
        own = branch_constraints(node)
        weights: dict[tuple[int, int], int] = {}
        for i, j in pairs:
            key = (i, j, own.get(i, frozenset()), own.get(j, frozenset()))
            w = self.pairs.get(key)
            if w is None:
                w = int((i, j) in cardinal or dependent(self.nbrs, self.mdd(node, i),
                                                        self.mdd(node, j)))
                if w and self.cfg.heuristic == "wdg":
                    w = self.pair_increase(node, i, j, key[2] | key[3])
                self.pairs[key] = w
            if w:
                weights[(i, j)] = w
        if self.cfg.heuristic == "dg":
            return min_vertex_cover(set(weights))
        return min_weighted_vertex_cover(weights)

    def pair_increase(self, node: CTNode, i: int, j: int, own: frozenset[Constraint]) -> int:
        """Optimal two-agent cost increase of dependent ``i`` and ``j`` (at least 1).

        A small CBS (CG heuristic) on the pair under their branch constraints; past
        :data:`_PAIR_NODE_LIMIT` expansions its proved lower bound stands in.
        """
        self.stats["pair_searches"] += 1
        remap = {i: 0, j: 1}
        cons = tuple((remap[c[0]], *c[1:]) for c in sorted(own))
        sub = _Search(self.grid, [self.tasks[i], self.tasks[j]], [self.finals[i], self.finals[j]],
                      replace(self.cfg, heuristic="cg"), self.deadline)
        paths = [node.paths[i], node.paths[j]]
        sets = [node.sets[i], node.sets[j]]
        root = CTNode(None, cons, paths, sets, pair_conflicts(0, paths[0], sets[0], 1, paths[1],
                                                               sets[1]),
                      [node.mdds[i], node.mdds[j]])
        goal = sub.run(root, _PAIR_NODE_LIMIT)
        self.stats["low_level_expanded"] += sub.stats["low_level_expanded"]
        best = goal.cost if goal is not None else (1 << 30 if sub.exhausted else sub.lower)
        return max(1, int(best) - root.cost)

    def choose(self, node: CTNode) -> tuple[IdConflict, int]:
        if node.classes is None or not self.cfg.prioritize:
            return min(node.conflicts), _NON
        k = min(range(len(node.conflicts)),
                key=lambda x: (-node.classes[x], node.conflicts[x]))  # type: ignore[index]
        return node.conflicts[k], node.classes[k]

    def earliest(self) -> np.ndarray:
        """``(agents, N)`` BFS distances from each agent's start (unreachable: huge)."""
        if self._earliest is None:
            dist = self.grid.distances([task.start for task in self.tasks]).astype(np.int64)
            self._earliest = np.where(dist < 0, 1 << 40, dist)
        return self._earliest

    def sides(self, node: CTNode, conflict: IdConflict) -> list[tuple[int, tuple]]:
        """The agent to replan and the new constraints of each child of ``conflict``."""
        cfg = self.cfg
        if cfg.target_reasoning and is_target_conflict(conflict, node.paths, self.finals):
            self.stats["target_splits"] += 1
        else:
            found = None
            if self.corridors is not None:
                found = self.corridors.split(conflict, node.paths)
                kind = "corridor_splits"
            if found is None and cfg.rectangle_reasoning:
                found = rectangle_split(conflict, node.paths, self.grid.cells, self.grid.index,
                                        self.earliest())
                kind = "rectangle_splits"
            if found is not None:
                self.stats[kind] += 1
                return [(agent, tuple((agent, VERTEX, t, v, v) for v, t in cells))
                        for agent, cells in found]
        return [split(conflict, side, node.paths, self.finals, cfg.target_reasoning)
                for side in (0, 1)]

    def child(self, node: CTNode, agent: int, constraints: tuple[Constraint, ...]
              ) -> tuple[CTNode, int] | None:
        self.check_clock()  # bypasses expand a node again and again without popping the heap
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

    def run(self, root: CTNode, node_limit: int | None = None) -> CTNode | None:
        """Best-first from ``root``: the first conflict-free node, else ``None`` (the tree
        is exhausted, :attr:`exhausted`, or ``node_limit`` expansions were spent), with the
        best proved bound in :attr:`lower`.

        Raises:
            SearchTimeout: past the deadline.
        """
        self.exhausted = False
        if self.cat is not None and not self.cat_paths:
            for path in root.paths:
                self.cat.add(path)
            self.cat_paths = list(root.paths)
        seq = 0
        heap: list[tuple[int, int, int, CTNode]] = [(root.f, len(root.conflicts), 0, root)]
        while heap:
            if time.perf_counter() > self.deadline:
                raise SearchTimeout
            f, _, _, node = heapq.heappop(heap)
            self.lower = max(self.lower, float(f))
            while True:
                if not node.conflicts:
                    return node
                if node_limit is not None and self.expanded >= node_limit:
                    return None
                if self.use_mdd and node.classes is None:
                    self.classify(node)
                    if node.cost + node.h > node.f:
                        node.f = node.cost + node.h
                        if heap and heap[0][0] < node.f:
                            seq += 1
                            heapq.heappush(heap, (node.f, len(node.conflicts), -seq, node))
                            break
                conflict, klass = self.choose(node)
                self.expanded += 1
                kids = [k for k in (self.child(node, agent, cons)
                                    for agent, cons in self.sides(node, conflict)) if k]
                if self.cfg.bypass and klass != _CARDINAL and self.bypass(node, kids):
                    continue
                for kid, _ in kids:
                    kid.f = max(kid.cost, node.f)
                    seq += 1
                    heapq.heappush(heap, (kid.f, len(kid.conflicts), -seq, kid))
                break
        self.exhausted = True
        return None

    def bypass(self, node: CTNode, kids: list[tuple[CTNode, int]]) -> bool:
        for kid, agent in kids:
            if kid.cost == node.cost and len(kid.conflicts) < len(node.conflicts):
                node.paths[agent], node.sets[agent] = kid.paths[agent], kid.sets[agent]
                node.conflicts = kid.conflicts
                node.classes = None
                self.stats["bypasses"] += 1
                return True
        return False


def _solve(instance: Instance, config: CBSConfig, began: float, deadline: float) -> PlanResult:
    search = _Search(instance.grid, instance.tasks, instance.finals, config, deadline)
    search.lower = float(instance.lower_bound())
    try:
        root = search.root()
        if root is None:
            return make_result(instance, "cbs", PlanStatus.INFEASIBLE, began,
                               message="an agent has no path", stats=search.stats)
        goal = search.run(root)
    except SearchTimeout:
        return make_result(instance, "cbs", PlanStatus.TIMEOUT, began, nodes=search.expanded,
                           lower_bound=search.lower, message="time limit reached",
                           stats=search.stats)
    if goal is None:
        return make_result(instance, "cbs", PlanStatus.INFEASIBLE, began, nodes=search.expanded,
                           message="the constraint tree is exhausted", stats=search.stats)
    return make_result(instance, "cbs", PlanStatus.OPTIMAL, began, paths=goal.paths,
                       nodes=search.expanded, lower_bound=float(goal.cost), stats=search.stats)


def root_bound(instance: Instance, config: CBSConfig | None = None) -> tuple[int, int]:
    """The root node's cost and heuristic value under ``config`` (with no time limit).

    ``cost + h`` never exceeds the optimal sum of costs (the heuristics are admissible).

    Raises:
        InstanceError: if an agent has no path at all.
    """
    search = _Search(instance.grid, instance.tasks, instance.finals, config or CBSConfig(),
                     float("inf"))
    root = search.root()
    if root is None:
        raise InstanceError("an agent of the instance has no path; the root does not exist")
    if root.conflicts and search.cfg.heuristic != "none":
        search.classify(root)
    return root.cost, root.h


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
    return _solve(instance, config or CBSConfig(), began, began + time_limit)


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

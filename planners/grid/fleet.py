"""Large-fleet solvers: PIBT and LaCAM (Okumura et al. 2022; Okumura 2023).

**PIBT** (priority inheritance with backtracking) plans one time step for all agents at
once: agents pick, in priority order, the free neighbour closest to their goal; an agent that
wants a cell held by a lower-priority one lends it its priority, and if that one cannot move
away the first tries its next choice. Priorities grow while an agent is away from its goal,
so everyone eventually gets there in practice; PIBT alone is fast but incomplete.

**LaCAM** (lazy constraints addition search) is a complete search over configurations that
uses PIBT as its successor generator: each configuration lazily enumerates low-level
constraints ("agent i goes to cell u next"), and PIBT fills in the rest. Depth-first, it
usually finds a plan after about one PIBT rollout; if the instance has no plan, it exhausts
the (finite) configuration space and reports ``INFEASIBLE``.

Neither claims optimality. Both report the sum of single-agent shortest paths as
``lower_bound``, so ``sum_of_costs / lower_bound`` bounds the suboptimality of the plan.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planners.gc_pause import without_gc
from planners.grid.graph import GridMap
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.result import PlanResult, PlanStatus

_NONE = -1
_TIE_POOL = 4096


class _Pibt:
    """One-step PIBT over integer cells, reusing its occupancy arrays between calls."""

    def __init__(self, instance: Instance, rng: np.random.Generator):
        grid = instance.grid
        self.cands = [(*nb, v) for v, nb in enumerate(grid.nbrs4)]
        self.rows = [t.htabs for t in instance.tasks]
        self.dist: list[Sequence[int]] = []
        self.occ_now = [_NONE] * grid.n
        self.occ_next = [_NONE] * grid.n
        self.ties = rng.random(_TIE_POOL).tolist()
        self.tie_at = 0
        self.now: list[int] = []
        self.nxt: list[int] = []
        self.clash = False
        self.forced: set[int] = set()

    def step(self, config: Sequence[int], progress: Sequence[int], order: Sequence[int],
             fixed: Sequence[tuple[int, int]] = ()) -> list[int] | None:
        """The next configuration (``fixed`` agents forced to given cells), or ``None``.

        ``progress[i]`` is the number of goals agent ``i`` has reached; it heads for the next.
        """
        occ_now, occ_next = self.occ_now, self.occ_next
        self.dist = [rows[min(k, len(rows) - 1)] for rows, k in zip(self.rows, progress,
                                                                     strict=True)]
        self.now = list(config)
        self.nxt = nxt = [_NONE] * len(config)
        self.clash = False
        self.forced = {i for i, _ in fixed}
        for i, v in enumerate(config):
            occ_now[v] = i
        try:
            for i, u in fixed:
                if occ_next[u] != _NONE:
                    return None
                k = occ_now[u]
                if k != _NONE and k != i and nxt[k] == config[i]:
                    return None
                nxt[i] = u
                occ_next[u] = i
            for i in order:
                if nxt[i] == _NONE:
                    self.push(i)
            return None if self.clash else nxt
        finally:
            for v in config:
                occ_now[v] = _NONE
            for v in nxt:
                if v != _NONE:
                    occ_next[v] = _NONE

    def push(self, i: int) -> bool:
        occ_now, occ_next, nxt = self.occ_now, self.occ_next, self.nxt
        v = self.now[i]
        dist = self.dist[i]
        at, pool = self.tie_at, self.ties
        cands = self.cands[v]
        self.tie_at = (at + len(cands)) % (_TIE_POOL - 8)
        ranked = sorted(
            cands, key=lambda u: dist[u] + pool[at + cands.index(u)] * 0.5
            + (0.25 if occ_now[u] != _NONE and u != v else 0.0)
        )
        for u in ranked:
            if occ_next[u] != _NONE:
                continue
            k = occ_now[u]
            if k != _NONE and nxt[k] == v:
                continue
            occ_next[u] = i
            nxt[i] = u
            if k == _NONE or u == v:
                return True
            if nxt[k] == _NONE and not self.push(k):
                continue
            return True
        if occ_next[v] in self.forced:
            self.clash = True  # a forced (LaCAM-constrained) agent took the cell we stay on
        occ_next[v] = i
        nxt[i] = v
        return False


def _advance(instance: Instance, progress: Sequence[int], config: Sequence[int]) -> tuple:
    """Goals reached after moving to ``config``."""
    out = []
    for task, k, v in zip(instance.tasks, progress, config, strict=True):
        out.append(k + 1 if k < len(task.goals) and v == task.goals[k] else k)
    return tuple(out)


def _done(instance: Instance, progress: Sequence[int], config: Sequence[int]) -> list[bool]:
    return [k == len(t.goals) and v == t.goals[-1]
            for t, k, v in zip(instance.tasks, progress, config, strict=True)]


def _priorities(prev: list[float], done: list[bool]) -> list[float]:
    return [p % 1.0 if d else p + 1.0 for p, d in zip(prev, done, strict=True)]


def _order(priorities: list[float]) -> list[int]:
    return sorted(range(len(priorities)), key=lambda i: -priorities[i])


def _trimmed(configs: list[Sequence[int]], goals: Sequence[int]) -> list[list[int]]:
    paths = []
    for i, g in enumerate(goals):
        path = [c[i] for c in configs]
        end = len(path)
        while end > 1 and path[end - 1] == g and path[end - 2] == g:
            end -= 1
        paths.append(path[:end])
    return paths


def _status(cost: int, lower: float) -> PlanStatus:
    return PlanStatus.OPTIMAL if cost == lower else PlanStatus.SOLVED


@dataclass(frozen=True)
class PIBTConfig:
    """When a PIBT rollout gives up before its time limit."""

    max_steps: int | None = None
    """Time steps of the rollout (None: until the time limit)."""


@without_gc
def solve_pibt(instance: Instance, *, time_limit: float = 10.0, max_steps: int | None = None,
               rng: np.random.Generator | None = None) -> PlanResult:
    """PIBT rollout until every agent is on its goal, ``max_steps`` or the time limit."""
    began = time.perf_counter()
    failed = infeasible_result(instance, "pibt", began)
    if failed is not None:
        return failed
    rng = rng if rng is not None else np.random.default_rng(0)
    pibt = _Pibt(instance, rng)
    goals = tuple(instance.finals)
    limit = max_steps if max_steps is not None else 4 * instance.grid.n
    deadline = began + time_limit
    lower = float(instance.lower_bound())
    configs: list[Sequence[int]] = [tuple(instance.starts)]
    progress = tuple(t.first_k for t in instance.tasks)
    prio = [float(p) for p in rng.random(instance.n)]
    while not all(done := _done(instance, progress, configs[-1])):
        if len(configs) > limit or time.perf_counter() > deadline:
            return make_result(instance, "pibt", PlanStatus.TIMEOUT, began,
                               nodes=len(configs) - 1, lower_bound=lower,
                               message=f"agents not at their goals after {len(configs) - 1} steps")
        prio = _priorities(prio, done)
        nxt = pibt.step(configs[-1], progress, _order(prio))
        configs.append(tuple(nxt) if nxt is not None else configs[-1])
        progress = _advance(instance, progress, configs[-1])
    paths = _trimmed(configs, goals)
    cost = sum(len(p) - 1 for p in paths)
    return make_result(instance, "pibt", _status(cost, lower), began, paths=paths,
                       nodes=len(configs) - 1, lower_bound=lower)


class _LowNode:
    __slots__ = ("parent", "who", "where", "depth")

    def __init__(self, parent: _LowNode | None, who: int, where: int):
        self.parent, self.who, self.where = parent, who, where
        self.depth: int = 0 if parent is None else parent.depth + 1

    def pairs(self) -> list[tuple[int, int]]:
        out, node = [], self
        while node.parent is not None:
            out.append((node.who, node.where))
            node = node.parent
        return out[::-1]


class _HighNode:
    __slots__ = ("config", "progress", "parent", "priorities", "order", "tree")

    def __init__(self, config: tuple[int, ...], progress: tuple[int, ...],
                 parent: _HighNode | None, priorities: list[float]):
        self.config, self.progress = config, progress
        self.parent, self.priorities = parent, priorities
        self.order = _order(priorities)
        self.tree: deque[_LowNode] = deque([_LowNode(None, _NONE, _NONE)])


@without_gc
def solve_lacam(instance: Instance, *, time_limit: float = 10.0,
                rng: np.random.Generator | None = None) -> PlanResult:
    """LaCAM: complete, suboptimal; the first plan found is returned."""
    began = time.perf_counter()
    failed = infeasible_result(instance, "lacam", began)
    if failed is not None:
        return failed
    rng = rng if rng is not None else np.random.default_rng(0)
    pibt = _Pibt(instance, rng)
    nbrs = instance.grid.nbrs4
    goals = tuple(instance.finals)
    lower = float(instance.lower_bound())
    deadline = began + time_limit
    start = tuple(instance.starts)
    progress = tuple(t.first_k for t in instance.tasks)
    root = _HighNode(start, progress, None, _priorities([float(p) for p in rng.random(
        instance.n)], _done(instance, progress, start)))
    stack, explored = [root], {start + progress: root}
    expanded = 0
    while stack:
        if time.perf_counter() > deadline:
            return make_result(instance, "lacam", PlanStatus.TIMEOUT, began, nodes=expanded,
                               lower_bound=lower, message="time limit reached")
        node = stack[-1]
        done = _done(instance, node.progress, node.config)
        if all(done):
            configs: list[Sequence[int]] = []
            walk: _HighNode | None = node
            while walk is not None:
                configs.append(walk.config)
                walk = walk.parent
            paths = _trimmed(configs[::-1], goals)
            cost = sum(len(p) - 1 for p in paths)
            return make_result(instance, "lacam", _status(cost, lower), began, paths=paths,
                               nodes=expanded, lower_bound=lower,
                               stats={"explored": len(explored)})
        if not node.tree:
            stack.pop()
            continue
        low = node.tree.popleft()
        expanded += 1
        if low.depth < instance.n:
            who = node.order[low.depth]
            v = node.config[who]
            moves = [*nbrs[v], v]
            for k in rng.permutation(len(moves)).tolist():
                node.tree.append(_LowNode(low, who, moves[k]))
        nxt = pibt.step(node.config, node.progress, node.order, low.pairs())
        if nxt is None:
            continue
        config = tuple(nxt)
        reached = _advance(instance, node.progress, config)
        known = explored.get(config + reached)
        if known is not None:
            stack.append(known)
            continue
        child = _HighNode(config, reached, node,
                          _priorities(node.priorities, _done(instance, reached, config)))
        explored[config + reached] = child
        stack.append(child)
    return make_result(instance, "lacam", PlanStatus.INFEASIBLE, began, nodes=expanded,
                       lower_bound=lower, message="the configuration space is exhausted")


def _instance(grid: GridMap, starts: np.ndarray | Sequence[Sequence[int]],
              goals: np.ndarray | Sequence[Sequence[int]]) -> Instance:
    goal_arr = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    return Instance(grid, starts, [goal_arr[i : i + 1] for i in range(len(goal_arr))])


def lacam(grid: GridMap, starts: np.ndarray | Sequence[Sequence[int]],
          goals: np.ndarray | Sequence[Sequence[int]], *, time_limit: float = 10.0,
          rng: np.random.Generator | None = None) -> PlanResult:
    """LaCAM for agents with ``(n, 2)`` start and goal cells (see :func:`solve_lacam`)."""
    return solve_lacam(_instance(grid, starts, goals), time_limit=time_limit, rng=rng)


def pibt(grid: GridMap, starts: np.ndarray | Sequence[Sequence[int]],
         goals: np.ndarray | Sequence[Sequence[int]], *, time_limit: float = 10.0,
         rng: np.random.Generator | None = None) -> PlanResult:
    """PIBT for agents with ``(n, 2)`` start and goal cells (see :func:`solve_pibt`)."""
    return solve_pibt(_instance(grid, starts, goals), time_limit=time_limit, rng=rng)

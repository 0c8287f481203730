"""LaCAM: lazy constraints addition search for MAPF (Okumura, AAAI 2023; IJCAI 2023).

LaCAM is a complete depth-first search over configurations (one cell per agent) that uses
PIBT (:mod:`planners.grid.fleet_pibt`, with the swap operation of LaCAM3, Okumura AAMAS
2024) as its successor generator. Each configuration keeps a queue of low-level constraint
sets, generated lazily: the empty set first, then "the first agent in priority order goes
to cell u next" for each of its five moves in random order, then the same for the next agent
under each of those, and so on. Expanding a configuration pops one constraint set and lets
PIBT move everyone else. Configurations already seen are not created again but pushed back
on the stack (LaCAM2's re-insertion), so a livelock of PIBT turns into new constraints at
the configuration it keeps returning to.

Usually the first plan comes after about one PIBT rollout. A configuration is popped off the
stack once its constraint queue is exhausted, so on an instance with no plan the search ends
with every reachable configuration explored and reports ``INFEASIBLE``; the explored set is a
dict keyed by configuration tuples (with each agent's goal progress for goal sequences).
The plan is not optimal (LaCAM*'s refinement is not run); ``lower_bound`` is the sum of
single-agent shortest paths, so ``sum_of_costs / lower_bound`` bounds the suboptimality.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from planners.gc_pause import without_gc
from planners.grid.fleet_pibt import next_priorities, search_parts, service_order, solved_result
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.result import PlanResult, PlanStatus


class _Constraints:
    """A low-level node: agent ``who`` goes to ``where``, with the constraints of its parent."""

    __slots__ = ("parent", "who", "where", "depth")

    def __init__(self, parent: _Constraints | None, who: int, where: int):
        self.parent, self.who, self.where = parent, who, where
        self.depth: int = 0 if parent is None else parent.depth + 1

    def moves(self) -> list[tuple[int, int]]:
        """The ``(agent, cell)`` moves, root first."""
        out, node = [], self
        while node.parent is not None:
            out.append((node.who, node.where))
            node = node.parent
        return out[::-1]


class _Node:
    """A high-level node: a configuration, its goal progress, priorities and constraints."""

    __slots__ = ("config", "progress", "parent", "priorities", "order", "finished", "tree")

    def __init__(self, config: tuple[int, ...], progress: tuple[int, ...],
                 parent: _Node | None, priorities: np.ndarray, finished: bool):
        self.config, self.progress, self.parent = config, progress, parent
        self.priorities = priorities
        self.order = service_order(priorities)
        self.finished = finished
        self.tree: deque[_Constraints] = deque([_Constraints(None, -1, -1)])

    def configs(self) -> list[tuple[int, ...]]:
        """The configurations from the root to this node."""
        out = []
        node: _Node | None = self
        while node is not None:
            out.append(node.config)
            node = node.parent
        return out[::-1]


@without_gc
def solve_lacam(instance: Instance, *, time_limit: float = 10.0,
                rng: np.random.Generator | None = None) -> PlanResult:
    """LaCAM: complete and suboptimal; the first plan found is returned.

    Args:
        instance: the problem (goal sequences are visited in order).
        time_limit: wall-clock seconds.
        rng: randomness of PIBT's tie-breaks and of the constraint order (default: seeded
            with 0); the same generator state gives the same plan.

    Returns:
        ``SOLVED`` (or ``OPTIMAL``) with the plan, ``TIMEOUT``, or ``INFEASIBLE`` on a cheap
        proof (:meth:`Instance.infeasibility`) or once the configuration space is exhausted.
    """
    began = time.perf_counter()
    failed = infeasible_result(instance, "lacam", began)
    if failed is not None:
        return failed
    pibt, goals, rng = search_parts(instance, rng)
    nbrs = instance.grid.nbrs4
    n = instance.n
    deadline = began + time_limit
    start: tuple[int, ...] = tuple(instance.starts)
    root = _Node(start, goals.start, None, goals.initial_priorities(start, goals.start),
                 bool(goals.done(goals.start, start).all()))
    stack, explored = [root], {goals.key(start, goals.start): root}
    expanded = 0
    while stack:
        if time.perf_counter() > deadline:
            return make_result(instance, "lacam", PlanStatus.TIMEOUT, began, nodes=expanded,
                               lower_bound=float(instance.lower_bound()),
                               message="time limit reached",
                               stats={"explored": float(len(explored))})
        node = stack[-1]
        if node.finished:
            return solved_result(instance, "lacam", node.configs(), began, expanded,
                                 {"explored": float(len(explored)), "swaps": float(pibt.swaps)})
        if not node.tree:
            stack.pop()
            continue
        low = node.tree.popleft()
        expanded += 1
        if low.depth < n:
            who = node.order[low.depth]
            here = node.config[who]
            moves = [*nbrs[here], here]
            for k in rng.permutation(len(moves)).tolist():
                node.tree.append(_Constraints(low, who, moves[k]))
        goal, dist = goals.targets(node.progress)
        nxt = pibt.step(node.config, goal, dist, node.order, low.moves())
        if nxt is None:
            continue
        config = tuple(nxt)
        progress = goals.advance(node.progress, config)
        key = goals.key(config, progress)
        known = explored.get(key)
        if known is not None:
            stack.append(known)
            continue
        done = goals.done(progress, config)
        child = _Node(config, progress, node, next_priorities(node.priorities, done),
                      bool(done.all()))
        explored[key] = child
        stack.append(child)
    return make_result(instance, "lacam", PlanStatus.INFEASIBLE, began, nodes=expanded,
                       lower_bound=float(instance.lower_bound()),
                       message="the configuration space is exhausted")

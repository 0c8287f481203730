"""Prioritized planning with a reservation table (Erdmann & Lozano-Perez 1987; Silver 2005).

Agents are planned one after another with safe-interval path planning (SIPP, Phillips &
Likhachev 2011); each avoids the cells, moves and parked goals of the agents planned before
it. Fast and usually good, but incomplete: an order can fail (a parked vehicle walls off a
later one), so several orders are tried. The first is by increasing path length (short trips
park early and are rarely crossed later, so few agents wait); after a failure the agent that
failed moves to the front (a random permutation from the given ``np.random.Generator`` when
it already was first). A plan found is valid and reported as ``SOLVED`` (``OPTIMAL`` if it
meets the bound) with the sum of the single-agent optima as its lower bound.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from planners.gc_pause import without_gc
from planners.grid.graph import GridMap
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.grid.sipp import Reservations, sipp
from planners.grid.spacetime import SearchTimeout
from planners.result import PlanResult, PlanStatus


def plan_in_order(
    instance: Instance, order: Sequence[int], deadline: float, stats: dict[str, float]
) -> list[list[int]] | int:
    """Paths for every agent planned in ``order``, or the agent that found no path.

    Raises:
        SearchTimeout: when the deadline passes.
    """
    grid = instance.grid
    res = Reservations(grid.n)
    paths: list[list[int]] = [[] for _ in range(instance.n)]
    for agent in order:
        if time.perf_counter() > deadline:  # SIPP checks only every so many expansions
            raise SearchTimeout
        path = sipp(grid.nbrs4, instance.tasks[agent], res, deadline, stats)
        if path is None:
            return agent
        paths[agent] = path
        res.add_path(path)
    return paths


def prioritized(
    grid: GridMap,
    starts: np.ndarray | Sequence[Sequence[int]],
    goals: np.ndarray | Sequence[Sequence[int]],
    *,
    time_limit: float = 60.0,
    rng: np.random.Generator | None = None,
) -> PlanResult:
    """Prioritized planning for agents with ``(n, 2)`` start and goal cells."""
    goal_arr = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    instance = Instance(grid, starts, [goal_arr[i : i + 1] for i in range(len(goal_arr))])
    return solve_prioritized(instance, time_limit=time_limit, rng=rng)


@without_gc
def solve_prioritized(
    instance: Instance,
    *,
    time_limit: float = 60.0,
    rng: np.random.Generator | None = None,
) -> PlanResult:
    """Prioritized planning on a prepared :class:`Instance`, retrying orders until the limit."""
    began = time.perf_counter()
    solver = "pp"
    failed = infeasible_result(instance, solver, began)
    if failed is not None:
        return failed
    rng = rng if rng is not None else np.random.default_rng(0)
    deadline = began + time_limit
    stats: dict[str, float] = {"orders_tried": 0, "low_level_expanded": 0}
    lengths = [t.h(t.start, t.first_k) for t in instance.tasks]
    order = sorted(range(instance.n), key=lambda i: lengths[i])
    lower = float(instance.lower_bound())
    try:
        while True:
            stats["orders_tried"] += 1
            paths = plan_in_order(instance, order, deadline, stats)
            if not isinstance(paths, int):
                cost = sum(len(p) - 1 for p in paths)
                status = PlanStatus.OPTIMAL if cost == lower else PlanStatus.SOLVED
                return make_result(instance, solver, status, began, paths=paths,
                                   nodes=int(stats["low_level_expanded"]), lower_bound=lower,
                                   stats=stats)
            if time.perf_counter() > deadline:
                raise SearchTimeout
            failed_agent = paths
            if order[0] == failed_agent:
                order = [int(i) for i in rng.permutation(instance.n)]
            else:
                order = [failed_agent, *(i for i in order if i != failed_agent)]
    except SearchTimeout:
        return make_result(instance, solver, PlanStatus.TIMEOUT, began,
                           nodes=int(stats["low_level_expanded"]), lower_bound=lower,
                           message="no priority order succeeded before the time limit",
                           stats=stats)

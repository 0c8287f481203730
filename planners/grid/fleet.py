"""Large-fleet solvers on agent cells: PIBT and LaCAM (Okumura et al. 2022; Okumura 2023).

The searches work on an :class:`~planners.grid.instance.Instance`: :func:`solve_pibt`
(:mod:`planners.grid.fleet_pibt`, PIBT with LaCAM3's swap operation, fast and incomplete) and
:func:`solve_lacam` (:mod:`planners.grid.fleet_lacam`, complete, with PIBT as its successor
generator). :func:`pibt` and :func:`lacam` take ``(n, 2)`` start and goal cells instead.
Neither claims optimality; both report the sum of single-agent shortest paths as
``lower_bound``, so ``sum_of_costs / lower_bound`` bounds the suboptimality of the plan.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planners.grid.fleet_lacam import solve_lacam
from planners.grid.fleet_pibt import PIBTConfig, solve_pibt
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.result import PlanResult

__all__ = ["PIBTConfig", "lacam", "pibt", "solve_lacam", "solve_pibt"]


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

"""One entry point for every grid solver, by name (what the CLI and the benchmark use).

========== ================================================ =================================
name       method                                           guarantee
========== ================================================ =================================
astar      A* (Hart et al. 1968), one agent, 4/8-connected  optimal
cbs        CBS with ICBS/CG improvements (Sharon 2015)      optimal sum of costs, or timeout
ecbs       ECBS, focal search at both levels (Barer 2014)   cost <= w * optimum, bound given
pp         prioritized planning with SIPP, restarts         valid plan, lower bound reported
lacam      LaCAM (Okumura 2023)                             complete; valid plan, lower bound
pibt       PIBT (Okumura et al. 2022)                       valid plan if it finishes
========== ================================================ =================================
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, get_args

import numpy as np

from planners.checks import check_time_limit, check_weight
from planners.errors import InstanceError
from planners.grid.astar import astar
from planners.grid.cbs import CBSConfig, solve_cbs
from planners.grid.ecbs import solve_ecbs
from planners.grid.fleet import solve_lacam, solve_pibt
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.grid.prioritized import solve_prioritized
from planners.result import PlanResult

SolverName = Literal["astar", "cbs", "ecbs", "pp", "lacam", "pibt"]
"""The grid solvers of :func:`solve`."""
SOLVERS: tuple[SolverName, ...] = get_args(SolverName)
"""Names accepted by :func:`solve`."""


def solve(
    grid: GridMap,
    starts: np.ndarray | Sequence[Sequence[int]],
    goals: np.ndarray | Sequence[Sequence[int]],
    *,
    solver: str = "cbs",
    time_limit: float = 60.0,
    connectivity: int = 4,
    rng: np.random.Generator | None = None,
    cbs_config: CBSConfig | None = None,
    weight: float = 1.5,
) -> PlanResult:
    """Solve a MAPF instance with ``(n, 2)`` start and goal cells ``(col, row)``.

    Args:
        grid: the lattice.
        starts: start cells.
        goals: goal cells.
        solver: one of :data:`SOLVERS`.
        time_limit: wall-clock budget in seconds.
        connectivity: 4, or 8 for single-agent ``astar``.
        rng: randomness of ``pp``, ``lacam`` and ``pibt``.
        cbs_config: CBS improvements to use (all by default).
        weight: the ECBS suboptimality bound ``w``.

    Raises:
        InstanceError: unknown solver, a time limit or weight out of range (see
            :mod:`planners.checks`), bad cells, or A* / 8-connectivity with several agents.
    """
    if solver not in SOLVERS:
        raise InstanceError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    check_time_limit(time_limit)
    check_weight(weight)
    start_arr = np.asarray(starts, dtype=np.int64).reshape(-1, 2)
    goal_arr = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    if solver == "astar" or connectivity != 4:
        if solver not in ("astar", "cbs") or len(start_arr) != 1 or len(goal_arr) != 1:
            raise InstanceError("astar and 8-connectivity solve exactly one agent")
        return astar(grid, start_arr[0], goal_arr[0], connectivity=connectivity,
                     time_limit=time_limit)
    instance = Instance(grid, start_arr, [goal_arr[i : i + 1] for i in range(len(goal_arr))])
    if solver == "cbs":
        return solve_cbs(instance, time_limit=time_limit, config=cbs_config)
    if solver == "ecbs":
        return solve_ecbs(instance, time_limit=time_limit, weight=weight)
    if solver == "pp":
        return solve_prioritized(instance, time_limit=time_limit, rng=rng, solver="pp")
    if solver == "lacam":
        return solve_lacam(instance, time_limit=time_limit, rng=rng)
    return solve_pibt(instance, time_limit=time_limit, rng=rng)

"""One entry point for every grid planner, by its registry name (what the CLI uses).

The planners, what they solve and what they guarantee are the entries of
:mod:`planners.registry` (rendered in ``docs/planners.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from planners.checks import check_time_limit
from planners.errors import InstanceError
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.registry import planner
from planners.result import PlanResult


def solve(
    grid: GridMap,
    starts: np.ndarray | Sequence[Sequence[int]],
    goals: np.ndarray | Sequence[Sequence[int]],
    *,
    solver: str = "cbs",
    time_limit: float = 60.0,
    rng: np.random.Generator | None = None,
    config: Any = None,
) -> PlanResult:
    """Solve a MAPF instance with ``(n, 2)`` start and goal cells ``(col, row)``.

    Args:
        grid: the lattice.
        starts: start cells.
        goals: goal cells.
        solver: a name of :func:`planners.registry.planner_names`.
        time_limit: wall-clock budget in seconds.
        rng: randomness of the randomised planners (default: seeded with 0).
        config: the planner's config dataclass (default: its defaults), e.g.
            ``ECBSConfig(weight=2.0)``.

    Raises:
        InstanceError: unknown solver, a config of another planner, a time limit out of
            range (see :mod:`planners.checks`), bad cells, or several agents for a
            single-agent planner.
    """
    entry = planner(solver)
    check_time_limit(time_limit)
    config = entry.config() if config is None else config
    if not isinstance(config, entry.config):
        raise InstanceError(f"solver {solver!r} takes a {entry.config.__name__}, got "
                            f"{type(config).__name__}")
    start_arr = np.asarray(starts, dtype=np.int64).reshape(-1, 2)
    goal_arr = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    instance = Instance(grid, start_arr, [goal_arr[i : i + 1] for i in range(len(goal_arr))])
    if instance.n > 1 and not entry.capabilities.solves("fleet"):
        raise InstanceError(f"{solver} plans one agent, got {instance.n}; choose a fleet "
                            "planner")
    rng = rng if rng is not None else np.random.default_rng(0)
    return entry.solve(instance, config, time_limit=time_limit, rng=rng)

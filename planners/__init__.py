"""Classical planners for warehouse vehicles: grid A*, CBS, large-fleet solvers, cargo tours.

Every planner takes a time limit and returns a frozen :class:`PlanResult` (status, paths as
``(T, 2)`` ``(col, row)`` arrays, sum of costs, makespan, lower bound, nodes, runtime); bad
input raises a :class:`PlannerError`. :mod:`planners.registry` names every planner, with
what it solves and guarantees (rendered in ``docs/planners.md``).
"""

from __future__ import annotations

from planners.actions import actions_to_paths, paths_to_actions
from planners.errors import InstanceError, PathError, PlannerError, ScenarioFileError
from planners.grid import (
    CBSConfig,
    GridMap,
    TourAssignment,
    TourResult,
    assign_tours,
    astar,
    cbs,
    ecbs,
    first_conflict,
    free_space_graph,
    lacam,
    pibt,
    plan_cargo_tours,
    prioritized,
)
from planners.registry import PlannerEntry, planner, planner_names, register, tour_planners
from planners.result import PlanResult, PlanStatus
from planners.solvers import solve
from warehouse.extras import VERSION

__version__ = VERSION

__all__ = [
    "CBSConfig",
    "GridMap",
    "InstanceError",
    "PathError",
    "PlanResult",
    "PlanStatus",
    "PlannerEntry",
    "PlannerError",
    "ScenarioFileError",
    "TourAssignment",
    "TourResult",
    "actions_to_paths",
    "assign_tours",
    "astar",
    "cbs",
    "ecbs",
    "first_conflict",
    "free_space_graph",
    "lacam",
    "paths_to_actions",
    "pibt",
    "plan_cargo_tours",
    "planner",
    "planner_names",
    "prioritized",
    "register",
    "solve",
    "tour_planners",
]

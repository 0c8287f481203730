"""Grid planners on the 4-connected lattice (8-connected for single-agent A*)."""

from __future__ import annotations

from planners.grid.assign import TourAssignment, assign_tours
from planners.grid.astar import AStarConfig, astar
from planners.grid.auto import AutoConfig, solve_auto
from planners.grid.cbs import CBSConfig, cbs, solve_cbs
from planners.grid.conflicts import Conflict, first_conflict
from planners.grid.ecbs import ECBSConfig, ecbs, solve_ecbs
from planners.grid.fleet import PIBTConfig, lacam, pibt, solve_lacam, solve_pibt
from planners.grid.graph import GridMap, free_space_graph
from planners.grid.instance import Instance
from planners.grid.prioritized import prioritized, solve_prioritized
from planners.grid.tours import TourResult, plan_cargo_tours

__all__ = [
    "AStarConfig",
    "AutoConfig",
    "CBSConfig",
    "Conflict",
    "ECBSConfig",
    "GridMap",
    "Instance",
    "PIBTConfig",
    "TourAssignment",
    "TourResult",
    "assign_tours",
    "astar",
    "cbs",
    "ecbs",
    "first_conflict",
    "free_space_graph",
    "lacam",
    "pibt",
    "plan_cargo_tours",
    "prioritized",
    "solve_auto",
    "solve_cbs",
    "solve_ecbs",
    "solve_lacam",
    "solve_pibt",
    "solve_prioritized",
]

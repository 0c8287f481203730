"""Sampling-planner expert tours for both motion models: paths to actions, space-time timing.

See ``docs/planners.md`` (Expert tours from the sampling planners).
"""

from __future__ import annotations

from planners.continuous.fleet import ContinuousPlan, plan_ompl_tours
from planners.continuous.lattice import path_to_cells, path_to_lattice_actions
from planners.continuous.model import FreeSpace, Unicycle
from planners.continuous.timing import schedule
from planners.continuous.tracker import track_path

__all__ = [
    "ContinuousPlan",
    "FreeSpace",
    "Unicycle",
    "path_to_cells",
    "path_to_lattice_actions",
    "plan_ompl_tours",
    "schedule",
    "track_path",
]

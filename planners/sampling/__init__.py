"""Sampling-based planners for one vehicle: OMPL with FCL validity checks, and a
visibility-graph shortest path as their yardstick. See ``docs/planners.md``.
"""

from __future__ import annotations

from planners.sampling.path import SampledPath, path_length
from planners.sampling.planner import (
    SAMPLING_PLANNERS,
    STATE_SPACES,
    SamplingPlannerName,
    StateSpace,
    plan_path,
)
from planners.sampling.roadmap import prm_roadmap
from planners.sampling.visibility import visibility_shortest_path

__all__ = [
    "SAMPLING_PLANNERS",
    "STATE_SPACES",
    "SampledPath",
    "SamplingPlannerName",
    "StateSpace",
    "path_length",
    "plan_path",
    "prm_roadmap",
    "visibility_shortest_path",
]

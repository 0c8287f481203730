"""The result of a sampling planner: :class:`SampledPath`, and :func:`path_length`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from planners.errors import InstanceError
from planners.result import PlanStatus

Points = np.ndarray
"""A ``(T, 2)`` float array of ``(x, y)`` metres, or ``(T, 3)`` of ``(x, y, heading)``."""


def path_length(points: np.ndarray) -> float:
    """Length in metres of the polyline through the ``(x, y)`` columns of ``points``."""
    xy = np.asarray(points, dtype=np.float64).reshape(len(points), -1)[:, :2]
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


@dataclass(frozen=True)
class SampledPath:
    """What :func:`~planners.sampling.plan_path` returns.

    Attributes:
        status: ``SOLVED`` for an exact solution that passed the FCL re-check; ``TIMEOUT``
            when none was found in time (an OMPL approximate solution counts as none);
            ``INFEASIBLE`` when the start or goal is invalid or provably disconnected.
        planner: the OMPL planner's name in :data:`~planners.sampling.SAMPLING_PLANNERS`.
        motion: ``disc``, ``reeds_shepp`` or ``dubins``.
        points: read-only; ``(T, 2)`` waypoints joined by straight segments for ``disc``,
            ``(T, 3)`` poses ``(x, y, heading)`` densely along the curves otherwise;
            empty unless solved.
        length: metres travelled along the path (along the curves for the unicycle motions);
            ``None`` unless solved.
        runtime_s: wall time of the whole call, seconds.
        message: why the planner stopped when not solved.
        stats: counters: ``validity_checks``, ``motion_checks``, ``fcl_queries``,
            ``planner_states`` and the ``solve_s`` / ``simplify_s`` split of the runtime.
    """

    status: PlanStatus
    planner: str
    motion: str
    points: Points = field(default_factory=lambda: np.zeros((0, 2)))
    length: float | None = None
    runtime_s: float = 0.0
    message: str = ""
    stats: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        width = 2 if self.motion == "disc" else 3
        points = np.array(self.points, dtype=np.float64).reshape(-1, width)
        if self.status.solved and (len(points) == 0 or self.length is None):
            raise InstanceError("a solved SampledPath needs its points and length")
        points.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready view; ``path`` lists ``[x, y]`` (or ``[x, y, heading]``) points."""
        return {
            "status": self.status.value,
            "planner": self.planner,
            "motion": self.motion,
            "length": self.length,
            "runtime_s": round(self.runtime_s, 6),
            "message": self.message,
            "path": self.points.tolist(),
            "stats": dict(self.stats),
        }

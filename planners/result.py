"""Typed planner results: :class:`PlanStatus` and the frozen :class:`PlanResult`.

Cost conventions follow the MovingAI MAPF benchmark (Stern et al. 2019): a path lists a
vehicle's cell at every time step from its start (``t = 0``) to its last arrival at its
(final) goal, after which the vehicle stays there; its cost is that arrival time, the sum of
costs adds these up and the makespan is the largest.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from planners.errors import InstanceError

Path = np.ndarray
"""A ``(T, 2)`` int64 array: the ``(col, row)`` cell at each time step ``0 .. T - 1``."""


class PlanStatus(enum.Enum):
    """How a planner ended."""

    OPTIMAL = "optimal"
    """A plan was found and proved optimal for the planner's objective."""
    SOLVED = "solved"
    """A valid plan was found; optimality is not claimed (see ``lower_bound``)."""
    TIMEOUT = "timeout"
    """The time limit ran out before a plan was found (the instance may be solvable)."""
    INFEASIBLE = "infeasible"
    """The instance has no valid plan (proved)."""

    @property
    def solved(self) -> bool:
        """True for ``OPTIMAL`` and ``SOLVED``: the result carries paths."""
        return self in (PlanStatus.OPTIMAL, PlanStatus.SOLVED)


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns.

    Attributes:
        status: how the planner ended.
        solver: name of the planner (``astar``, ``cbs``, ``lacam`` ...).
        paths: one ``(T_i, 2)`` int64 array of ``(col, row)`` cells per vehicle, read-only;
            empty unless ``status.solved``.
        sum_of_costs: sum of the path costs (for 8-connected A*, the geometric length);
            ``None`` unless solved.
        makespan: the largest path cost; ``None`` unless solved.
        lower_bound: a proved lower bound on the optimal sum of costs, when known.
        nodes_expanded: search nodes expanded (high-level nodes for CBS, configurations for
            LaCAM, time steps for PIBT, states for A*).
        runtime_s: wall time spent, in seconds.
        message: why the planner stopped, for timeouts and infeasible instances.
        stats: further counters (low-level expansions, generated nodes, ...).
    """

    status: PlanStatus
    solver: str
    paths: tuple[Path, ...] = ()
    sum_of_costs: float | None = None
    makespan: int | None = None
    lower_bound: float | None = None
    nodes_expanded: int = 0
    runtime_s: float = 0.0
    message: str = ""
    stats: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        frozen = []
        for i, path in enumerate(self.paths):
            arr = np.array(path, dtype=np.int64)
            if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) == 0:
                raise InstanceError(f"path {i} must be a non-empty (T, 2) array, got {arr.shape}")
            arr.setflags(write=False)
            frozen.append(arr)
        object.__setattr__(self, "paths", tuple(frozen))
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))
        if self.status.solved and self.sum_of_costs is None:
            raise InstanceError(f"a {self.status.value} result needs its sum_of_costs")

    @property
    def suboptimality(self) -> float | None:
        """``sum_of_costs / lower_bound`` when both are known (an upper bound on the gap)."""
        if self.sum_of_costs is None or not self.lower_bound:
            return None
        return self.sum_of_costs / self.lower_bound

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready view; paths become lists of ``[x, y]`` (x = column, y = row)."""
        return {
            "status": self.status.value,
            "solver": self.solver,
            "sum_of_costs": _number(self.sum_of_costs),
            "makespan": self.makespan,
            "lower_bound": _number(self.lower_bound),
            "runtime_s": round(self.runtime_s, 6),
            "nodes_expanded": self.nodes_expanded,
            "message": self.message,
            "paths": [path.tolist() for path in self.paths],
        }


def _number(value: float | None) -> float | int | None:
    if value is None:
        return None
    return int(value) if float(value).is_integer() else float(value)


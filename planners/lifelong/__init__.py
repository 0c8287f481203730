"""Controllers for lifelong (never-ending) multi-vehicle operation on a grid lattice.

Vehicles get goals continually; the environment decides them and steps the world, and calls
a :class:`LifelongPlanner` once per step for the joint action. Every planner takes the
shield's inputs (a :class:`~planners.shield.frame.Frame`, flat cells, flat goals with ``-1``
for none, and :class:`~planners.shield.frame.GoalDistances`) and never searches the map for
distances itself.

=====  ========================================================================================
name   what runs
=====  ========================================================================================
rhcr   Rolling-Horizon Collision Resolution (Li et al. 2021): windowed prioritized planning
       every ``period`` steps (:mod:`~planners.lifelong.rhcr`)
pibt   PIBT (Okumura et al. 2022) each step over distance-field preferences, through the
       CS-PIBT shield (:mod:`~planners.lifelong.pibt`)
=====  ========================================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Protocol

import numpy as np

from planners.errors import InstanceError
from planners.lifelong.pibt import GuidedPIBT, GuidedPIBTConfig
from planners.lifelong.rhcr import RHCR, RHCRConfig
from planners.shield.frame import Frame, GoalDistances


class LifelongPlanner(Protocol):
    """A per-step controller of a fleet with never-ending goals."""

    name: str

    def reset(self, n_vehicles: int) -> None:
        """Start a new episode of ``n_vehicles``."""

    def __call__(self, frame: Frame, cells: np.ndarray, goals: np.ndarray,
                 distances: GoalDistances) -> np.ndarray:
        """``(n,)`` int64 actions 0..4 for this step.

        Args:
            frame: the lattice.
            cells: ``(n,)`` flat cells of the vehicles now.
            goals: ``(n,)`` flat goal cells, ``-1`` for a vehicle with no goal (it should
                stay out of the way).
            distances: each vehicle's distance field to its goal.
        """
        ...

    @property
    def stats(self) -> dict[str, float]:
        """Counters of the episode so far (e.g. replans, planning_seconds, fallbacks)."""
        ...


@dataclass(frozen=True)
class LifelongEntry:
    """One lifelong planner.

    Attributes:
        name: its name in every command and result.
        planner: the class; ``planner(config)`` is a fresh controller.
        config: its frozen config dataclass; ``config()`` is the default.
        summary: what runs, in one line.
    """

    name: str
    planner: type
    config: type
    summary: str


LIFELONG_PLANNERS: dict[str, LifelongEntry] = {e.name: e for e in (
    LifelongEntry("rhcr", RHCR, RHCRConfig,
                  "RHCR (Li et al. 2021): windowed prioritized planning every period steps"),
    LifelongEntry("pibt", GuidedPIBT, GuidedPIBTConfig,
                  "PIBT (Okumura et al. 2022) over distance fields, each step"),
)}
"""Every lifelong planner by name."""


def make_lifelong_planner(name: str, **options: Any) -> LifelongPlanner:
    """A fresh planner ``name`` configured with ``options`` (fields of its config).

    Raises:
        InstanceError: an unknown name (naming the planners) or option (naming its
            options), or an invalid option value.
    """
    entry = LIFELONG_PLANNERS.get(name)
    if entry is None:
        raise InstanceError(f"unknown lifelong planner {name!r}; choose one of "
                            f"{', '.join(LIFELONG_PLANNERS)}")
    allowed = [f.name for f in fields(entry.config)]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InstanceError(f"lifelong planner {name!r} has no option "
                            f"{', '.join(map(repr, unknown))}; its options are "
                            f"{', '.join(allowed)}")
    planner: LifelongPlanner = entry.planner(entry.config(**options))
    return planner


__all__ = ["LIFELONG_PLANNERS", "RHCR", "GuidedPIBT", "GuidedPIBTConfig", "LifelongEntry",
           "LifelongPlanner", "RHCRConfig", "make_lifelong_planner"]

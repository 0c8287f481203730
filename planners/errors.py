"""Errors raised by the planners package; all derive from :class:`PlannerError`.

A planner that cannot find a plan does not raise: timeouts and infeasible instances are
statuses of :class:`~planners.result.PlanResult`. These errors mean the input was wrong.
"""

from __future__ import annotations


class PlannerError(ValueError):
    """Root of every error the planners package raises on bad input."""


class InstanceError(PlannerError):
    """A planning instance is malformed: a cell off the grid or blocked, mismatched arrays."""


class ScenarioFileError(PlannerError):
    """A MovingAI ``.scen`` or ``.map`` file is malformed; the message names file and line."""


class PathError(PlannerError):
    """A path cannot be turned into env actions (a jump longer than one lattice move)."""

"""Collision shields: a decentralised policy's proposals made collision-free by a planner.

A shield takes the vehicles' cells, the grid (:class:`~planners.shield.frame.Frame`) and
each vehicle's preferences over the five actions, and returns a joint action the engine
executes without a vertex, swap or obstacle conflict. It never sees a network: ``sdrl``
turns a policy's logits into preferences (:mod:`sdrl.deploy.controller`).

========  =================================================================================
name      what runs
========  =================================================================================
none      the policy's own actions; the engine's resolution counts their collisions
naive     a conflicting move becomes a wait (:mod:`~planners.shield.naive`)
pibt      CS-PIBT with the swap operation (:mod:`~planners.shield.pibt`), with the
          deadlock fallback of :mod:`~planners.shield.fallback`
========  =================================================================================
"""

from __future__ import annotations

from typing import Literal

from planners.shield.fallback import FallbackConfig, Progress, shield_priorities
from planners.shield.frame import Frame, GoalDistances
from planners.shield.naive import naive_shield
from planners.shield.pibt import PIBTShield

ShieldName = Literal["none", "naive", "pibt"]
SHIELDS: dict[str, str] = {
    "none": "the policy's own actions (the engine counts their collisions)",
    "naive": "a conflicting move becomes a wait",
    "pibt": "CS-PIBT with the swap operation and the deadlock fallback",
}
"""Every shield by name, with what it does (``--shield`` choices read this table)."""

__all__ = ["SHIELDS", "FallbackConfig", "Frame", "GoalDistances", "PIBTShield", "Progress",
           "ShieldName", "naive_shield", "shield_priorities"]

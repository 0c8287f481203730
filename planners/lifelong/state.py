"""What both lifelong controllers keep between steps: input checks and the goal clock.

:func:`check_step` validates one step's inputs (cheaply: array shapes, distinct free
cells, goals in range) with errors that name the vehicle. :class:`GoalClock` counts, per
vehicle, the steps since it last reached a goal or got a new one: PIBT's priority and
RHCR's planning order both rise with it, so a vehicle kept waiting is served sooner.
"""

from __future__ import annotations

import numpy as np

from planners.errors import InstanceError
from planners.shield.frame import Frame, GoalDistances

NO_GOAL = -1
"""The goal of a vehicle with nothing to do: it should stay out of the others' way."""


def check_step(frame: Frame, cells: np.ndarray, goals: np.ndarray,
               distances: GoalDistances) -> tuple[np.ndarray, np.ndarray]:
    """``cells`` and ``goals`` as ``(n,)`` int64 arrays, checked against each other.

    Raises:
        InstanceError: mismatched lengths, a vehicle off the frame or on a blocked cell,
            two vehicles in one cell, a goal that is neither ``-1`` nor a free cell, or a
            distance table without a field for every vehicle.
    """
    cells = np.asarray(cells, dtype=np.int64).ravel()
    goals = np.asarray(goals, dtype=np.int64).ravel()
    size = frame.free.size
    if goals.shape != cells.shape or np.shape(distances.rows) != cells.shape:
        raise InstanceError(f"cells, goals and distances.rows must have one entry per vehicle, "
                            f"got {cells.size}, {goals.size} and {np.size(distances.rows)}")
    if distances.cells != size:
        raise InstanceError(f"distance fields have {distances.cells} cells, the frame has "
                            f"{size}: build them on this frame")
    off = (cells < 0) | (cells >= size)
    off[~off] = ~frame.free[cells[~off]]
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise InstanceError(f"vehicle {i} is at cell {int(cells[i])}, which is not a free "
                            f"cell of the frame")
    order = np.sort(cells)
    if order.size > 1 and (order[1:] == order[:-1]).any():
        shared = int(order[1:][order[1:] == order[:-1]][0])
        who = np.flatnonzero(cells == shared).tolist()
        raise InstanceError(f"vehicles {who} share cell {shared}; cells must be distinct")
    inside = (goals >= 0) & (goals < size)
    bad = ~inside & (goals != NO_GOAL)
    bad[inside] = ~frame.free[goals[inside]]
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InstanceError(f"vehicle {i} has goal {int(goals[i])}: a goal is a free cell "
                            f"or {NO_GOAL} (no goal)")
    return cells, goals


class GoalClock:
    """Steps since each vehicle last reached its goal or was given a new one."""

    def __init__(self, n: int):
        self.since = np.zeros(n, dtype=np.int64)
        self.goals = np.full(n, NO_GOAL - 1, dtype=np.int64)

    def update(self, cells: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Advance one step to the vehicles' ``cells`` and ``goals``; the new counts."""
        fresh = (goals != self.goals) | (cells == goals)
        self.since = np.where(fresh, 0, self.since + 1)
        self.goals = goals.copy()
        return self.since


def sized(n_vehicles: int, now: int, name: str) -> None:
    """Raise unless a step's ``now`` vehicles are the ``n_vehicles`` of the episode."""
    if now != n_vehicles:
        raise InstanceError(f"{name} was reset for {n_vehicles} vehicles but got {now}; call "
                            f"reset({now}) at the start of the episode")

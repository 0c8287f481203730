"""The naive shield: a vehicle whose move would collide waits instead.

This is exactly the engine's own resolution applied before the step: a move into a blocked
cell becomes a wait, then vehicles that would end in one cell or swap cells wait, until no
conflict is left (:func:`warehouse.conflicts.resolve_conflicts`). It is the baseline the
PIBT shield is measured against: collision-free too, but it never moves a vehicle out of
another's way.
"""

from __future__ import annotations

import numpy as np

from warehouse.actions import MOVES, WAIT
from warehouse.conflicts import resolve_conflicts


def naive_shield(free: np.ndarray, stride: int, cells: np.ndarray,
                 actions: np.ndarray) -> np.ndarray:
    """``(B, n)`` int64 actions with every conflicting move replaced by a wait.

    Args:
        free: ``(B, cells)`` bool free masks of the envs' frames (blocked border).
        stride: cells per row of the frames.
        cells: ``(B, n)`` flat cells of the vehicles.
        actions: ``(B, n)`` the proposed actions.
    """
    actions = np.asarray(actions, dtype=np.int64)
    target = cells + (MOVES[:, 1] * stride + MOVES[:, 0])[actions]
    target = np.where(np.take_along_axis(free, target, axis=1), target, cells)
    not_self = ~np.eye(cells.shape[1], dtype=bool)[None]
    target, _ = resolve_conflicts(cells, target, not_self)
    return np.where(target == cells, WAIT, actions)

"""Vehicle-vehicle conflicts on the lattice: MAPF's vertex and swap conflicts, batched."""

from __future__ import annotations

import numpy as np


def resolve_conflicts(
    current: np.ndarray, target: np.ndarray, not_self: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Keep vehicles in a vertex or swap conflict where they are, until none is left.

    Two vehicles that would end in one cell, or swap cells, both stay; a vehicle bumped back
    can block the one behind it, so this repeats (at most ``n`` rounds).

    Args:
        current: ``(B, n)`` flat cells the vehicles stand in.
        target: ``(B, n)`` flat cells they would end in.
        not_self: ``(1, n, n)`` bool, False on the diagonal.

    Returns:
        ``(target, hit)``: the cells they end in, and which vehicles collided.
    """
    hit = np.zeros(target.shape, dtype=bool)
    for _ in range(target.shape[1]):
        vertex = (target[:, :, None] == target[:, None, :]) & not_self
        swap = (
            (target[:, :, None] == current[:, None, :])
            & (target[:, None, :] == current[:, :, None])
            & not_self
        )
        conflict = (vertex | swap).any(axis=2)
        if not conflict.any():
            break
        hit |= conflict
        target = np.where(conflict, current, target)
    return target, hit

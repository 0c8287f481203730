"""Shortest-path distances on the 4-connected lattice, as batched numpy wavefronts."""

from __future__ import annotations

import numpy as np

UNREACHABLE = -1
"""Distance value of a cell that cannot be reached."""
FAR = 30000
"""Distance the env stores for collected cargo and unreachable cells (fits int16 tables)."""


def bfs_distances(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """4-connected step distances from each source cell, all sources expanded at once.

    Args:
        free: ``(rows, cols)`` bool, True where a vehicle may stand.
        sources: ``(S, 2)`` int cells as ``(col, row)``; each must be free.

    Returns:
        ``(S, rows, cols)`` int32 distances, ``UNREACHABLE`` where no path exists.
    """
    rows, cols = free.shape
    sources = np.asarray(sources, dtype=np.int64).reshape(-1, 2)
    count = len(sources)
    dist = np.full((count, rows, cols), UNREACHABLE, dtype=np.int32)
    frontier = np.zeros((count, rows, cols), dtype=bool)
    frontier[np.arange(count), sources[:, 1], sources[:, 0]] = True
    frontier &= free[None]
    step = 0
    while frontier.any():
        dist[frontier] = step
        grown = np.zeros_like(frontier)
        grown[:, 1:, :] |= frontier[:, :-1, :]
        grown[:, :-1, :] |= frontier[:, 1:, :]
        grown[:, :, 1:] |= frontier[:, :, :-1]
        grown[:, :, :-1] |= frontier[:, :, 1:]
        frontier = grown & free[None] & (dist == UNREACHABLE)
        step += 1
    return dist


def reachable_from(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` bool: cells reachable from any of the ``(S, 2)`` source cells."""
    return (bfs_distances(free, sources) != UNREACHABLE).any(axis=0)

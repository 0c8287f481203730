"""Shortest-path distances on the 4-connected lattice, as batched numpy wavefronts."""

from __future__ import annotations

import numpy as np

UNREACHABLE = -1
"""Distance value of a cell that cannot be reached."""
FAR = 30000
"""Distance the env stores for collected cargo and unreachable cells (fits int16 tables)."""


_ALL_LANES = np.uint64(0xFFFF_FFFF_FFFF_FFFF)


def bfs_distances(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """4-connected step distances from each source cell, all sources expanded at once.

    Bit-parallel: source ``s`` is bit ``s % 64`` of word ``s // 64`` of every cell, so one
    wavefront step of up to 64 sources is a handful of whole-grid operations on ``uint64``
    words. The distance of a cell is written in binary as it is reached: bit ``p`` of its
    distance plane ``p`` is set when the step number has bit ``p``, and the planes are
    unpacked once at the end.

    Args:
        free: ``(rows, cols)`` bool, True where a vehicle may stand.
        sources: ``(S, 2)`` int cells as ``(col, row)``; each must be free.

    Returns:
        ``(S, rows, cols)`` int32 distances, ``UNREACHABLE`` where no path exists.
    """
    rows, cols = free.shape
    sources = np.asarray(sources, dtype=np.int64).reshape(-1, 2)
    count = len(sources)
    words = max(1, -(-count // 64))
    lane = np.arange(count)
    mask = np.where(free, _ALL_LANES, np.uint64(0))
    frontier = np.zeros((words, rows, cols), dtype=np.uint64)
    np.bitwise_or.at(frontier, (lane // 64, sources[:, 1], sources[:, 0]),
                     np.left_shift(np.uint64(1), (lane % 64).astype(np.uint64)))
    frontier &= mask
    unreached = mask & ~frontier
    planes: list[np.ndarray] = []
    grown = np.empty_like(frontier)
    step = 0
    while True:
        grown[:, :-1, :] = frontier[:, 1:, :]
        grown[:, -1, :] = 0
        grown[:, 1:, :] |= frontier[:, :-1, :]
        grown[:, :, 1:] |= frontier[:, :, :-1]
        grown[:, :, :-1] |= frontier[:, :, 1:]
        grown &= unreached
        if not grown.any():
            break
        step += 1
        unreached ^= grown
        for bit in range(step.bit_length()):
            if bit == len(planes):
                planes.append(np.zeros_like(frontier))
            if (step >> bit) & 1:
                planes[bit] |= grown
        frontier, grown = grown, frontier
    lanes = 64 if words > 1 else count
    dist = np.zeros((words, rows, cols, lanes), dtype=np.int32)
    for bit, plane in enumerate(planes):
        dist |= _lanes(plane, lanes).astype(np.int32) << bit
    dist[_lanes(unreached | ~mask, lanes).astype(bool)] = UNREACHABLE
    return np.moveaxis(dist, 3, 1).reshape(words * lanes, rows, cols)[:count]


def _lanes(words: np.ndarray, lanes: int) -> np.ndarray:
    """``(W, rows, cols)`` uint64 bit sets as ``(W, rows, cols, lanes)`` uint8 bits."""
    as_bytes = words.view(np.uint8).reshape(*words.shape, 8)
    return np.unpackbits(as_bytes, axis=3, count=lanes, bitorder="little")


def reachable_from(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` bool: cells reachable from any of the ``(S, 2)`` source cells.

    One boolean wavefront from all sources at once (reachability needs no distances).
    """
    sources = np.asarray(sources, dtype=np.int64).reshape(-1, 2)
    reached = np.zeros(free.shape, dtype=bool)
    reached[sources[:, 1], sources[:, 0]] = True
    reached &= free
    frontier = reached.copy()
    grown = np.empty_like(frontier)
    while frontier.any():
        grown[:-1] = frontier[1:]
        grown[-1] = False
        grown[1:] |= frontier[:-1]
        grown[:, 1:] |= frontier[:, :-1]
        grown[:, :-1] |= frontier[:, 1:]
        grown &= free
        grown &= ~reached
        reached |= grown
        frontier, grown = grown, frontier
    return reached


def padded_distances(
    free: np.ndarray, sources: np.ndarray, pad: int, padded_cols: int, cells: int
) -> np.ndarray:
    """``(S, cells)`` int16 rows of :func:`bfs_distances` in an engine's padded frame (the
    grid at offset ``pad``), ``FAR`` where a cell is unreachable or outside ``free``."""
    rows, cols = free.shape
    dist = bfs_distances(free, sources)
    dist[dist == UNREACHABLE] = FAR
    table = np.full((len(dist), cells), FAR, dtype=np.int16)
    table.reshape(len(dist), -1, padded_cols)[:, pad : pad + rows, pad : pad + cols] = dist
    return table

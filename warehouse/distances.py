"""Shortest-path distances on the 4-connected lattice, as bit-parallel wavefronts.

``perf/distances_bench.py`` (``python tools/bench.py distances``) times them against scipy's
compiled breadth-first search on maps from 16 x 16 to 256 x 256 cells.
"""

from __future__ import annotations

from functools import reduce
from operator import or_

import numpy as np

UNREACHABLE = -1
"""Distance value of a cell that cannot be reached."""
FAR = 30000
"""Distance the env stores for collected cargo and unreachable cells (fits int16 tables)."""


_INT_BITS = 1 << 17
"""Bits of one integer wavefront: sources share an integer while their grid copies fit."""
_LANES_FROM = 16
"""Fewest sources expanded bit-parallel in words (fewer: as integers)."""
_LANE_CELLS = 1 << 15
"""Most flat cells expanded in words (more: as integers, whose cost stops at the frontier's
last row while a word step costs the whole grid)."""
_HISTORY_BYTES = 1 << 21
"""Bytes of wavefront history kept between folds into the distance planes (cache-sized)."""


def bfs_distances(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """4-connected step distances from each source cell.

    The grid is flattened with a wall column and a wall row on each side, so the four
    moves are the flat offsets ``+-1`` and ``+-(cols + 1)``, and expanded level by level in
    one of two ways, by size. As Python integers (:func:`_int_wavefront`), a bit per cell, the
    sources of a group on copies of the grid side by side in one integer of at most
    ``_INT_BITS`` bits: a step is five big-integer operations and no array call. Or, from
    ``_LANES_FROM`` sources on grids too large to put 64 copies in one integer but of at
    most ``_LANE_CELLS`` flat cells (:func:`_lane_wavefront`), bit-parallel over sources:
    source ``s`` of a group of up to 64 is bit ``s`` of a ``uint8`` to ``uint64`` word per
    cell. Either way the distance of a cell is written in binary: bit ``p`` of distance
    plane ``p`` is set when the step that reaches the cell has bit ``p``, and the planes are
    unpacked once at the end (:func:`_decode`).

    Args:
        free: ``(rows, cols)`` bool, True where a vehicle may stand.
        sources: ``(S, 2)`` int cells as ``(col, row)``; a source that is not free reaches
            nothing (its whole field is ``UNREACHABLE``).

    Returns:
        ``(S, rows, cols)`` int32 distances, ``UNREACHABLE`` where no path exists.
    """
    rows, cols = free.shape
    sources = np.asarray(sources, dtype=np.int64).reshape(-1, 2)
    width = cols + 1
    flat = np.zeros((rows + 2, width), dtype=bool)
    flat[1:-1, :cols] = free
    mask = flat.ravel()
    starts = (sources[:, 1] + 1) * width + sources[:, 0]
    out = np.empty((len(sources), rows, cols), dtype=np.int32)
    per_int = max(1, _INT_BITS // len(mask))
    lanes = len(sources) >= _LANES_FROM and per_int < 64 and len(mask) <= _LANE_CELLS
    step = 64 if lanes else per_int
    for first in range(0, len(sources), step):
        group = starts[first : first + step]
        if lanes:
            planes, unreached = _lane_wavefront(mask, group, width)
            dist = _decode(planes, unreached).T
        else:
            dist = _decode(*_int_wavefront(mask, group, width))
        out[first : first + len(group)] = dist.reshape(-1, rows + 2, width)[:, 1:-1, :cols]
    return out


def _int_wavefront(mask: np.ndarray, starts: np.ndarray, width: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Sources' wavefronts as one Python integer, a bit per cell of a copy of the flat
    ``mask`` per source (the wall rows keep the copies apart).

    A step is five big-integer operations: with ``a = f | f << (width + 1)`` the four
    neighbours of the frontier ``f`` are ``(a | a << (width - 1)) >> width``. The steps'
    new cells are folded into the distance planes at the end, by pairs: plane ``p`` is the
    union of the odd blocks of ``2**p`` consecutive steps.

    Returns:
        ``(P, L, n)`` uint8 distance-plane bits and ``(L, n)`` uint8 unreached cells.
    """
    size = len(mask)
    total = len(starts) * size
    nbytes = -(-total // 8)
    unreached = int.from_bytes(np.packbits(np.tile(mask, len(starts)), bitorder="little"),
                               "little")
    frontier = sum(1 << (i * size + int(start)) for i, start in enumerate(starts)) & unreached
    unreached ^= frontier
    layers = [frontier]
    while frontier:
        ahead = frontier | (frontier << (width + 1))
        frontier = ((ahead | (ahead << (width - 1))) >> width) & unreached
        unreached ^= frontier
        layers.append(frontier)
    planes: list[int] = []
    blocks = layers  # blocks[i]: the cells of steps [i * 2**bit, (i + 1) * 2**bit)
    while len(blocks) > 1:
        planes.append(reduce(or_, blocks[1::2]))
        blocks = [a | b for a, b in zip(blocks[::2], blocks[1::2], strict=False)
                  ] + blocks[len(blocks) & ~1 :]
    raw = b"".join(plane.to_bytes(nbytes, "little") for plane in (*planes, unreached))
    bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8).reshape(-1, nbytes), axis=1,
                         count=total, bitorder="little").reshape(-1, len(starts), size)
    return bits[:-1], bits[-1] | ~mask


def _lane_wavefront(mask: np.ndarray, starts: np.ndarray, width: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Up to 64 sources' wavefronts over the flat ``mask``, one bit per source in each cell.

    Steps are written into a history of ``2**j`` rows, each history holding the steps of an
    aligned block, and folded into the distance planes when it is full (:func:`_fold`), so
    a step is six whole-grid operations whatever its number.

    Returns:
        ``(P, n, L)`` uint8 distance-plane bits and ``(n, L)`` uint8 unreached cells, for
        ``L = len(starts)`` lanes.
    """
    lanes, size = len(starts), len(mask)
    kind = np.dtype(f"uint{max(8, 1 << (lanes - 1).bit_length())}")
    free = np.where(mask, ~kind.type(0), kind.type(0))
    rows = _HISTORY_BYTES // (size * kind.itemsize)
    history = np.zeros((1 << max(1, min(6, rows.bit_length() - 1)), size), dtype=kind)
    frontier = np.zeros(size, dtype=kind)
    np.bitwise_or.at(frontier, starts, np.left_shift(1, np.arange(lanes)).astype(kind))
    frontier &= free
    unreached = free ^ frontier
    saved = np.empty_like(frontier)
    planes: list[np.ndarray] = []
    inner = slice(width, size - width)
    base, row = 0, 1  # history[0] stays empty for step 0: the sources have distance 0
    while True:
        grown = history[row]
        np.bitwise_or(frontier[width - 1 : -width - 1], frontier[width + 1 : size - width + 1],
                      out=grown[inner])
        grown[inner] |= frontier[: -2 * width]
        grown[inner] |= frontier[2 * width :]
        grown &= unreached
        done = not grown.any()
        unreached ^= grown
        row += 1
        if done or row == len(history):
            _fold(history[:row], base, planes)
            if done:
                break
            np.copyto(saved, grown)
            frontier, base, row = saved, base + len(history), 0
        else:
            frontier = grown
    words = np.stack([*planes, unreached]).view(np.uint8).reshape(-1, size, kind.itemsize)
    bits = np.unpackbits(words, axis=2, count=lanes, bitorder="little")
    return bits[:-1], bits[-1] | ~mask[:, None]


def _fold(history: np.ndarray, base: int, planes: list[np.ndarray]) -> None:
    """OR the cells first reached at steps ``base + i`` (``history[i]``) into ``planes``.

    ``base`` is a multiple of a power of two at least ``len(history)``, so below that power
    a step's bits are its row's: plane ``p`` gets the odd blocks of ``2**p`` rows, merged by
    pairs level by level; above it every row has ``base``'s bits.
    """
    blocks, bit = history, 0
    while len(blocks) > 1:
        if bit == len(planes):
            planes.append(np.zeros_like(history[0]))
        planes[bit] |= np.bitwise_or.reduce(blocks[1::2], axis=0)
        even = len(blocks) & ~1
        merged = blocks[0:even:2] | blocks[1:even:2]
        blocks = np.concatenate([merged, blocks[even:]]) if len(blocks) % 2 else merged
        bit += 1
    rest = base >> bit
    while rest:
        if bit == len(planes):
            planes.append(np.zeros_like(history[0]))
        if rest & 1:
            planes[bit] |= blocks[0]
        rest, bit = rest >> 1, bit + 1


def _decode(planes: np.ndarray, unreached: np.ndarray) -> np.ndarray:
    """int32 distances from ``(P, *shape)`` uint8 plane bits, ``UNREACHABLE`` where the
    uint8 0/1 mask ``unreached`` of ``shape`` is set (no plane has a bit there)."""
    kind = np.uint8 if len(planes) <= 8 else np.uint16 if len(planes) <= 16 else np.uint32
    dist = np.zeros(unreached.shape, dtype=kind)
    shifted = np.empty_like(dist)
    for bit, plane in enumerate(planes):
        np.left_shift(plane, kind(bit), out=shifted)
        dist |= shifted
    return np.subtract(dist, unreached, dtype=np.int32)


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

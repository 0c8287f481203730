"""The rack-and-aisle family: rows of racks, aisles, cross aisles, a border and a loading area.

The layout is built with the racks' long axis along the grid rows (``rack_axis="x"``) and
transposed for ``"y"``. Free space is connected by construction: every rack spans the full
depth of its rack row, so each free cell of a rack row lies in a free segment across the row
that reaches an aisle or the border, and every aisle runs into the border. Pillars keep
that: each stands on a cell whose eight neighbours are free and stay free, so a path through
it can go round it.
"""

from __future__ import annotations

import numpy as np

from warehouse.generate.cells import touching
from warehouse.generate.params import RackParams, Side

_TRANSPOSED_SIDE: dict[Side, Side] = {
    "north": "west", "south": "east", "west": "north", "east": "south",
}
"""The side a station lands on when the world is transposed (rows become columns)."""


def rack_grid(
    rng: np.random.Generator, params: RackParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blocked cells, start zone and cargo zone of a rack warehouse, as ``(rows, cols)`` masks.

    The start zone is the loading area; the cargo zone is every free cell with a rack as a
    4-neighbour (a rack face).
    """
    transpose = params.rack_axis == "y"
    rows, cols = (params.width, params.height) if transpose else (params.height, params.width)
    side = _TRANSPOSED_SIDE[params.station_side] if transpose else params.station_side
    station = _band((rows, cols), side, params.station_depth)
    top = params.border + (params.station_depth if side == "north" else 0)
    left = params.border + (params.station_depth if side == "west" else 0)
    along, across = params.rack_area()
    row_of, n_rows = _rack_rows(rng, params, across)
    column_of, n_columns = _rack_columns(rng, params, along)
    present = _present(rng, params.missing_racks, n_rows, n_columns)
    on_rack = (row_of[:, None] >= 0) & (column_of[None, :] >= 0)
    standing = present[row_of[:, None], column_of[None, :]]  # -1 wraps, masked by on_rack
    racks = np.zeros((rows, cols), dtype=bool)
    racks[top:top + across, left:left + along] = on_rack & standing
    pillars = _pillars(rng, params.pillars, racks, station)
    blocked = racks | pillars
    start, cargo = station, touching(racks) & ~blocked
    if transpose:
        return blocked.T, start.T, cargo.T
    return blocked, start, cargo


def _band(shape: tuple[int, int], side: Side, depth: int) -> np.ndarray:
    """The cells within ``depth`` of one side of the world."""
    rows, cols = shape
    band = np.zeros(shape, dtype=bool)
    if side == "north":
        band[:depth] = True
    elif side == "south":
        band[rows - depth:] = True
    elif side == "west":
        band[:, :depth] = True
    else:
        band[:, cols - depth:] = True
    return band


def _rack_rows(
    rng: np.random.Generator, params: RackParams, across: int
) -> tuple[np.ndarray, int]:
    """Rack row index of each line across the rack area (-1 on aisles and slack), and the
    number of rack rows; the rows sit at a random offset inside the slack."""
    pitch = params.rack_depth + params.aisle_width
    count = (across + params.aisle_width) // pitch
    slack = across - (count * pitch - params.aisle_width)
    offset = int(rng.integers(0, slack + 1))
    line = np.arange(across) - offset
    row = line // pitch
    inside = (line >= 0) & (line % pitch < params.rack_depth) & (row < count)
    return np.where(inside, row, -1), count


def _rack_columns(
    rng: np.random.Generator, params: RackParams, along: int
) -> tuple[np.ndarray, int]:
    """Rack column index of each line along the rack area (-1 on cross aisles and slack),
    and the number of rack columns; the columns sit at a random offset inside the slack."""
    jitter = params.rack_length_jitter
    most = along // (params.rack_length - jitter) + 1
    lengths = params.rack_length + rng.integers(-jitter, jitter + 1, size=most)
    gaps = np.where(np.arange(1, most + 1) % params.cross_aisle_every == 0,
                    params.cross_aisle_width, 0)
    starts = np.concatenate([[0], np.cumsum(lengths + gaps)[:-1]])
    ends = starts + lengths
    count = int((ends <= along).sum())  # validation makes the first rack fit
    shift = int(rng.integers(0, along - int(ends[count - 1]) + 1))
    starts, ends = starts[:count] + shift, ends[:count] + shift
    line = np.arange(along)
    column = np.searchsorted(starts, line, side="right") - 1
    inside = (column >= 0) & (line < ends[np.maximum(column, 0)])
    return np.where(inside, column, -1), count


def _present(
    rng: np.random.Generator, missing: float, n_rows: int, n_columns: int
) -> np.ndarray:
    """``(n_rows, n_columns)`` bool: which racks stand (a fixed fraction is left out)."""
    total = n_rows * n_columns
    present = np.ones(total, dtype=bool)
    present[rng.permutation(total)[: int(missing * total)]] = False
    return present.reshape(n_rows, n_columns)


def _pillars(
    rng: np.random.Generator, count: int, racks: np.ndarray, station: np.ndarray
) -> np.ndarray:
    """Up to ``count`` pillar cells off racks and station, each with its eight neighbours in
    the world, off racks and free of other pillars."""
    pillars = np.zeros_like(racks)
    if count == 0:
        return pillars
    rows, cols = racks.shape
    padded = np.ones((rows + 2, cols + 2), dtype=bool)  # the world's edge blocks the ring too
    padded[1:-1, 1:-1] = racks
    windows = np.lib.stride_tricks.sliding_window_view(padded, (3, 3))
    open_floor = ~windows.any(axis=(2, 3)) & ~station
    near = np.zeros((rows + 2, cols + 2), dtype=bool)  # a pillar or its ring, padded by 1
    placed = 0
    for cell in rng.permutation(np.flatnonzero(open_floor)).tolist():
        r, c = divmod(cell, cols)
        if near[r + 1, c + 1]:
            continue
        pillars[r, c] = True
        near[r:r + 3, c:c + 3] = True
        placed += 1
        if placed == count:
            break
    return pillars

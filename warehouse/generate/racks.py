"""The rack-and-aisle family: rows of racks, aisles, cross aisles, a border and a loading area.

The layout is built with the racks' long axis along the grid rows (``rack_axis="x"``) and
transposed for ``"y"``. Free space is connected by construction: every rack spans the full
depth of its rack row, so each free cell of a rack row lies in a free segment across the row
that reaches an aisle or the border, and every aisle runs into the border. Pillars keep
that: each stands on a cell whose eight neighbours are free and stay free, so a path through
it can go round it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from warehouse.errors import ConfigError
from warehouse.generate.cells import touching
from warehouse.generate.params import Side, check_at_least, check_size

_TRANSPOSED_SIDE: dict[Side, Side] = {
    "north": "west", "south": "east", "west": "north", "east": "south",
}
"""The side a station lands on when the world is transposed (rows become columns)."""


@dataclass(frozen=True)
class RackParams:
    """Rows of racks with aisles, cross aisles, a border corridor and a loading area.

    The shape of MovingAI's warehouse maps and of real pick-and-place floors. Racks stand end
    to end in rows along rack_axis, a cross aisle after every few; a free corridor runs
    around them and vehicles start in a loading area along one side. Per seed, the rack
    lengths, the missing racks, the offset of the rack area in its slack and the pillars vary.
    """

    family: Literal["racks"] = field(default="racks", init=False)
    """Family tag (fixed)."""
    width: int = 32
    """World width in cells (12..256)."""
    height: int = 32
    """World height in cells (12..256)."""
    rack_length: int = 4
    """Cells of a rack along its long axis (the direction of the aisles)."""
    rack_length_jitter: int = 1
    """Per column of racks the length varies by up to this many cells (aligned cross aisles)."""
    rack_depth: int = 2
    """Cells of a rack across its long axis (2: a rack faced from both aisles)."""
    aisle_width: int = 1
    """Cells between two rows of racks."""
    cross_aisle_every: int = 2
    """Racks standing end to end between two cross aisles."""
    cross_aisle_width: int = 2
    """Cells of a cross aisle (across the rows)."""
    border: int = 1
    """Cells of the free corridor around the rack area (at least 1, so every aisle meets it)."""
    station_side: Side = "south"
    """Side of the world along which the loading area lies (north is row 0)."""
    station_depth: int = 2
    """Depth in cells of the loading area (all along station_side), where vehicles start."""
    missing_racks: float = 0.1
    """Fraction of the racks left out (rounded down), chosen per seed; in [0, 0.9]."""
    pillars: int = 0
    """1-cell pillars on open floor, each ringed by free cells so none cuts a path; best effort:
    when fewer fit, the layout has those and a warning says how many."""
    rack_axis: Literal["x", "y"] = "x"
    """Direction of the racks' long axis and of the aisles (x: along rows)."""

    def __post_init__(self) -> None:
        name = type(self).__name__
        check_size(name, self.width, self.height)
        for field_name, low in (("rack_length", 1), ("rack_depth", 1), ("aisle_width", 1),
                                ("cross_aisle_every", 1), ("cross_aisle_width", 1),
                                ("border", 1), ("station_depth", 1), ("pillars", 0),
                                ("rack_length_jitter", 0)):
            check_at_least(name, field_name, getattr(self, field_name), low)
        if self.rack_length_jitter >= self.rack_length:
            raise ConfigError(
                f"{name}.rack_length_jitter is {self.rack_length_jitter}; keep it below "
                f"rack_length ({self.rack_length}) so every rack has a cell"
            )
        if not 0.0 <= self.missing_racks <= 0.9:
            raise ConfigError(f"{name}.missing_racks is {self.missing_racks}; use 0 to 0.9")
        along, across = self.rack_area()
        longest = self.rack_length + self.rack_length_jitter
        if longest > along:
            raise ConfigError(
                f"{name}.rack_length is {self.rack_length}: with rack_length_jitter "
                f"{self.rack_length_jitter} a rack is up to {longest} cells, more than the "
                f"{along} cells that border and station_depth leave along the {self.rack_axis} "
                "axis; shorten the racks or enlarge the world"
            )
        if self.rack_depth > across:
            raise ConfigError(
                f"{name}.rack_depth is {self.rack_depth}: more than the {across} cells that "
                "border and station_depth leave across the rows; make racks shallower or "
                "enlarge the world"
            )

    def rack_area(self) -> tuple[int, int]:
        """Cells ``(along, across)`` the racks' long axis left for racks by border and
        loading area."""
        along, across = (self.width, self.height) if self.rack_axis == "x" else (
            self.height, self.width)
        station_across = self.station_side in (("north", "south") if self.rack_axis == "x"
                                               else ("east", "west"))
        along -= 2 * self.border + (0 if station_across else self.station_depth)
        across -= 2 * self.border + (self.station_depth if station_across else 0)
        return along, across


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
    if placed < count:
        warnings.warn(
            f"RackParams.pillars is {count} but only {placed} fit on this layout's open floor "
            "(each needs its eight neighbours free, off racks and the loading area); ask for "
            f"at most {placed} or enlarge the world",
            stacklevel=2,
        )
    return pillars

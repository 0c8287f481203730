"""What a shield sees: a lattice as flat cells with a blocked border, and goal distances.

A :class:`Frame` is the free-cell mask of one warehouse as a flat array whose rows hold
``stride`` cells, with at least one blocked cell on every side, so that the five moves of
:mod:`warehouse.actions` are the fixed offsets :attr:`Frame.moves` and a move off the map
lands on a blocked cell without bounds checks. The engine's padded frame is one
(:meth:`Frame.from_padded`); :meth:`Frame.from_grid` pads a plain ``(rows, cols)`` grid.

:class:`GoalDistances` gives each vehicle's shortest-path distance to its goal at any cell:
row ``rows[i]`` of a flat ``table`` holds vehicle ``i``'s field, as the engine's geodesic
tables are laid out, or fields computed here by breadth-first search (:meth:`from_goals`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.errors import InstanceError
from warehouse.actions import MOVES
from warehouse.distances import padded_distances


@dataclass(frozen=True)
class Frame:
    """A lattice as flat cells: ``free[u]`` for every cell ``u``, rows of ``stride`` cells.

    Attributes:
        free: ``(cells,)`` bool, True where a vehicle may stand; every cell within one move
            of a free cell must exist (a blocked border).
        stride: cells per row.
    """

    free: np.ndarray
    stride: int

    def __post_init__(self) -> None:
        if self.free.ndim != 1 or self.free.dtype != bool:
            raise InstanceError(f"a frame's free mask is a flat bool array, got "
                                f"{self.free.dtype} of shape {self.free.shape}")
        if self.stride < 3 or self.free.size % self.stride:
            raise InstanceError(f"stride {self.stride} does not divide a frame of "
                                f"{self.free.size} cells into rows")
        grid = self.free.reshape(-1, self.stride)
        if grid[0].any() or grid[-1].any() or grid[:, 0].any() or grid[:, -1].any():
            raise InstanceError("a frame needs a blocked border (pad the grid by one cell)")

    @property
    def moves(self) -> np.ndarray:
        """``(5,)`` flat offsets of the actions wait, north, east, south, west."""
        return MOVES[:, 1] * self.stride + MOVES[:, 0]

    @classmethod
    def from_grid(cls, free: np.ndarray) -> Frame:
        """The frame of a ``(rows, cols)`` bool grid, padded by one blocked cell."""
        grid = np.asarray(free, dtype=bool)
        if grid.ndim != 2:
            raise InstanceError(f"a grid is a 2-D bool array, got shape {grid.shape}")
        return cls(np.pad(grid, 1, constant_values=False).ravel(), grid.shape[1] + 2)

    @classmethod
    def from_padded(cls, free: np.ndarray, stride: int) -> Frame:
        """A frame over cells already padded (the engine's ``static_of(env) == FREE``)."""
        return cls(np.ascontiguousarray(free, dtype=bool), stride)

    def flat(self, cells: np.ndarray) -> np.ndarray:
        """``(n, 2)`` ``(col, row)`` cells of a :meth:`from_grid` frame to flat cells."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        return (cells[:, 1] + 1) * self.stride + cells[:, 0] + 1

    def degree(self, cell: int) -> int:
        """Free 4-neighbours of a cell."""
        free = self.free
        return int(free[cell - self.stride]) + int(free[cell + 1]) + int(
            free[cell + self.stride]) + int(free[cell - 1])

    def neighbours(self, cell: int) -> list[int]:
        """The free 4-neighbours of a cell (north, east, south, west order)."""
        free = self.free
        return [u for u in (cell - self.stride, cell + 1, cell + self.stride, cell - 1)
                if free[u]]


@dataclass(frozen=True)
class GoalDistances:
    """Vehicle ``i``'s distance to its goal at cell ``u`` is ``table[rows[i] * cells + u]``
    (``FAR`` where unreachable).

    Attributes:
        table: flat distance fields, ``cells`` entries each.
        rows: ``(n,)`` the field of each vehicle.
        cells: the frame's cell count.
    """

    table: np.ndarray
    rows: np.ndarray
    cells: int

    @classmethod
    def from_goals(cls, frame: Frame, goals: np.ndarray) -> GoalDistances:
        """Breadth-first fields of ``(n,)`` flat goal cells of ``frame``."""
        goals = np.asarray(goals, dtype=np.int64)
        grid = frame.free.reshape(-1, frame.stride)
        row, col = np.divmod(goals, frame.stride)
        inner = grid[1:-1, 1:-1]
        sources = np.stack([col - 1, row - 1], axis=1)
        table = padded_distances(inner, sources, 1, frame.stride, frame.free.size)
        return cls(table.ravel(), np.arange(len(goals)), frame.free.size)

    def at(self, cells: np.ndarray) -> np.ndarray:
        """``(n, m)`` int64 distances of each vehicle at its ``(n, m)`` cells."""
        index = self.rows[:, None] * self.cells + cells
        return self.table[index].astype(np.int64)

    def of(self, vehicle: int, cell: int) -> int:
        """One vehicle's distance at one cell."""
        return int(self.table[int(self.rows[vehicle]) * self.cells + cell])

"""The lattice as planners see it: free cells, integer ids and neighbour tables.

A :class:`GridMap` numbers the free cells of an occupancy grid ``0 .. N - 1`` (row-major) and
precomputes their 4- and 8-connected neighbour tables as tuples (what tight Python loops
index fastest) and as arrays (for numpy wavefronts). Eight-connected moves follow the
MovingAI convention: a diagonal costs sqrt(2) and may not cut a corner, so both orthogonal
cells beside it must be free. :func:`free_space_graph` exports the same lattice as a
``networkx.Graph`` for analysis.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from functools import cached_property

import networkx as nx
import numpy as np

from planners.errors import InstanceError
from warehouse.distances import bfs_distances
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Layout

Cell = tuple[int, int]
"""A lattice cell as ``(col, row)``."""
SQRT2 = math.sqrt(2.0)
UNREACHABLE = -1

_ORTHO = ((0, -1), (1, 0), (0, 1), (-1, 0))
_DIAG = ((1, -1), (1, 1), (-1, 1), (-1, -1))


class GridMap:
    """Free cells of a lattice with integer ids and neighbour tables.

    Args:
        free: ``(rows, cols)`` bool array, True where a vehicle may stand.

    Attributes:
        rows, cols: lattice shape.
        free: the read-only bool grid.
        index: ``(rows, cols)`` int64, the id of each free cell, ``-1`` if blocked.
        cells: ``(N, 2)`` int64 ``(col, row)`` of each id.
        nbrs4: for each id, the ids of its free 4-neighbours.
    """

    def __init__(self, free: np.ndarray):
        grid = np.asarray(free)
        if grid.ndim != 2 or grid.size == 0:
            raise InstanceError(f"a grid must be a non-empty 2-D array, got shape {grid.shape}")
        self.free = grid.astype(bool)
        self.free.setflags(write=False)
        self.rows, self.cols = self.free.shape
        rr, cc = np.nonzero(self.free)
        self.cells = np.stack([cc, rr], axis=1).astype(np.int64)
        self.index = np.full(self.free.shape, -1, dtype=np.int64)
        self.index[rr, cc] = np.arange(len(rr))
        self.n = len(rr)
        self._ortho = self._neighbour_ids(_ORTHO)
        self.nbrs4: tuple[tuple[int, ...], ...] = tuple(
            tuple(row[:k]) for row, k in _compacted(self._ortho))

    @classmethod
    def from_layout(cls, layout: Layout) -> GridMap:
        """The free cells of a layout's occupancy grid (FCL-rasterised footprint)."""
        return cls(occupancy_grid(layout) == FREE)

    def _neighbour_ids(self, moves: Iterable[Cell]) -> np.ndarray:
        """``(N, len(moves))`` int64: the id each move from each cell reaches, ``-1`` where
        it leaves the grid or hits a blocked cell (one padded lookup per move, no loop over
        cells: a 1000 x 1000 map's tables build in about a second)."""
        padded = np.full((self.rows + 2, self.cols + 2), -1, dtype=np.int64)
        padded[1:-1, 1:-1] = self.index
        cols, rows = self.cells[:, 0] + 1, self.cells[:, 1] + 1
        return np.stack([padded[rows + dr, cols + dc] for dc, dr in moves], axis=1).reshape(
            self.n, -1)

    @cached_property
    def nbrs8(self) -> tuple[tuple[tuple[int, float], ...], ...]:
        """For each id, ``(neighbour id, move cost)`` over 8-connected moves, no corner cutting."""
        diagonal = self._neighbour_ids(_DIAG)
        beside = (self._neighbour_ids([(dc, 0) for dc, _ in _DIAG]) >= 0) & (
            self._neighbour_ids([(0, dr) for _, dr in _DIAG]) >= 0)
        diagonal[~beside] = -1
        costs = {(k4, k8): (1.0,) * k4 + (SQRT2,) * k8 for k4 in range(5) for k8 in range(5)}
        return tuple(
            tuple(zip(ortho[:k4] + diag[:k8], costs[k4, k8], strict=True))
            for (ortho, k4), (diag, k8) in zip(_compacted(self._ortho), _compacted(diagonal),
                                               strict=True)
        )

    @cached_property
    def nbr_array(self) -> np.ndarray:
        """``(N + 1, 4)`` int64 4-neighbour ids padded with ``N`` (a sink row of itself)."""
        ids = _left_packed(self._ortho)
        ids[ids < 0] = self.n
        return np.concatenate([ids, np.full((1, 4), self.n, dtype=np.int64)])

    def id_of(self, cell: Sequence[int] | np.ndarray, what: str = "cell") -> int:
        """The id of a free ``(col, row)`` cell.

        Raises:
            InstanceError: if the cell is off the grid or blocked; ``what`` names it.
        """
        c, r = int(cell[0]), int(cell[1])
        if not (0 <= c < self.cols and 0 <= r < self.rows):
            raise InstanceError(
                f"{what} {(c, r)} is outside the {self.cols} x {self.rows} grid (x = column)"
            )
        v = int(self.index[r, c])
        if v < 0:
            raise InstanceError(f"{what} {(c, r)} is a blocked cell; choose a free cell")
        return v

    def ids_of(self, cells: np.ndarray | Sequence[Sequence[int]], what: str) -> list[int]:
        """Ids of an ``(n, 2)`` array of ``(col, row)`` cells (see :meth:`id_of`)."""
        arr = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        return [self.id_of(cell, f"{what}[{i}]") for i, cell in enumerate(arr)]

    def distances(self, sources: Sequence[int]) -> np.ndarray:
        """4-connected step distances from each source id to every id, ``-1`` if unreachable.

        The warehouse's bit-parallel wavefront (:func:`warehouse.distances.bfs_distances`)
        over the grid, read at the free cells: 3x faster than a wavefront over flat id
        arrays at 1,000 sources on warehouse-10-20-10-2-1 (measured).

        Returns:
            ``(S, N)`` int32 distances.
        """
        src = np.asarray(sources, dtype=np.int64).reshape(-1)
        grids = bfs_distances(self.free, self.cells[src])
        return grids[:, self.cells[:, 1], self.cells[:, 0]]

    def cells_of(self, ids: Sequence[int]) -> np.ndarray:
        """``(T, 2)`` int64 ``(col, row)`` cells of a sequence of ids."""
        return self.cells[np.asarray(ids, dtype=np.int64)]


def _left_packed(ids: np.ndarray) -> np.ndarray:
    """Each row's ids ``>= 0`` moved to its front in their order, the ``-1`` after them."""
    return np.take_along_axis(ids, np.argsort(ids < 0, axis=1, kind="stable"), axis=1)


def _compacted(ids: np.ndarray) -> Iterator[tuple[list[int], int]]:
    """Each row of :func:`_left_packed` as a list, with how many of its ids are real."""
    return zip(_left_packed(ids).tolist(), (ids >= 0).sum(axis=1).tolist(), strict=True)


def free_space_graph(layout: Layout | GridMap, connectivity: int = 4) -> nx.Graph:
    """The free-space lattice as a ``networkx.Graph`` with ``(col, row)`` nodes.

    Args:
        layout: a layout (rasterised with its vehicle footprint) or a :class:`GridMap`.
        connectivity: 4 or 8; edges carry a ``weight`` of 1 or sqrt(2).

    Raises:
        InstanceError: for another connectivity.
    """
    grid = layout if isinstance(layout, GridMap) else GridMap.from_layout(layout)
    if connectivity not in (4, 8):
        raise InstanceError(f"connectivity must be 4 or 8, got {connectivity}")
    graph = nx.Graph()
    cells = [tuple(c) for c in grid.cells.tolist()]
    graph.add_nodes_from(cells)
    if connectivity == 4:
        edges = ((cells[u], cells[v], 1.0) for u, nb in enumerate(grid.nbrs4) for v in nb if u < v)
    else:
        edges = (
            (cells[u], cells[v], w) for u, nb in enumerate(grid.nbrs8) for v, w in nb if u < v
        )
    graph.add_weighted_edges_from(edges)
    return graph

"""A path in metres to lattice actions: the cells it crosses, joined by 4-neighbour moves."""

from __future__ import annotations

import numpy as np

from planners.actions import paths_to_actions
from planners.errors import PathError
from planners.grid.astar import astar_ids
from planners.grid.graph import GridMap
from warehouse.layout import Layout


def path_to_cells(layout: Layout, grid: GridMap, points: np.ndarray) -> np.ndarray:
    """``(T, 2)`` ``(col, row)`` cells of a lattice walk that follows the polyline ``points``.

    The polyline is sampled at a tenth of a cell; consecutive distinct cells that are not
    free 4-neighbours (a diagonal crossing, or a cell too tight for the footprint at its
    centre) are joined by the shortest lattice path between them.

    Raises:
        PathError: if a point's cell is outside the free space's reach.
    """
    pts = np.asarray(points, dtype=np.float64)[:, :2]
    step = layout.cell_size / 10
    samples = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        samples.extend(a + (b - a) * (np.arange(1, count + 1)[:, None] / count))
    cells = np.floor(np.asarray(samples) / layout.cell_size).astype(np.int64)
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < grid.cols) & (cells[:, 1] >= 0)
    inside &= cells[:, 1] < grid.rows
    ids: list[int] = []
    for cell in cells[inside]:
        cell_id = int(grid.index[cell[1], cell[0]])
        if cell_id < 0:
            continue
        if ids and cell_id == ids[-1]:
            continue
        if ids and cell_id not in grid.nbrs4[ids[-1]]:
            joint, _, _, _ = astar_ids(grid, ids[-1], cell_id)
            if joint is None:
                raise PathError(f"path cell {tuple(cell)} is not reachable on the lattice")
            ids.extend(joint[1:-1])
        ids.append(cell_id)
    if not ids:
        raise PathError("the path crosses no free lattice cell")
    return grid.cells_of(ids)


def path_to_lattice_actions(layout: Layout, points: np.ndarray) -> np.ndarray:
    """``(T,)`` lattice actions walking the cells of :func:`path_to_cells` from the first."""
    grid = GridMap.from_layout(layout)
    return paths_to_actions([path_to_cells(layout, grid, points)])[:, 0]

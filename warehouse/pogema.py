"""POGEMA's conventions against this package's, converted in one place (Skrynnik et al. 2024).

What differs, and what each helper converts:

- **Actions**: POGEMA's are wait, up, down, left, right (``GridConfig.MOVES``, as ``(drow,
  dcol)``); ours are wait, north, east, south, west (:data:`warehouse.actions.MOVES`, as
  ``(dcol, drow)``). Both have north/up as row - 1. :func:`to_pogema_actions` and
  :func:`from_pogema_actions` map them; the tables are derived from the two move lists.
- **Positions**: POGEMA's ``agents_xy``/``targets_xy`` are ``(row, col)``; our cells are
  ``(col, row)`` and points ``(x, y)`` metres with ``x`` along columns. Row 0 is the north
  row in both. :func:`from_pogema_xy` and :func:`to_pogema_xy` swap the axes.
- **Observation radius**: the same number means the same window, ``2 * r + 1`` cells a side
  (:func:`window_side`), but POGEMA's default is 5 (ours 3) and ours stops at 32. POGEMA
  hands out ``(3, w, w)`` arrays (obstacles, agents, own target); ours is one flat vector
  whose first ``3 * w * w`` values are the blocked, vehicle and cargo windows
  (:func:`window_channels` gives them that shape) and whose cargo window shows every
  cargo, not one target.
- **Grid strings**: POGEMA's map letters (``a``..``z`` agents, ``A``..``Z`` their targets,
  ``.`` ``#`` ``@`` ``$`` ``!``) load as a layout's ``grid:`` block (:mod:`warehouse.textgrid`):
  agent ``i`` in letter order is ``vehicles[i]`` and its target ``cargo[i]``, the goal of
  ``task="mapf"`` (in the cargo tasks any vehicle may collect any cargo).
  :func:`layout_from_pogema` and :func:`pogema_grid` convert both ways. A MovingAI map body
  is not a POGEMA string: there ``@`` is an obstacle, here a start-zone cell.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from warehouse.actions import MOVES, NUM_ACTIONS, action_array
from warehouse.errors import ActionError, LayoutError
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Layout
from warehouse.loaders import parse_layout
from warehouse.textgrid import grid_text
from warehouse.zones import zone_mask

POGEMA_MOVES = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], dtype=np.int64)
"""``POGEMA_MOVES[a]`` is the ``(drow, dcol)`` of POGEMA's action ``a`` (its ``MOVES``)."""
TO_POGEMA = np.array(
    [[tuple(m) for m in POGEMA_MOVES.tolist()].index((drow, dcol)) for dcol, drow in MOVES],
    dtype=np.int64,
)
"""``TO_POGEMA[a]`` is POGEMA's action for our action ``a``: ``[0, 1, 4, 2, 3]``."""
FROM_POGEMA = np.argsort(TO_POGEMA)
"""``FROM_POGEMA[p]`` is our action for POGEMA's action ``p``: ``[0, 1, 3, 4, 2]``."""


def _actions(actions: Any, whose: str) -> np.ndarray:
    array = action_array(actions)
    bad = (array < 0) | (array >= NUM_ACTIONS) | (array != np.floor(array))  # NaN too
    if bad.any():
        raise ActionError(
            f"{whose} action {array[bad].flat[0]} is not one of the integers 0..{NUM_ACTIONS - 1}"
        )
    return array.astype(np.int64)


def to_pogema_actions(actions: Any) -> np.ndarray:
    """Our actions (any shape) as POGEMA's.

    Raises:
        ActionError: an action that is not an integer in 0..4.
    """
    return TO_POGEMA[_actions(actions, "an")]


def from_pogema_actions(actions: Any) -> np.ndarray:
    """POGEMA's actions (any shape) as ours.

    Raises:
        ActionError: an action that is not an integer in 0..4.
    """
    return FROM_POGEMA[_actions(actions, "a POGEMA")]


def from_pogema_xy(rows_cols: Any) -> np.ndarray:
    """POGEMA's ``(..., 2)`` ``(row, col)`` positions as our ``(col, row)`` cells."""
    return np.asarray(rows_cols, dtype=np.int64)[..., ::-1].copy()


def to_pogema_xy(cells: Any) -> np.ndarray:
    """Our ``(..., 2)`` ``(col, row)`` cells as POGEMA's ``(row, col)`` positions."""
    return np.asarray(cells, dtype=np.int64)[..., ::-1].copy()


def window_side(obs_radius: int) -> int:
    """Cells along a side of the observation window of radius ``obs_radius`` (both)."""
    return 2 * obs_radius + 1


def window_channels(observations: np.ndarray, obs_radius: int) -> np.ndarray:
    """The ``(..., 3, w, w)`` blocked, vehicle and cargo windows of lattice observations
    ``(..., obs_dim)``, north row first, in the channel order of POGEMA's observations."""
    side = window_side(obs_radius)
    observations = np.asarray(observations)
    return observations[..., : 3 * side * side].reshape(*observations.shape[:-1], 3, side, side)


def layout_from_pogema(grid: str, name: str = "pogema", cell_size: float = 1.0) -> Layout:
    """A layout of a POGEMA map string: letters become vehicles and their cargo.

    Raises:
        LayoutError: as for a layout file's ``grid:`` block, naming the line and column.
    """
    return parse_layout({"name": name, "grid": grid, "cell_size": cell_size},
                        source=f"<pogema map {name!r}>")


def pogema_grid(layout: Layout) -> str:
    """A layout as a POGEMA map string, rows joined by newlines: ``#`` where the footprint is
    blocked, ``@``/``$``/``!`` where zones narrow, and vehicle ``i`` and cargo ``i`` as
    the ``i``-th lower- and upper-case letters.

    Raises:
        LayoutError: more than 26 vehicles, or a cargo count that differs from theirs.
    """
    if len(layout.vehicles) > 26 or len(layout.cargo) != len(layout.vehicles):
        raise LayoutError(
            f"{layout.source}: a POGEMA map names up to 26 agents with one target each; "
            f"layout {layout.name!r} has {len(layout.vehicles)} vehicles and "
            f"{len(layout.cargo)} cargo"
        )
    free = occupancy_grid(layout) == FREE
    rows = grid_text(
        ~free, zone_mask(layout, "start_zone", free), zone_mask(layout, "cargo_zone", free)
    ).splitlines()
    chars = np.array([list(row) for row in rows])
    letters = "abcdefghijklmnopqrstuvwxyz"
    for i, ((vc, vr), (cc, cr)) in enumerate(
        zip(layout.vehicle_cells().tolist(), layout.cargo_cells().tolist(), strict=True)
    ):
        chars[vr, vc], chars[cr, cc] = letters[i], letters[i].upper()
    return "\n".join("".join(row) for row in chars.tolist())

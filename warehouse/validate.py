"""Placement checks of a layout: the world's sizes, then everything on the occupancy grid;
and :func:`check_option`, the range check of the env's numeric options."""

from __future__ import annotations

from collections.abc import Callable
from numbers import Integral, Real
from typing import cast

import numpy as np

from warehouse.errors import ConfigError, LayoutError
from warehouse.geometry import FREE, bounds_problem, box_corners, occupancy_grid
from warehouse.layout import Box, Cell, Layout
from warehouse.zones import ALL_ZONES, ZONES, ZoneName, drawing_component, zone_mask

Fail = Callable[[str, str], LayoutError]
"""Builds the error for ``(field path, problem)``; a loader's adds the file and line."""
Blame = Callable[[ZoneName, Cell | None], tuple[str, str]]
"""``(zone, cell or None for the whole zone)`` to ``(field path, label in the message)``: a
loader names the file item (``start_zone[2]``, a grid row and column) a zone cell came from."""

_EPS = 1e-9


def _shown(bound: float) -> str:
    return f"{bound:,}" if isinstance(bound, int) else f"{bound:g}"


def check_option(
    name: str,
    value: object,
    low: float,
    high: float,
    *,
    integer: bool = False,
    above: bool = False,
    note: str = "",
) -> None:
    """Raise :class:`ConfigError` unless ``value`` is a number (an ``integer``) in ``[low,
    high]``, or ``(low, high]`` when it must be ``above`` ``low``; NaN and the infinities
    never are. ``note`` follows the range in the message (a unit, what None means)."""
    if isinstance(value, bool) or not isinstance(value, Integral if integer else Real):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{name} must be {kind}{note}, got {value!r}")
    number = cast(float, value)  # a Real compares exactly, and NaN fails every comparison
    if not ((low < number) if above else (low <= number)) or not number <= high:
        raise ConfigError(
            f"{name} must be {'>' if above else '>='} {_shown(low)} and <= {_shown(high)}"
            f"{note}, got {value!r}"
        )


def _default_fail(layout: Layout) -> Fail:
    return lambda path, problem: LayoutError(f"{layout.source}: {problem}")


def _default_blame(layout: Layout) -> Blame:
    def blame(zone: ZoneName, cell: Cell | None) -> tuple[str, str]:
        if cell is None:
            return zone, zone
        return zone, f"{zone}[{getattr(layout, zone).index(cell)}]"

    return blame


def validate_world(layout: Layout, fail: Fail | None = None) -> None:
    """Raise :class:`LayoutError` unless every number is within the geometry's bounds
    (:func:`~warehouse.geometry.bounds_problem`), sizes are whole cells, the footprint fits
    in a cell and every obstacle lies inside the world (the checks that need no occupancy
    grid)."""
    fail = fail or _default_fail(layout)
    out_of_bounds = bounds_problem(layout)
    if out_of_bounds is not None:
        raise fail(*out_of_bounds)
    cs = layout.cell_size
    for axis, extent in zip(("width", "height"), layout.size, strict=True):
        cells = extent / cs
        if abs(cells - round(cells)) > 1e-6 or round(cells) < 1:
            raise fail("size", f"world {axis} {extent} is not a whole number of cells of {cs} m")
    if layout.vehicle_radius > cs / 2 + _EPS:
        raise fail(
            "vehicle_radius",
            f"vehicle_radius {layout.vehicle_radius} exceeds half the cell size ({cs / 2}); "
            "a footprint must fit in its cell",
        )
    width, height = layout.size
    outside = _outside(layout.obstacles, width, height)
    if outside.any():
        i = int(np.argmax(outside))
        raise fail(
            f"obstacles[{i}]", f"obstacles[{i}] extends outside the {width} x {height} m world"
        )


def _outside(boxes: tuple[Box, ...], width: float, height: float) -> np.ndarray:
    """``(N,)`` bool: which boxes reach beyond ``[0, width] x [0, height]`` (all at once:
    a map has up to ``geometry.MAX_BOXES``)."""
    corners = box_corners(boxes)
    x, y = corners[..., 0], corners[..., 1]
    out = (x < -_EPS) | (y < -_EPS) | (x > width + _EPS) | (y > height + _EPS)
    return np.asarray(out.any(axis=1), dtype=bool)


def validate_layout(layout: Layout, fail: Fail | None = None, blame: Blame | None = None) -> None:
    """Raise :class:`LayoutError` if the layout cannot host an episode.

    Checks :func:`validate_world`, then: cargo and starts lie inside the world, in free
    cells, none sharing a cell; each zone is a non-empty sorted tuple of distinct cells inside
    the world, all free, some in the drawing component (:mod:`warehouse.zones`); every cargo
    is reachable from the drawing component (from some start when starts are fixed).

    Args:
        layout: the layout to check.
        fail: builds the error from a field path and a problem (default: the layout's source).
        blame: names the file item a zone cell came from (default: its index in the zone).
    """
    fail = fail or _default_fail(layout)
    blame = blame or _default_blame(layout)
    validate_world(layout, fail)
    grid = occupancy_grid(layout)
    _check_points(layout, grid, fail)
    for zone in ALL_ZONES:
        _check_zone(layout, grid, zone, fail, blame)
    component = drawing_component(layout, grid)
    source = "the vehicle starts" if layout.vehicles else "the start zone"
    drawn = ZONES if layout.drop_zone is None else ALL_ZONES
    for zone in drawn:
        if not (zone_mask(layout, zone, grid == FREE) & component).any():
            path, label = blame(zone, None)
            every = " (every free cell)" if getattr(layout, zone) is None else ""
            raise fail(
                path,
                f"no cell of {label}{every} is free and connected to {source}; "
                "add reachable cells to the zone or open a way to them",
            )
    for i, (col, row) in enumerate(layout.cargo_cells()):
        if not component[row, col]:
            raise fail(
                f"cargo[{i}]",
                f"cargo[{i}] at {layout.cargo[i]} cannot be reached from "
                + ("any vehicle start" if layout.vehicles else "the start zone"),
            )


def _check_points(layout: Layout, grid: np.ndarray, fail: Fail) -> None:
    width, height = layout.size
    for kind, points in (("cargo", layout.cargo), ("vehicles", layout.vehicles)):
        seen: dict[Cell, int] = {}
        for i, point in enumerate(points):
            path = f"{kind}[{i}]"
            if not (0 <= point[0] < width and 0 <= point[1] < height):
                raise fail(path, f"{path} at {point} is outside the {width} x {height} m world")
            cell = layout.cell_of(point)
            if grid[cell[1], cell[0]] != FREE:
                raise fail(
                    path,
                    f"{path} at {point} is inside an obstacle or wall (cell {cell} is blocked "
                    "for the vehicle footprint); move it to a free cell",
                )
            if cell in seen:
                raise fail(
                    path,
                    f"{path} shares cell {cell} with {kind}[{seen[cell]}]; give each its own cell",
                )
            seen[cell] = i
    start_cells = {layout.cell_of(p): i for i, p in enumerate(layout.vehicles)}
    for i, point in enumerate(layout.cargo):
        cell = layout.cell_of(point)
        if cell in start_cells:
            raise fail(
                f"cargo[{i}]",
                f"cargo[{i}] is on the start cell of vehicles[{start_cells[cell]}]; "
                "move one of them",
            )


def _check_zone(layout: Layout, grid: np.ndarray, zone: ZoneName, fail: Fail, blame: Blame) -> None:
    cells = getattr(layout, zone)
    if cells is None:
        return
    path, label = blame(zone, None)
    if not cells:
        raise fail(
            path, f"{label} is empty; give it at least one cell or leave it out (every free cell)"
        )
    try:
        index = np.asarray(cells)
    except ValueError:
        index = np.zeros(0)
    if index.ndim != 2 or index.shape[1] != 2 or index.dtype.kind not in "iu":
        raise fail(path, f"{label} must be a tuple of (col, row) integer cells")
    rows, cols = grid.shape
    outside = (index < 0).any(axis=1) | (index[:, 0] >= cols) | (index[:, 1] >= rows)
    if outside.any():
        cell = _cell(index, outside)
        path, label = blame(zone, cell)
        raise fail(
            path,
            f"{zone} cell {cell} ({label}) is outside the {cols} x {rows}-cell world "
            f"(columns 0..{cols - 1}, rows 0..{rows - 1})",
        )
    key = index[:, 0] * rows + index[:, 1]
    if (np.diff(key) <= 0).any():
        raise fail(
            path,
            f"{label} must list distinct cells sorted by (col, row); build it with "
            "tuple(sorted(set(cells)))",
        )
    blocked = grid[index[:, 1], index[:, 0]] != FREE
    if blocked.any():
        cell = _cell(index, blocked)
        path, label = blame(zone, cell)
        raise fail(
            path,
            f"{zone} cell {cell} ({label}) is blocked for the vehicle footprint (an obstacle "
            f"or wall touches it); remove it from {zone} or move the obstacle",
        )


def _cell(index: np.ndarray, bad: np.ndarray) -> Cell:
    col, row = index[int(np.argmax(bad))].tolist()
    return col, row

"""Placement checks of a layout: everything that needs the occupancy grid."""

from __future__ import annotations

from collections.abc import Callable

from warehouse.distances import reachable_from
from warehouse.errors import LayoutError
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Layout

Fail = Callable[[str, str], LayoutError]

_EPS = 1e-9


def _default_fail(layout: Layout) -> Fail:
    return lambda path, problem: LayoutError(f"{layout.source}: {problem}")


def validate_layout(layout: Layout, fail: Fail | None = None) -> None:
    """Raise :class:`LayoutError` if the layout cannot host an episode.

    Checks: sizes are whole numbers of cells; the footprint fits in a cell; obstacles,
    cargo and starts lie inside the world; no cargo or start sits in a blocked cell; no two
    starts, no two cargoes and no cargo and start share a cell; every cargo is reachable
    from some start.
    """
    fail = fail or _default_fail(layout)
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
    for i, box in enumerate(layout.obstacles):
        corners = box.corners()
        if (
            (corners < -_EPS).any()
            or (corners[:, 0] > width + _EPS).any()
            or (corners[:, 1] > height + _EPS).any()
        ):
            raise fail(
                f"obstacles[{i}]", f"obstacles[{i}] extends outside the {width} x {height} m world"
            )
    grid = occupancy_grid(layout)
    for kind, points in (("cargo", layout.cargo), ("vehicles", layout.vehicles)):
        seen: dict[tuple[int, int], int] = {}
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
    reach = reachable_from(grid == FREE, layout.vehicle_cells())
    for i, (col, row) in enumerate(layout.cargo_cells()):
        if not reach[row, col]:
            raise fail(
                f"cargo[{i}]",
                f"cargo[{i}] at {layout.cargo[i]} cannot be reached from any vehicle start",
            )

"""Where a randomised episode may put its vehicles and cargo: the drawable cells of the zones.

A layout's ``start_zone`` and ``cargo_zone`` (None: every free cell) are clipped to the cells
that are free for the footprint and lie in the *drawing component*: the 4-connected free
component holding the fixed vehicles if the layout has any, else the one holding the most
start-zone cells (ties: the component whose first cell in row-major order comes first). So
every drawn cargo is reachable from every drawn vehicle.

Components come from :func:`warehouse.distances.reachable_from` wavefronts, one per
component visited; the search stops as soon as the unvisited start-zone cells could no
longer outnumber the best component, so a typical map costs one or two wavefronts.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from warehouse.distances import reachable_from
from warehouse.errors import ConfigError, LayoutError
from warehouse.geometry import FREE
from warehouse.layout import Layout

ZoneName = Literal["start_zone", "cargo_zone", "drop_zone"]
"""The zone fields of a :class:`~warehouse.layout.Layout`."""
ZONES: tuple[ZoneName, ...] = ("start_zone", "cargo_zone")
"""The zones episodes draw from, starts first."""
ALL_ZONES: tuple[ZoneName, ...] = (*ZONES, "drop_zone")
"""Every zone field: the drawn ones and the lifelong tasks' drop zone (None: the starts)."""
MAX_ZONE_ITEMS = 100_000
"""Most items (cells and rectangles) a zone of a layout file may list: each is read and
checked in Python, and a rectangle holds any number of cells."""


def zone_mask(layout: Layout, zone: ZoneName, free: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` bool: the cells of a zone that are in ``free`` (None: all of ``free``).

    Args:
        layout: a validated layout (its zone cells lie inside the world).
        zone: which zone.
        free: ``(rows, cols)`` bool, True where a vehicle may stand.
    """
    cells = getattr(layout, zone)
    if cells is None:
        return free.copy()
    mask = np.zeros_like(free, dtype=bool)
    if cells:
        index = np.asarray(cells, dtype=np.int64)
        mask[index[:, 1], index[:, 0]] = True
    return mask & free


def _seed_nearest_centre(mask: np.ndarray) -> np.ndarray:
    # A wavefront costs one pass per step of its source's eccentricity; a central seed halves
    # that on open maps compared with a corner.
    rows, cols = np.nonzero(mask)
    pick = np.argmin(np.abs(rows - mask.shape[0] / 2) + np.abs(cols - mask.shape[1] / 2))
    return np.array([[cols[pick], rows[pick]]], dtype=np.int64)


def drawing_component(layout: Layout, grid: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` bool mask of the drawing component (module docstring).

    With fixed vehicles in several components it is the union of theirs; it is empty when
    no start-zone cell is free.

    Args:
        layout: a validated layout.
        grid: its :func:`~warehouse.geometry.occupancy_grid`.
    """
    free = grid == FREE
    component = np.zeros_like(free)
    if layout.vehicles:
        cells = layout.vehicle_cells()
        seeds = np.zeros_like(free)
        seeds[cells[:, 1], cells[:, 0]] = True
        seeds &= free
        while seeds.any():
            component |= reachable_from(free, _seed_nearest_centre(seeds))
            seeds &= ~component
        return component
    start = zone_mask(layout, "start_zone", free)
    left = start.copy()
    best_key: tuple[int, int] | None = None
    while left.any() and (best_key is None or int(left.sum()) >= best_key[0]):
        reached = reachable_from(free, _seed_nearest_centre(left))
        key = (int((reached & start).sum()), -int(np.argmax(reached.ravel())))
        if best_key is None or key > best_key:
            best_key, component = key, reached
        left &= ~reached
    return component


def drawable_cells(layout: Layout, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells a randomised episode draws vehicles and cargo from.

    Args:
        layout: a validated layout.
        grid: its :func:`~warehouse.geometry.occupancy_grid`.

    Returns:
        ``(start_cells (S, 2), cargo_cells (C, 2))`` int64 ``(col, row)`` arrays, sorted
        row-major: the zone cells that are free and in the drawing component.
    """
    component = drawing_component(layout, grid)
    free = grid == FREE
    starts, cargo = (
        np.ascontiguousarray(np.argwhere(zone_mask(layout, zone, free) & component)[:, ::-1])
        for zone in ZONES
    )
    return starts, cargo


def _zone_label(layout: Layout, zone: ZoneName) -> str:
    return zone if getattr(layout, zone) is not None else f"{zone} (every free cell)"


def check_counts(layout: Layout, grid: np.ndarray, n_vehicles: int, n_cargo: int) -> None:
    """Raise unless ``n_vehicles`` starts and ``n_cargo`` cargoes fit the drawable cells.

    The draws are distinct across both zones, so the start zone needs ``n_vehicles`` cells,
    the cargo zone ``n_cargo`` and their union ``n_vehicles + n_cargo`` (together these
    suffice, by Hall's theorem, for some distinct assignment to exist).

    Args:
        layout: a validated layout.
        grid: its :func:`~warehouse.geometry.occupancy_grid`.
        n_vehicles: vehicles per episode (K).
        n_cargo: cargoes per episode (C).

    Raises:
        ConfigError: a count below 1.
        LayoutError: too few drawable cells, naming the layout's source, the zone, the
            number of drawable cells and the number asked for.
    """
    for name, count in (("n_vehicles", n_vehicles), ("n_cargo", n_cargo)):
        if count < 1:
            raise ConfigError(f"{name} must be >= 1, got {count}")
    starts, cargo = drawable_cells(layout, grid)
    fix = "enlarge the zone (or free its cells) or ask for fewer"
    asked: tuple[tuple[ZoneName, int, int, str], ...] = (
        ("start_zone", len(starts), n_vehicles, "n_vehicles"),
        ("cargo_zone", len(cargo), n_cargo, "n_cargo"),
    )
    for zone, have, want, what in asked:
        if have < want:
            raise LayoutError(
                f"{layout.source}: {_zone_label(layout, zone)} of layout {layout.name!r} has "
                f"{have} drawable cells (free and in the drawing component) but {what}={want} "
                f"were asked for; {fix}"
            )
    union = len(np.unique(np.concatenate([starts, cargo]), axis=0))
    if union < n_vehicles + n_cargo:
        raise LayoutError(
            f"{layout.source}: {_zone_label(layout, 'start_zone')} and "
            f"{_zone_label(layout, 'cargo_zone')} of layout {layout.name!r} have {union} "
            f"distinct drawable cells together but n_vehicles + n_cargo = "
            f"{n_vehicles + n_cargo} distinct cells were asked for; {fix}"
        )

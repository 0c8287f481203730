"""Procedural warehouse layouts: a pure function from a seed and parameters to a layout.

The families are a registry (:mod:`warehouse.generate.families`); two are built in:
``racks`` (:class:`RackParams`), rows of racks with aisles, cross aisles and a loading area,
the shape of MovingAI's ``warehouse-*`` maps (Sturtevant 2012); ``random``
(:class:`RandomParams`), independently blocked cells as POGEMA's random maps (Skrynnik et
al. 2024). Each layout has zones instead of fixed agents: vehicles start in ``start_zone``,
cargo is drawn from ``cargo_zone`` (None, as on random maps: every free cell), and every
cargo cell is reachable from every start.

The generator works on cell masks with numpy only (no FCL), fast enough to run at every
episode reset, and hands the engine the occupancy grid it would otherwise rasterise:
:func:`generate_world` returns both, equal to :func:`warehouse.geometry.occupancy_grid` of the
layout (obstacles are whole cells and the footprint fits in a cell, so the walls block
nothing and each box blocks exactly its cells).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warehouse.errors import ConfigError
from warehouse.generate.cells import grid_boxes
from warehouse.generate.families import Family, LayoutFamily, families, family, family_of
from warehouse.generate.params import MAX_CELLS, MIN_CELLS, GeneratorParams, Side
from warehouse.generate.racks import RackParams
from warehouse.generate.scatter import RandomParams
from warehouse.geometry import FREE, OBSTACLE
from warehouse.layout import Cell, Layout
from warehouse.textgrid import zone_cells

CELL_SIZE = 1.0
"""Cell edge of every generated layout, metres."""
VEHICLE_RADIUS = 0.3
"""Footprint radius of every generated layout, metres."""


@dataclass(frozen=True)
class GeneratedWorld:
    """A generated layout and its grids (read-only arrays, ``(rows, cols)``)."""

    layout: Layout
    """The layout: box obstacles, zones (None where a zone is every free cell), no fixed
    vehicles or cargo."""
    grid: np.ndarray
    """int8 ``FREE``/``OBSTACLE`` codes, equal to ``occupancy_grid(layout)``."""
    start_mask: np.ndarray
    """bool, True on the cells of ``layout.start_zone`` (on every free cell if None)."""
    cargo_mask: np.ndarray
    """bool, True on the cells of ``layout.cargo_zone`` (on every free cell if None)."""


def generate_world(seed: int, params: GeneratorParams) -> GeneratedWorld:
    """The layout of ``params``' family for ``seed``, with its grids.

    Deterministic: the same seed and parameters give an equal layout; all randomness comes
    from ``np.random.default_rng(seed)``.

    Raises:
        ConfigError: ``seed`` is negative, or ``params`` belong to no registered family.
    """
    if seed < 0:
        raise ConfigError(f"seed is {seed}; use a non-negative integer")
    rng = np.random.default_rng(seed)
    blocked, start, cargo = family_of(params).grid(rng, params)
    grid = np.where(blocked, OBSTACLE, FREE).astype(np.int8)
    for array in (grid, start, cargo):
        array.setflags(write=False)
    layout = Layout(
        name=f"{params.family}-{params.width}x{params.height}-s{seed}",
        size=(params.width * CELL_SIZE, params.height * CELL_SIZE),
        cell_size=CELL_SIZE,
        vehicle_radius=VEHICLE_RADIUS,
        obstacles=grid_boxes(blocked, CELL_SIZE),
        start_zone=_zone(start, blocked),
        cargo_zone=_zone(cargo, blocked),
        source=f"<generated {params.family} seed {seed}>",
    )
    return GeneratedWorld(layout, grid, start, cargo)


def _zone(mask: np.ndarray, blocked: np.ndarray) -> tuple[Cell, ...] | None:
    # None is the layout's spelling of "every free cell" (as a loaded grid of only '.' and
    # '#' gives); it keeps random maps' layouts and files small.
    return None if np.array_equal(mask, ~blocked) else zone_cells(mask)


def generate_layout(seed: int, params: GeneratorParams) -> Layout:
    """The layout of :func:`generate_world` alone."""
    return generate_world(seed, params).layout


def generated_grid(
    seed: int, params: GeneratorParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The occupancy grid, start mask and cargo mask of :func:`generate_world`."""
    world = generate_world(seed, params)
    return world.grid, world.start_mask, world.cargo_mask


__all__ = [
    "CELL_SIZE",
    "MAX_CELLS",
    "MIN_CELLS",
    "VEHICLE_RADIUS",
    "Family",
    "GeneratedWorld",
    "GeneratorParams",
    "LayoutFamily",
    "RackParams",
    "RandomParams",
    "Side",
    "families",
    "family",
    "generate_world",
    "generate_layout",
    "generated_grid",
]

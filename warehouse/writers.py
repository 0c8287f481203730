"""Writing layouts back to layout files: the inverse of :func:`warehouse.loaders.load_layout`.

A *grid-aligned* layout (every obstacle an axis-aligned box with its edges on cell boundaries,
and a footprint narrower than a cell, so the boxes block exactly the cells they cover) is
written as a ``grid:`` block whose characters carry the zones; any other keeps its boxes and
lists its zones as rectangles. Either way :func:`~warehouse.loaders.load_layout` gives back
the same occupancy grid, zones, vehicles, cargo, size, cell size and radius (boxes may be
merged differently).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from warehouse.atomic import write_atomic
from warehouse.errors import LayoutError
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Box, Cell, Layout, Point
from warehouse.textgrid import grid_text, rectangles, zone_cells
from warehouse.validate import validate_layout
from warehouse.zones import ALL_ZONES, ZONES, zone_mask

_TOL = 1e-9


def _on_boundaries(values: np.ndarray, cell_size: float) -> bool:
    cells = values / cell_size
    return bool(
        np.all(np.abs(cells - np.round(cells)) < _TOL * max(1.0, float(np.abs(cells).max())))
    )


def _grid_aligned_box(box: Box, cell_size: float) -> bool:
    corners = box.corners()
    low, high = corners.min(axis=0), corners.max(axis=0)
    # Axis-aligned (whatever the yaw, e.g. 90 degrees): every corner sits on the bounding box's
    # x and y extremes.
    axis_aligned = np.all(
        np.isclose(corners, low, atol=_TOL, rtol=0) | np.isclose(corners, high, atol=_TOL, rtol=0)
    )
    return bool(axis_aligned) and _on_boundaries(np.concatenate([low, high]), cell_size)


def is_grid_aligned(layout: Layout) -> bool:
    """Whether a ``grid:`` block describes the layout's obstacles exactly (module docstring)."""
    return layout.vehicle_radius < layout.cell_size / 2 and all(
        _grid_aligned_box(box, layout.cell_size) for box in layout.obstacles
    )


def _pair(point: Point) -> list[float]:
    return [float(point[0]), float(point[1])]


def _zone_items(cells: tuple[Cell, ...], shape: tuple[int, int]) -> list[Any]:
    mask = np.zeros(shape, dtype=bool)
    index = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    mask[index[:, 1], index[:, 0]] = True
    return [
        [c0, r0] if (c0, r0) == (c1, r1) else {"from": [c0, r0], "to": [c1, r1]}
        for (c0, r0), (c1, r1) in rectangles(mask)
    ]


def _grid_zones(layout: Layout, out: dict[str, Any]) -> None:
    """Add the ``grid:`` block, and explicit zones where the block cannot carry them."""
    free = occupancy_grid(layout) == FREE
    start, cargo = (zone_mask(layout, zone, free) for zone in ZONES)
    out["grid"] = grid_text(~free, start, cargo)
    for zone, mask in zip(ZONES, (start, cargo), strict=True):
        # The loader reads a zone covering every free cell as None (no narrowing character),
        # so an explicit tuple of all free cells has to be spelled out.
        implied = zone_cells(mask) if (free & ~mask).any() else None
        cells = getattr(layout, zone)
        if cells != implied:
            out[zone] = _zone_items(cells, layout.shape)


def layout_to_dict(layout: Layout) -> dict[str, Any]:
    """A validated layout as a mapping in the file schema (plain lists, floats and ints).

    Raises:
        LayoutError: the layout has no grid, no zones and no fixed vehicles and cargo, which
            the schema cannot hold (a file without a grid or zones needs both).
    """
    out: dict[str, Any] = {
        "name": layout.name,
        "size": _pair(layout.size),
        "cell_size": float(layout.cell_size),
        "vehicle_radius": float(layout.vehicle_radius),
        "wall_thickness": float(layout.wall_thickness),
    }
    if is_grid_aligned(layout):
        _grid_zones(layout, out)
        if layout.drop_zone is not None:  # the grid block has no drop character
            out["drop_zone"] = _zone_items(layout.drop_zone, layout.shape)
    else:
        zoned = layout.start_zone is not None or layout.cargo_zone is not None
        if not zoned and not (layout.vehicles and layout.cargo):
            raise LayoutError(
                f"{layout.source}: layout {layout.name!r} has obstacles off the cell grid, no "
                "zones and no fixed vehicles and cargo; give it zones or fixed positions"
            )
        out["obstacles"] = [
            {"center": _pair(box.center), "size": _pair(box.size)}
            | ({"yaw": float(box.yaw_deg)} if box.yaw_deg else {})
            for box in layout.obstacles
        ]
        for zone in ALL_ZONES:
            if getattr(layout, zone) is not None:
                out[zone] = _zone_items(getattr(layout, zone), layout.shape)
    for key in ("vehicles", "cargo"):
        if getattr(layout, key):
            out[key] = [_pair(point) for point in getattr(layout, key)]
    return out


class _Dumper(yaml.SafeDumper):
    """The safe dumper, writing multi-line strings (the grid) as literal blocks."""


def _represent_str(dumper: yaml.SafeDumper, text: str) -> yaml.ScalarNode:
    return dumper.represent_scalar(
        "tag:yaml.org,2002:str", text, style="|" if "\n" in text else None
    )


_Dumper.add_representer(str, _represent_str)


def save_layout(layout: Layout, path: str | Path) -> Path:
    """Validate a layout and write it as a YAML layout file, atomically.

    The text replaces ``path`` in one step (:func:`warehouse.atomic.write_atomic`), so a
    reader never sees half a file.

    Returns:
        The path written.

    Raises:
        LayoutError: the layout is invalid (as :func:`~warehouse.validate.validate_layout`
            says), cannot be written in the schema, or ``path`` is not ``.yaml``/``.yml``.
    """
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise LayoutError(f"{path}: save_layout writes YAML; give a .yaml or .yml path")
    validate_layout(layout)
    text = yaml.dump(
        layout_to_dict(layout), Dumper=_Dumper, sort_keys=False, default_flow_style=None
    )
    return write_atomic(path, text)

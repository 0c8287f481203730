"""Loaders of warehouse layouts: YAML/JSON layout files and MovingAI ``.map`` grids.

:func:`load_layout` reads YAML or JSON files (schema in the README) and MovingAI ``.map``
grids. A file may draw its map as a ``grid:`` block in POGEMA notation
(:mod:`warehouse.textgrid`) and give ``start_zone``/``cargo_zone`` as cells and rectangles;
then fixed ``vehicles`` and ``cargo`` are optional. Every loader validates completely before
returning, so a half-valid layout is never handed out: a problem raises
:class:`~warehouse.errors.LayoutError` naming the file, the line (and column in a grid), the
field and what to change.
"""

from __future__ import annotations

import math
import re
import reprlib
import warnings
from collections.abc import Collection, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from warehouse.errors import LayoutError
from warehouse.geometry import MAX_YAW_DEG, boxes_count_problem, length_problem, range_mask
from warehouse.layout import Box, Cell, Layout, Point
from warehouse.readers import read_structured
from warehouse.textgrid import GridCells, load_movingai_map, parse_grid, run_boxes, zone_cells
from warehouse.validate import Blame, validate_layout, validate_world
from warehouse.zones import ALL_ZONES, MAX_ZONE_ITEMS, ZONES, ZoneName

LAYOUT_KEYS = frozenset(
    {
        "name",
        "size",
        "cell_size",
        "vehicle_radius",
        "wall_thickness",
        "grid",
        "obstacles",
        "start_zone",
        "cargo_zone",
        "drop_zone",
        "cargo",
        "vehicles",
        "description",
    }
)
OBSTACLE_KEYS = frozenset({"center", "size", "yaw"})
RECTANGLE_KEYS = ("from", "to")
_ZONE_CHARS = {"start_zone": "'.' or '@'", "cargo_zone": "'.' or '$'", "drop_zone": "none"}


class _Where:
    """Formats ``file:line[:column]: problem`` messages from field paths.

    ``lines`` maps field paths to 1-based lines; ``columns`` maps the path of a string (a
    line of a ``grid:`` block, ``grid[i]``) to the column of its first character, so that
    ``grid[i][j]`` names the line and column of character ``j``.
    """

    def __init__(self, source: str, lines: Mapping[str, int], columns: Mapping[str, int]):
        self.source = source
        self.lines = dict(lines)  # a copy: POGEMA letters add the lines of their vehicles
        self.columns = columns

    def fail(self, path: str, problem: str) -> LayoutError:
        return LayoutError(f"{self.at(path)}: {problem}")

    def at(self, path: str) -> str:
        """``file:line[:column]`` of a field path (as far as its lines are known)."""
        probe = path
        while probe and probe not in self.lines:
            parent = re.sub(r"(\.?[^.\[\]]+|\[\d+\])$", "", probe)
            probe = "" if parent == probe else parent
        at = self.source
        if probe in self.lines:
            at += f":{self.lines[probe]}"
            char = re.fullmatch(r"\[(\d+)\]", path[len(probe) :])
            if probe in self.columns and char:
                at += f":{self.columns[probe] + int(char.group(1))}"
        return at


def _unknown(mapping: Mapping[Any, Any], allowed: Collection[str]) -> list[str]:
    """The keys of ``mapping`` not in ``allowed``, as sorted strings (YAML keys may be ints or
    None, which do not sort together)."""
    return sorted(str(key) for key in mapping if key not in allowed)


def _number(where: _Where, path: str, value: Any, *, positive: bool = False) -> float:
    number = math.nan
    if isinstance(value, int | float) and not isinstance(value, bool):
        try:
            number = float(value)
        except OverflowError:  # an int of over 308 digits
            shown = reprlib.repr(value)
            raise where.fail(path, f"field '{path}' is too large a number, got {shown}") from None
    if not math.isfinite(number):
        raise where.fail(path, f"field '{path}' must be a number, got {reprlib.repr(value)}")
    if positive and number <= 0:
        raise where.fail(path, f"field '{path}' must be positive, got {value!r}")
    return number


def _length(where: _Where, path: str, value: Any) -> float:
    """A positive number within the geometry's bounds (``geometry.MIN_LENGTH`` to
    ``MAX_LENGTH`` metres)."""
    number = _number(where, path, value, positive=True)
    problem = length_problem(f"field '{path}'", number)
    if problem is not None:
        raise where.fail(path, problem)
    return number


def _pair(where: _Where, path: str, value: Any, *, length: bool = False) -> Point:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise where.fail(path, f"field '{path}' must be a pair [x, y], got {reprlib.repr(value)}")
    read = _length if length else _number
    return read(where, f"{path}[0]", value[0]), read(where, f"{path}[1]", value[1])


def _points(where: _Where, path: str, value: Any) -> tuple[Point, ...]:
    if not isinstance(value, list):
        raise where.fail(path, f"field '{path}' must be a list of [x, y] pairs, got {value!r}")
    return tuple(_pair(where, f"{path}[{i}]", p) for i, p in enumerate(value))


def _obstacle(where: _Where, path: str, value: Any) -> Box:
    if not isinstance(value, Mapping):
        raise where.fail(path, f"'{path}' must be a mapping with center and size, got {value!r}")
    unknown = _unknown(value, OBSTACLE_KEYS)
    if unknown:
        raise where.fail(
            f"{path}.{unknown[0]}",
            f"unknown key {unknown[0]!r} in {path}; allowed: {', '.join(sorted(OBSTACLE_KEYS))}",
        )
    for key in ("center", "size"):
        if key not in value:
            raise where.fail(path, f"'{path}' lacks the required key '{key}'")
    yaw = _number(where, f"{path}.yaw", value.get("yaw", 0.0))
    if abs(yaw) > MAX_YAW_DEG:
        raise where.fail(
            f"{path}.yaw",
            f"field '{path}.yaw' must be in [-{MAX_YAW_DEG:g}, {MAX_YAW_DEG:g}] "
            f"degrees, got {yaw!r}",
        )
    return Box(
        center=_pair(where, f"{path}.center", value["center"]),
        size=_pair(where, f"{path}.size", value["size"], length=True),
        yaw_deg=yaw,
    )


def _cell(where: _Where, path: str, value: Any, shape: tuple[int, int]) -> Cell:
    rows, cols = shape
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or any(isinstance(v, bool) or not isinstance(v, int) for v in value)
    ):
        raise where.fail(path, f"'{path}' must be a cell [col, row] of integers, got {value!r}")
    col, row = value
    if not (0 <= col < cols and 0 <= row < rows):
        raise where.fail(
            path,
            f"{path} cell ({col}, {row}) is outside the {cols} x {rows}-cell world "
            f"(columns 0..{cols - 1}, rows 0..{rows - 1})",
        )
    return col, row


Corners = list[tuple[Cell, Cell]]
"""The inclusive corner cells of a zone's items (a cell is an item with equal corners)."""


def _zone(
    where: _Where, zone: ZoneName, value: Any, shape: tuple[int, int]
) -> tuple[tuple[Cell, ...], Corners]:
    """An explicit zone's cells, and the corners of its items, so that errors name the item."""
    shape_hint = "cells [col, row] or rectangles {from: [c0, r0], to: [c1, r1]}"
    if not isinstance(value, list):
        raise where.fail(zone, f"field '{zone}' must be a list of {shape_hint}, got {value!r}")
    if not value:
        raise where.fail(
            zone, f"field '{zone}' is empty; list {shape_hint}, or leave it out (every free cell)"
        )
    if len(value) > MAX_ZONE_ITEMS:
        raise where.fail(
            zone,
            f"field '{zone}' lists {len(value):,} items, more than the {MAX_ZONE_ITEMS:,} "
            "allowed; give blocks of cells as rectangles {from, to}",
        )
    corners: Corners = []
    for i, item in enumerate(value):
        path = f"{zone}[{i}]"
        if isinstance(item, Mapping):
            extra = _unknown(item, RECTANGLE_KEYS)
            missing = [key for key in RECTANGLE_KEYS if key not in item]
            if extra or missing:
                raise where.fail(
                    path,
                    f"rectangle {path} takes exactly the keys 'from' and 'to' (inclusive "
                    f"corner cells), got {sorted(map(str, item))}",
                )
            corners.append(
                (
                    _cell(where, f"{path}.from", item["from"], shape),
                    _cell(where, f"{path}.to", item["to"], shape),
                )
            )
        else:
            cell = _cell(where, path, item, shape)
            corners.append((cell, cell))
    return zone_cells(_covered(corners, shape)), corners


def _covered(corners: Corners, shape: tuple[int, int]) -> np.ndarray:
    """``(rows, cols)`` bool: the cells inside any item, in one pass over the world."""
    ends = np.asarray(corners, dtype=np.int64).reshape(-1, 2, 2)
    return range_mask(shape, ends.min(axis=1), ends.max(axis=1))


def _first_item(corners: Corners, cell: Cell) -> int:
    """The index of the first item holding ``cell``."""
    col, row = cell
    return next(
        i
        for i, ((c0, r0), (c1, r1)) in enumerate(corners)
        if min(c0, c1) <= col <= max(c0, c1) and min(r0, r1) <= row <= max(r0, r1)
    )


def _grid(where: _Where, value: Any) -> GridCells:
    if not isinstance(value, str):
        raise where.fail(
            "grid",
            "field 'grid' must be a multi-line string (one row per line, north row first; "
            f"use 'grid: |'), got {type(value).__name__}",
        )
    cells = parse_grid(
        value, lambda line, col, problem: where.fail(f"grid[{line}][{col}]", problem)
    )
    if "@" in value and "#" not in value:
        warnings.warn(
            f"{where.at('grid')}: field 'grid' has '@' cells but no '#': in a grid block "
            "'@' is a start-zone cell, not an obstacle as in a MovingAI .map body pasted "
            "here; write obstacles as '#' (or load the .map file itself)",
            stacklevel=2,
        )
    return cells


def _grid_size(where: _Where, data: Mapping[str, Any], cells: GridCells, cs: float) -> Point:
    rows, cols = cells.blocked.shape
    derived = (cols * cs, rows * cs)
    if "size" not in data:
        return derived
    size = _pair(where, "size", data["size"], length=True)
    if not all(math.isclose(a, b, rel_tol=1e-9) for a, b in zip(size, derived, strict=True)):
        raise where.fail(
            "size",
            f"field 'size' {list(size)} disagrees with the grid: {cols} x {rows} cells of "
            f"{cs} m make {list(derived)}; fix it or leave it out",
        )
    return size


def _grid_blame(zone: ZoneName, cell: Cell | None, cells: GridCells) -> tuple[str, str]:
    if cell is None:
        return "grid", f"{zone} (the grid's cells marked {_ZONE_CHARS[zone]})"
    col, row = cell
    return f"grid[{cells.first_line + row}][{col}]", f"grid row {row}, column {col}"


def _zones(
    where: _Where, data: Mapping[str, Any], base: Layout, cells: GridCells | None
) -> tuple[dict[str, tuple[Cell, ...] | None], Blame]:
    """The zones of a layout (explicit keys replace the grid's) and who to blame for a cell.

    A grid's zone is None (every free cell) unless a character narrows it, as for maps.
    """
    narrowed: dict[str, tuple[bool, np.ndarray]] = {}
    if cells is not None:
        narrowed = {
            "start_zone": (cells.marked_start, cells.start),
            "cargo_zone": (cells.marked_cargo, cells.cargo),
        }
    zones: dict[str, tuple[Cell, ...] | None] = {}
    items: dict[str, Corners] = {}
    for zone in ALL_ZONES:
        if zone in data:
            zones[zone], items[zone] = _zone(where, zone, data[zone], base.shape)
        elif zone in narrowed and narrowed[zone][0]:
            zones[zone] = zone_cells(narrowed[zone][1])
        else:
            zones[zone] = None

    def blame(zone: ZoneName, cell: Cell | None) -> tuple[str, str]:
        if zone not in items:
            assert cells is not None, "only a grid or an explicit key gives a zone"
            return _grid_blame(zone, cell, cells)
        if cell is None:
            return zone, zone
        path = f"{zone}[{_first_item(items[zone], cell)}]"
        return path, f"item {path}"

    return zones, blame


def _agents(
    where: _Where, data: Mapping[str, Any], cells: GridCells | None, cs: float
) -> tuple[tuple[Point, ...], tuple[Point, ...]]:
    """The fixed vehicles and cargo: the ``vehicles``/``cargo`` keys, or a grid's POGEMA
    letters (agent ``i``'s target is cargo ``i``, the goal of ``task="mapf"``)."""
    if cells is None or not cells.agents:
        return (_points(where, "vehicles", data.get("vehicles", [])),
                _points(where, "cargo", data.get("cargo", [])))
    for key in ("vehicles", "cargo"):
        if key in data:
            raise where.fail(
                key,
                f"the grid's letters (agents a-z, targets A-Z) and the key '{key}' both place "
                "agents; keep one of them",
            )
    for kind, placed in (("vehicles", cells.agents), ("cargo", cells.targets)):
        for i, (_, row) in enumerate(placed):  # messages about a vehicle name its letter's line
            line = where.lines.get(f"grid[{cells.first_line + row}]")
            if line is not None:
                where.lines[f"{kind}[{i}]"] = line

    def centres(placed: tuple[Cell, ...]) -> tuple[Point, ...]:
        return tuple(((c + 0.5) * cs, (r + 0.5) * cs) for c, r in placed)

    return centres(cells.agents), centres(cells.targets)


def parse_layout(
    data: Any,
    source: str = "<data>",
    lines: Mapping[str, int] | None = None,
    columns: Mapping[str, int] | None = None,
) -> Layout:
    """Build and validate a :class:`Layout` from a mapping in the file schema.

    Args:
        data: the parsed mapping (keys as in the README's layout schema).
        source: name of the origin used in error messages.
        lines: optional map from field path to 1-based line, for error messages.
        columns: optional map from the path of a ``grid:`` line (``grid[i]``) to the column
            of its first character, for error messages.

    Raises:
        LayoutError: on any unknown key, wrong type, bad value or invalid placement.
    """
    where = _Where(source, lines or {}, columns or {})
    if not isinstance(data, Mapping):
        raise where.fail("", f"a layout must be a mapping of keys, got {type(data).__name__}")
    unknown = _unknown(data, LAYOUT_KEYS)
    if unknown:
        raise where.fail(
            unknown[0], f"unknown key {unknown[0]!r}; allowed: {', '.join(sorted(LAYOUT_KEYS))}"
        )
    zoned = bool({"grid", *ZONES} & set(data))
    required = [] if "grid" in data else ["size"]
    if not zoned:
        required += ["cargo", "vehicles"]
    for key in required:
        if key not in data:
            raise where.fail("", f"missing required key '{key}'")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise where.fail("name", f"field 'name' must be a non-empty string, got {name!r}")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise where.fail("obstacles", "field 'obstacles' must be a list of boxes")
    cs = _length(where, "cell_size", data.get("cell_size", 1.0))
    radius = _length(where, "vehicle_radius", data.get("vehicle_radius", 0.3))
    cells = _grid(where, data["grid"]) if "grid" in data else None
    if cells is not None and radius >= cs / 2:
        raise where.fail(
            "vehicle_radius",
            f"vehicle_radius {radius} must be below half the cell size ({cs / 2}) with a "
            "grid, so that the grid's free cells stay free",
        )
    grid_boxes = run_boxes(cells.blocked, cs) if cells is not None else ()
    too_many = boxes_count_problem("the grid and 'obstacles'", len(grid_boxes) + len(obstacles))
    if too_many is not None:
        raise where.fail("obstacles", too_many)
    vehicles, cargo = _agents(where, data, cells, cs)
    base = Layout(
        name=name,
        size=(
            _grid_size(where, data, cells, cs)
            if cells is not None
            else _pair(where, "size", data["size"], length=True)
        ),
        cell_size=cs,
        vehicle_radius=radius,
        wall_thickness=_length(where, "wall_thickness", data.get("wall_thickness", 0.5)),
        obstacles=grid_boxes
        + tuple(_obstacle(where, f"obstacles[{i}]", o) for i, o in enumerate(obstacles)),
        cargo=cargo,
        vehicles=vehicles,
        source=source,
    )
    drop = ", or leave it out to draw them from the zones" if zoned else ""
    if "vehicles" in data and not base.vehicles:
        raise where.fail("vehicles", f"field 'vehicles' needs at least one start position{drop}")
    if "cargo" in data and not base.cargo:
        raise where.fail("cargo", f"field 'cargo' needs at least one cargo position{drop}")
    validate_world(base, where.fail)
    zones, blame = _zones(where, data, base, cells)
    layout = replace(base, start_zone=zones["start_zone"], cargo_zone=zones["cargo_zone"],
                     drop_zone=zones["drop_zone"])
    validate_layout(layout, where.fail, blame)
    return layout


def _load_structured(path: Path) -> Layout:
    data, lines, columns = read_structured(path)
    return parse_layout(data, str(path), lines, columns)


def load_layout(path: str | Path) -> Layout:
    """Load a layout file: ``.yaml``/``.yml``/``.json`` in the layout schema, or a ``.map``."""
    path = Path(path)
    if not path.exists():  # anything else there (a FIFO, a device) is refused by its reader
        raise LayoutError(f"{path}: no such layout file")
    suffix = path.suffix.lower()
    if suffix == ".map":
        return load_movingai_map(path)
    if suffix in (".yaml", ".yml", ".json"):
        return _load_structured(path)
    raise LayoutError(f"{path}: unknown layout format '{suffix}'; use .yaml, .yml, .json or .map")

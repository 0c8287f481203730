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
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from warehouse.errors import LayoutError
from warehouse.layout import Box, Cell, Layout, Point
from warehouse.textgrid import GridCells, load_movingai_map, parse_grid, run_boxes, zone_cells
from warehouse.validate import Blame, validate_layout, validate_world
from warehouse.zones import ZONES, ZoneName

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
        "cargo",
        "vehicles",
        "description",
    }
)
OBSTACLE_KEYS = frozenset({"center", "size", "yaw"})
RECTANGLE_KEYS = ("from", "to")
_ZONE_CHARS = {"start_zone": "'.' or '@'", "cargo_zone": "'.' or '$'"}


class _Where:
    """Formats ``file:line[:column]: problem`` messages from field paths.

    ``lines`` maps field paths to 1-based lines; ``columns`` maps the path of a string (a
    line of a ``grid:`` block, ``grid[i]``) to the column of its first character, so that
    ``grid[i][j]`` names the line and column of character ``j``.
    """

    def __init__(self, source: str, lines: Mapping[str, int], columns: Mapping[str, int]):
        self.source = source
        self.lines = lines
        self.columns = columns

    def fail(self, path: str, problem: str) -> LayoutError:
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
        return LayoutError(f"{at}: {problem}")


def _node_lines(
    node: yaml.Node, path: str, out: dict[str, int], columns: dict[str, int], text: list[str]
) -> None:
    """Record the 1-based line of every field path in a composed YAML tree, and the line and
    first column of every line of a literal block string (``path[i]``)."""
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            child = f"{path}.{key.value}" if path else str(key.value)
            _node_lines(value, child, out, columns, text)
            out[child] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _node_lines(item, f"{path}[{i}]", out, columns, text)
    elif isinstance(node, yaml.ScalarNode) and node.style == "|":
        # A literal block starts on the line after its indicator and keeps every line, so
        # value line i is file line start + 1 + i, indented by what the value lacks.
        for i, line in enumerate(node.value.split("\n")):
            at = node.start_mark.line + 1 + i
            if at < len(text):
                out[f"{path}[{i}]"] = at + 1
                columns[f"{path}[{i}]"] = len(text[at]) - len(line) + 1


def _number(where: _Where, path: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise where.fail(path, f"field '{path}' must be a number, got {value!r}")
    if positive and value <= 0:
        raise where.fail(path, f"field '{path}' must be positive, got {value!r}")
    return float(value)


def _pair(where: _Where, path: str, value: Any, *, positive: bool = False) -> Point:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise where.fail(path, f"field '{path}' must be a pair [x, y], got {value!r}")
    return (
        _number(where, f"{path}[0]", value[0], positive=positive),
        _number(where, f"{path}[1]", value[1], positive=positive),
    )


def _points(where: _Where, path: str, value: Any) -> tuple[Point, ...]:
    if not isinstance(value, list):
        raise where.fail(path, f"field '{path}' must be a list of [x, y] pairs, got {value!r}")
    return tuple(_pair(where, f"{path}[{i}]", p) for i, p in enumerate(value))


def _obstacle(where: _Where, path: str, value: Any) -> Box:
    if not isinstance(value, Mapping):
        raise where.fail(path, f"'{path}' must be a mapping with center and size, got {value!r}")
    unknown = sorted(set(value) - OBSTACLE_KEYS)
    if unknown:
        raise where.fail(
            f"{path}.{unknown[0]}",
            f"unknown key '{unknown[0]}' in {path}; allowed: {', '.join(sorted(OBSTACLE_KEYS))}",
        )
    for key in ("center", "size"):
        if key not in value:
            raise where.fail(path, f"'{path}' lacks the required key '{key}'")
    return Box(
        center=_pair(where, f"{path}.center", value["center"]),
        size=_pair(where, f"{path}.size", value["size"], positive=True),
        yaw_deg=_number(where, f"{path}.yaw", value.get("yaw", 0.0)),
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


def _zone(
    where: _Where, zone: ZoneName, value: Any, shape: tuple[int, int]
) -> tuple[tuple[Cell, ...], np.ndarray]:
    """An explicit zone's cells, and the ``(rows, cols)`` index of the first item holding each
    cell (-1: none), so that errors name the item."""
    shape_hint = "cells [col, row] or rectangles {from: [c0, r0], to: [c1, r1]}"
    if not isinstance(value, list):
        raise where.fail(zone, f"field '{zone}' must be a list of {shape_hint}, got {value!r}")
    if not value:
        raise where.fail(
            zone, f"field '{zone}' is empty; list {shape_hint}, or leave it out (every free cell)"
        )
    corners: list[tuple[Cell, Cell]] = []
    for i, item in enumerate(value):
        path = f"{zone}[{i}]"
        if isinstance(item, Mapping):
            extra = sorted(set(item) - set(RECTANGLE_KEYS))
            missing = [key for key in RECTANGLE_KEYS if key not in item]
            if extra or missing:
                raise where.fail(
                    path,
                    f"rectangle {path} takes exactly the keys 'from' and 'to' (inclusive "
                    f"corner cells), got {sorted(item)}",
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
    item_of = np.full(shape, -1, dtype=np.int64)
    for i in reversed(range(len(corners))):  # filled last-first, so the first item wins
        (c0, r0), (c1, r1) = corners[i]
        item_of[min(r0, r1) : max(r0, r1) + 1, min(c0, c1) : max(c0, c1) + 1] = i
    return zone_cells(item_of >= 0), item_of


def _grid(where: _Where, value: Any) -> GridCells:
    if not isinstance(value, str):
        raise where.fail(
            "grid",
            "field 'grid' must be a multi-line string (one row per line, north row first; "
            f"use 'grid: |'), got {type(value).__name__}",
        )
    return parse_grid(value, lambda line, col, problem: where.fail(f"grid[{line}][{col}]", problem))


def _grid_size(where: _Where, data: Mapping[str, Any], cells: GridCells, cs: float) -> Point:
    rows, cols = cells.blocked.shape
    derived = (cols * cs, rows * cs)
    if "size" not in data:
        return derived
    size = _pair(where, "size", data["size"], positive=True)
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
    items: dict[str, np.ndarray] = {}
    for zone in ZONES:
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
        path = f"{zone}[{items[zone][cell[1], cell[0]]}]"
        return path, f"item {path}"

    return zones, blame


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
    unknown = sorted(set(data) - LAYOUT_KEYS)
    if unknown:
        raise where.fail(
            unknown[0], f"unknown key '{unknown[0]}'; allowed: {', '.join(sorted(LAYOUT_KEYS))}"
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
    cs = _number(where, "cell_size", data.get("cell_size", 1.0), positive=True)
    radius = _number(where, "vehicle_radius", data.get("vehicle_radius", 0.3), positive=True)
    cells = _grid(where, data["grid"]) if "grid" in data else None
    if cells is not None and radius >= cs / 2:
        raise where.fail(
            "vehicle_radius",
            f"vehicle_radius {radius} must be below half the cell size ({cs / 2}) with a "
            "grid, so that the grid's free cells stay free",
        )
    base = Layout(
        name=name,
        size=(
            _grid_size(where, data, cells, cs)
            if cells is not None
            else _pair(where, "size", data["size"], positive=True)
        ),
        cell_size=cs,
        vehicle_radius=radius,
        wall_thickness=_number(
            where, "wall_thickness", data.get("wall_thickness", 0.5), positive=True
        ),
        obstacles=(run_boxes(cells.blocked, cs) if cells is not None else ())
        + tuple(_obstacle(where, f"obstacles[{i}]", o) for i, o in enumerate(obstacles)),
        cargo=_points(where, "cargo", data.get("cargo", [])),
        vehicles=_points(where, "vehicles", data.get("vehicles", [])),
        source=source,
    )
    drop = ", or leave it out to draw them from the zones" if zoned else ""
    if "vehicles" in data and not base.vehicles:
        raise where.fail("vehicles", f"field 'vehicles' needs at least one start position{drop}")
    if "cargo" in data and not base.cargo:
        raise where.fail("cargo", f"field 'cargo' needs at least one cargo position{drop}")
    validate_world(base, where.fail)
    zones, blame = _zones(where, data, base, cells)
    layout = replace(base, start_zone=zones["start_zone"], cargo_zone=zones["cargo_zone"])
    validate_layout(layout, where.fail, blame)
    return layout


def _load_structured(path: Path) -> Layout:
    text = path.read_text(encoding="utf-8")
    try:
        # JSON is (for layout files) a subset of YAML, so one safe loader gives both line numbers.
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = getattr(exc, "problem", None) or str(exc)
        raise LayoutError(f"{at}: not valid YAML/JSON: {problem}") from None
    lines: dict[str, int] = {}
    columns: dict[str, int] = {}
    if node is not None:
        _node_lines(node, "", lines, columns, text.splitlines())
    return parse_layout(data, str(path), lines, columns)


def load_layout(path: str | Path) -> Layout:
    """Load a layout file: ``.yaml``/``.yml``/``.json`` in the layout schema, or a ``.map``."""
    path = Path(path)
    if not path.is_file():
        raise LayoutError(f"{path}: no such layout file")
    suffix = path.suffix.lower()
    if suffix == ".map":
        return load_movingai_map(path)
    if suffix in (".yaml", ".yml", ".json"):
        return _load_structured(path)
    raise LayoutError(f"{path}: unknown layout format '{suffix}'; use .yaml, .yml, .json or .map")

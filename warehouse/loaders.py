"""Loaders of warehouse layouts: YAML/JSON layout files and MovingAI ``.map`` grids.

:func:`load_layout` reads YAML or JSON files (schema in the README) and MovingAI ``.map``
grids. Every loader validates completely before returning, so a half-valid layout is never
handed out: a problem raises :class:`~warehouse.errors.LayoutError` naming the file, the
field (and its line) and what to change.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from warehouse.errors import LayoutError
from warehouse.layout import Box, Layout, Point
from warehouse.validate import validate_layout

LAYOUT_KEYS = frozenset(
    {
        "name",
        "size",
        "cell_size",
        "vehicle_radius",
        "wall_thickness",
        "obstacles",
        "cargo",
        "vehicles",
        "description",
    }
)
OBSTACLE_KEYS = frozenset({"center", "size", "yaw"})
MAP_BLOCKED = frozenset("@TOW")
MAP_FREE = frozenset(".GS")


class _Where:
    """Formats ``file:line: field`` prefixes for error messages."""

    def __init__(self, source: str, lines: dict[str, int]):
        self.source = source
        self.lines = lines

    def fail(self, path: str, problem: str) -> LayoutError:
        probe = path
        while probe and probe not in self.lines:
            parent = re.sub(r"(\.?[^.\[\]]+|\[\d+\])$", "", probe)
            probe = "" if parent == probe else parent
        line = self.lines.get(probe)
        at = f"{self.source}:{line}" if line is not None else self.source
        return LayoutError(f"{at}: {problem}")


def _node_lines(node: yaml.Node, path: str, out: dict[str, int]) -> None:
    """Record the 1-based line of every field path in a composed YAML tree."""
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            child = f"{path}.{key.value}" if path else str(key.value)
            out[child] = key.start_mark.line + 1
            _node_lines(value, child, out)
            out[child] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _node_lines(item, f"{path}[{i}]", out)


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


def parse_layout(data: Any, source: str = "<data>", lines: dict[str, int] | None = None) -> Layout:
    """Build and validate a :class:`Layout` from a mapping in the file schema.

    Args:
        data: the parsed mapping (keys as in the README's layout schema).
        source: name of the origin used in error messages.
        lines: optional map from field path to 1-based line, for error messages.

    Raises:
        LayoutError: on any unknown key, wrong type, bad value or invalid placement.
    """
    where = _Where(source, lines or {})
    if not isinstance(data, Mapping):
        raise where.fail("", f"a layout must be a mapping of keys, got {type(data).__name__}")
    unknown = sorted(set(data) - LAYOUT_KEYS)
    if unknown:
        raise where.fail(
            unknown[0], f"unknown key '{unknown[0]}'; allowed: {', '.join(sorted(LAYOUT_KEYS))}"
        )
    for key in ("size", "cargo", "vehicles"):
        if key not in data:
            raise where.fail("", f"missing required key '{key}'")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise where.fail("name", f"field 'name' must be a non-empty string, got {name!r}")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise where.fail("obstacles", "field 'obstacles' must be a list of boxes")
    layout = Layout(
        name=name,
        size=_pair(where, "size", data["size"], positive=True),
        cell_size=_number(where, "cell_size", data.get("cell_size", 1.0), positive=True),
        vehicle_radius=_number(
            where, "vehicle_radius", data.get("vehicle_radius", 0.3), positive=True
        ),
        wall_thickness=_number(
            where, "wall_thickness", data.get("wall_thickness", 0.5), positive=True
        ),
        obstacles=tuple(_obstacle(where, f"obstacles[{i}]", o) for i, o in enumerate(obstacles)),
        cargo=_points(where, "cargo", data["cargo"]),
        vehicles=_points(where, "vehicles", data["vehicles"]),
        source=source,
    )
    if not layout.vehicles:
        raise where.fail("vehicles", "field 'vehicles' needs at least one start position")
    if not layout.cargo:
        raise where.fail("cargo", "field 'cargo' needs at least one cargo position")
    validate_layout(layout, where.fail)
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
    if node is not None:
        _node_lines(node, "", lines)
    return parse_layout(data, str(path), lines)


def load_movingai_map(
    path: str | Path, *, cell_size: float = 1.0, vehicle_radius: float = 0.3
) -> Layout:
    """Load a MovingAI ``.map`` grid; every blocked cell becomes a box obstacle.

    Horizontal runs of blocked cells are merged into one box each (the same union, fewer
    collision objects). The layout has no vehicles or cargo: scenario files supply them.

    Raises:
        LayoutError: on a malformed header, a wrong row count or width, or an unknown
            terrain character, naming the line.
    """
    path = Path(path)
    if not 0 < vehicle_radius < cell_size / 2:
        raise LayoutError(
            f"{path}: vehicle_radius {vehicle_radius} must be in (0, cell_size / 2) so that a "
            "map's free cells stay free"
        )
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise LayoutError(f"{path}: cannot read map: {exc.strerror}") from None
    header: dict[str, str] = {}
    expected = ("type", "height", "width", "map")
    for i, key in enumerate(expected):
        words = lines[i].split() if i < len(lines) else []
        if not words or words[0] != key or (key != "map" and len(words) != 2):
            shown = lines[i] if i < len(lines) else "<end of file>"
            form = "map" if key == "map" else f"{key} <value>"
            raise LayoutError(
                f"{path}:{i + 1}: malformed map header: expected '{form}', got {shown!r}"
            )
        if key != "map":
            header[key] = words[1]
    try:
        height, width = int(header["height"]), int(header["width"])
    except ValueError:
        raise LayoutError(
            f"{path}:2: malformed map header: height and width must be integers"
        ) from None
    if height <= 0 or width <= 0:
        raise LayoutError(f"{path}:2: malformed map header: height and width must be positive")
    rows = lines[4 : 4 + height]
    if len(rows) != height:
        raise LayoutError(f"{path}: header says height {height} but the map has {len(rows)} rows")
    boxes: list[Box] = []
    for r, row in enumerate(rows):
        if len(row) != width:
            raise LayoutError(
                f"{path}:{r + 5}: row has {len(row)} cells, header says width {width}"
            )
        bad = set(row) - MAP_BLOCKED - MAP_FREE
        if bad:
            raise LayoutError(f"{path}:{r + 5}: unknown terrain character {sorted(bad)[0]!r}")
        c = 0
        while c < width:
            if row[c] in MAP_BLOCKED:
                start = c
                while c < width and row[c] in MAP_BLOCKED:
                    c += 1
                boxes.append(
                    Box(
                        center=((start + c) / 2 * cell_size, (r + 0.5) * cell_size),
                        size=((c - start) * cell_size, cell_size),
                    )
                )
            else:
                c += 1
    return Layout(
        name=path.stem,
        size=(width * cell_size, height * cell_size),
        cell_size=cell_size,
        vehicle_radius=vehicle_radius,
        obstacles=tuple(boxes),
        source=str(path),
    )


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

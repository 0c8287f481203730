"""Layout loading: the schema, every documented error, and the MovingAI maps."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from warehouse import LayoutError, load_layout, load_movingai_map
from warehouse.geometry import FREE, occupancy_grid

TINY = """\
name: tiny
size: [6, 4]            # width, height in metres
cell_size: 1.0
vehicle_radius: 0.3
obstacles:              # boxes: centre and size in metres, optional yaw in degrees
  - {center: [3.5, 1.5], size: [1, 1]}
cargo: [[4.5, 1.5], [1.5, 2.5]]
vehicles: [[0.5, 0.5]]
"""


def write(tmp_path: Path, text: str, name: str = "layout.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_tiny_layout_loads(tmp_path):
    layout = load_layout(write(tmp_path, TINY))
    assert layout.name == "tiny"
    assert layout.shape == (4, 6)
    assert layout.cargo_cells().tolist() == [[4, 1], [1, 2]]
    assert layout.vehicle_cells().tolist() == [[0, 0]]
    grid = occupancy_grid(layout)
    assert grid[1, 3] != FREE
    assert (grid != FREE).sum() == 1


def test_json_layout_loads_like_yaml(tmp_path):
    data = {
        "name": "tiny",
        "size": [6, 4],
        "cell_size": 1.0,
        "vehicle_radius": 0.3,
        "obstacles": [{"center": [3.5, 1.5], "size": [1, 1]}],
        "cargo": [[4.5, 1.5], [1.5, 2.5]],
        "vehicles": [[0.5, 0.5]],
    }
    from_json = load_layout(write(tmp_path, json.dumps(data, indent=2), "tiny.json"))
    assert from_json == load_layout(write(tmp_path, TINY))


def test_rotated_obstacle_blocks_cells_along_its_diagonal(tmp_path):
    text = TINY.replace(
        "{center: [3.5, 1.5], size: [1, 1]}", "{center: [3, 2], size: [3, 0.4], yaw: 45}"
    )
    text = text.replace("[[4.5, 1.5], [1.5, 2.5]]", "[[5.5, 3.5]]")
    grid = occupancy_grid(load_layout(write(tmp_path, text)))
    blocked = {(int(c), int(r)) for r, c in np.argwhere(grid != FREE)}
    assert {(2, 1), (3, 2)} <= blocked
    assert (2, 2) not in blocked or (3, 1) not in blocked  # a 45-degree band, not a square


UNREACHABLE = """\
size: [6, 4]
obstacles:
  - {center: [4.5, 0.5], size: [1, 1]}
  - {center: [5.5, 1.5], size: [1, 1]}
cargo:
  - [1.5, 2.5]
  - [5.5, 0.5]
vehicles: [[0.5, 0.5]]
"""

BAD_LAYOUTS = {
    "unknown key": (TINY + "colour: red\n", ":9:", "unknown key 'colour'"),
    "unknown obstacle key": (
        TINY.replace("size: [1, 1]}", "size: [1, 1], height: 2}"),
        ":6:",
        "unknown key 'height'",
    ),
    "wrong type": (TINY.replace("size: [6, 4]", "size: big"), ":2:", "must be a pair"),
    "wrong scalar type": (
        TINY.replace("cell_size: 1.0", "cell_size: one"),
        ":3:",
        "must be a number",
    ),
    "non-positive size": (TINY.replace("size: [6, 4]", "size: [0, 4]"), ":2:", "must be positive"),
    "non-positive obstacle size": (
        TINY.replace("size: [1, 1]", "size: [-1, 1]"),
        ":6:",
        "must be positive",
    ),
    "cargo outside the world": (
        TINY.replace("[[4.5, 1.5], [1.5, 2.5]]", "[[4.5, 1.5], [7.5, 2.5]]"),
        ":7:",
        "outside",
    ),
    "start outside the world": (
        TINY.replace("vehicles: [[0.5, 0.5]]", "vehicles: [[0.5, -0.5]]"),
        ":8:",
        "outside",
    ),
    "obstacle outside the world": (
        TINY.replace("center: [3.5, 1.5]", "center: [5.8, 1.5]"),
        ":6:",
        "extends outside",
    ),
    "cargo inside an obstacle": (
        TINY.replace("[[4.5, 1.5], [1.5, 2.5]]", "[[3.5, 1.5], [1.5, 2.5]]"),
        ":7:",
        "inside an obstacle",
    ),
    "start inside an obstacle": (
        TINY.replace("vehicles: [[0.5, 0.5]]", "vehicles: [[3.4, 1.6]]"),
        ":8:",
        "inside an obstacle",
    ),
    "two starts in one cell": (
        TINY.replace("vehicles: [[0.5, 0.5]]", "vehicles: [[0.5, 0.5], [0.8, 0.2]]"),
        ":8:",
        "shares cell (0, 0)",
    ),
    "two cargoes in one cell": (
        TINY.replace("[[4.5, 1.5], [1.5, 2.5]]", "[[4.5, 1.5], [4.2, 1.2]]"),
        ":7:",
        "shares cell",
    ),
    "cargo on a start": (
        TINY.replace("[[4.5, 1.5], [1.5, 2.5]]", "[[0.5, 0.5]]"),
        ":7:",
        "start cell",
    ),
    "unreachable cargo": (
        UNREACHABLE,
        ":7:",
        "cannot be reached from any vehicle start",
    ),
    "missing key": (
        TINY.replace("vehicles: [[0.5, 0.5]]\n", ""),
        "layout.yaml:",
        "missing required key 'vehicles'",
    ),
    "size not whole cells": (
        TINY.replace("size: [6, 4]", "size: [6.5, 4]"),
        ":2:",
        "whole number of cells",
    ),
    "footprint larger than a cell": (
        TINY.replace("vehicle_radius: 0.3", "vehicle_radius: 0.7"),
        ":4:",
        "half the cell size",
    ),
    "not a mapping": ("- 1\n- 2\n", "layout.yaml", "must be a mapping"),
    "invalid yaml": (
        TINY.replace("cargo: [[4.5, 1.5], [1.5, 2.5]]", "cargo: [[4.5, 1.5"),
        ":",
        "not valid YAML",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_LAYOUTS))
def test_bad_layout_names_file_line_and_problem(tmp_path, case):
    text, where, problem = BAD_LAYOUTS[case]
    path = write(tmp_path, text)
    with pytest.raises(LayoutError) as error:
        load_layout(path)
    message = str(error.value)
    assert message.startswith(str(path)), message
    assert where in message, message
    assert problem in message, message


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(LayoutError, match="unknown layout format"):
        load_layout(write(tmp_path, TINY, "layout.txt"))
    with pytest.raises(LayoutError, match="no such layout file"):
        load_layout(tmp_path / "absent.yaml")


MAP = "type octile\nheight 2\nwidth 3\nmap\n.@.\nT..\n"
BAD_MAPS = {
    "bad type line": (MAP.replace("type octile", "kind octile"), ":1:", "malformed map header"),
    "non-integer height": (MAP.replace("height 2", "height two"), ":2:", "must be integers"),
    "missing map line": (MAP.replace("map\n", "grid\n"), ":4:", "malformed map header"),
    "row too short": (MAP.replace("T..", "T."), ":6:", "row has 2 cells"),
    "too few rows": (MAP.replace("T..\n", ""), "rows", "height 2"),
    "unknown terrain": (MAP.replace(".@.", ".x."), ":5:", "unknown terrain"),
}


@pytest.mark.parametrize("case", sorted(BAD_MAPS))
def test_bad_map_names_line_and_problem(tmp_path, case):
    text, where, problem = BAD_MAPS[case]
    path = write(tmp_path, text, "bad.map")
    with pytest.raises(LayoutError) as error:
        load_layout(path)
    assert str(path) in str(error.value) and where in str(error.value)
    assert problem in str(error.value)


def test_every_movingai_map_rasterises_to_its_characters(mapf_data):
    maps = sorted(mapf_data.glob("*.map"))
    assert len(maps) >= 6
    for path in maps:
        layout = load_movingai_map(path)
        rows = path.read_text().splitlines()[4:]
        expected = np.array([[ch in "@TOW" for ch in row] for row in rows])
        grid = occupancy_grid(layout)
        assert grid.shape == expected.shape, path.name
        assert np.array_equal(grid != FREE, expected), path.name

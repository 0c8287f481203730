"""Layout files: the schema, grids and zones, every documented error, the MovingAI maps, and
writing layouts back."""

from __future__ import annotations

import json
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warehouse import Layout, LayoutError, load_layout, load_movingai_map
from warehouse.geometry import FREE, occupancy_grid
from warehouse.scenarios import builtin_layout
from warehouse.writers import layout_to_dict, save_layout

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


# --- grid: blocks in POGEMA notation, explicit zones, and writing layouts back -------------

DEPOT = """\
name: depot
grid: |
  @@!....
  @@!.##$
  @@!.##$
obstacles:
  - {center: [2.5, 2.5], size: [0.4, 0.4]}
"""


def chars_of(text: str) -> np.ndarray:
    return np.array([list(row) for row in text.strip("\n").split("\n")])


def expected_zone(chars: np.ndarray, marks: str, narrowing: str) -> tuple | None:
    if not np.isin(chars, list(narrowing)).any():
        return None
    rows, cols = np.nonzero(np.isin(chars, list(marks)))
    return tuple(sorted(zip(cols.tolist(), rows.tolist(), strict=True)))


def test_grid_block_loads_blocked_cells_and_zones(tmp_path):
    layout = load_layout(write(tmp_path, DEPOT))
    chars = chars_of("@@!....\n@@!.##$\n@@!.##$")
    assert layout.size == (7.0, 3.0) and layout.shape == (3, 7)
    assert layout.vehicles == () and layout.cargo == ()
    blocked = occupancy_grid(layout) != FREE
    expected = chars == "#"
    expected[2, 2] = True  # the extra pillar stands in the corridor
    assert np.array_equal(blocked, expected)
    assert layout.start_zone == expected_zone(chars, ".@", "$!")
    assert layout.cargo_zone == expected_zone(chars, ".$", "@!")
    assert {(1, 2), (3, 0)} <= set(layout.start_zone) and (2, 0) not in layout.start_zone
    assert (6, 1) in layout.cargo_zone and (0, 0) not in layout.cargo_zone


def test_plain_pogema_grid_has_no_zones_and_agrees_with_size(tmp_path):
    text = "size: [3, 2]\ngrid: |\n\n  ..#   \n  #..\n\n"
    layout = load_layout(write(tmp_path, text))
    assert layout.start_zone is None and layout.cargo_zone is None
    assert np.array_equal(occupancy_grid(layout) != FREE, chars_of("..#\n#..") == "#")
    assert len(layout.obstacles) == 2


grid_rows = st.integers(2, 6).flatmap(
    lambda cols: (
        st.lists(st.text("#.!$@", min_size=cols, max_size=cols), min_size=1, max_size=5)
        .map(lambda rows: ["." * cols, *rows])  # a full '.' row keeps some start next to cargo
        .filter(lambda rows: "@" not in "".join(rows) or "$" not in "".join(rows))
    )
)


@pytest.mark.filterwarnings("ignore:.*has '@' cells but no '#'")  # tested in test_pogema.py
@settings(max_examples=40, deadline=None)
@given(rows=grid_rows)
def test_any_grid_loads_to_its_characters_and_round_trips(tmp_path_factory, rows):
    tmp_path = tmp_path_factory.mktemp("grid")
    text = "name: g\ngrid: |\n" + "".join(f"  {row}\n" for row in rows)
    try:
        layout = load_layout(write(tmp_path, text))
    except LayoutError as error:  # '@' cells cut off from every cargo cell
        assert "no cell of cargo_zone" in str(error)
        return
    chars = np.array([list(row) for row in rows])
    assert np.array_equal(occupancy_grid(layout) != FREE, chars == "#")
    assert layout.start_zone == expected_zone(chars, ".@", "$!")
    assert layout.cargo_zone == expected_zone(chars, ".$", "@!")
    assert_round_trip(layout, tmp_path / "back.yaml")


def test_explicit_zones_replace_the_grids_and_need_no_agents(tmp_path):
    text = DEPOT + "start_zone:\n  - [6, 0]\n  - {from: [1, 2], to: [0, 1]}\n  - [0, 1]\n"
    layout = load_layout(write(tmp_path, text))
    assert layout.start_zone == ((0, 1), (0, 2), (1, 1), (1, 2), (6, 0))
    boxes = "size: [4, 2]\nobstacles: [{center: [1.5, 0.5], size: [0.3, 0.3], yaw: 45}]\n"
    layout = load_layout(write(tmp_path, boxes + "cargo_zone: [{from: [3, 0], to: [3, 1]}]\n"))
    assert layout.start_zone is None and layout.cargo_zone == ((3, 0), (3, 1))
    assert layout.vehicles == () and layout.cargo == ()


GRID = "name: g\ngrid: |\n  ..#\n  ...\n"
BAD_GRIDS = {
    "unknown grid character": (GRID.replace("  ...", "  .%."), ":4:4:", "character '%'"),
    "ragged row": (GRID.replace("  ...", "  ...."), ":4:6:", "row 1 has 4 cells"),
    "short row after blank lines": (
        GRID.replace("|\n", "|\n\n\n").replace("  ...", "  .."),
        ":6:5:",
        "row 1 has 2 cells but row 0 has 3",
    ),
    "empty grid": ("grid: |\n\n\n", ":2:1:", "has no rows"),
    "grid not a string": ("grid: [1, 2]\n", ":1:", "must be a multi-line string"),
    "grid in a quoted string": ('grid: "..#\\n.%."\n', ":1:", "character '%' at row 1"),
    "size disagrees": (GRID + "size: [3, 3]\n", ":5:", "disagrees with the grid"),
    "radius too wide for a grid": (GRID + "vehicle_radius: 0.5\n", ":5:", "below half"),
    "grid zone cell blocked": (
        GRID.replace("..#\n  ...", "@.#\n  $..")
        + "obstacles: [{center: [0.5, 0.5], size: [1, 1]}]\n",
        ":3:3:",
        "start_zone cell (0, 0) (grid row 0, column 0) is blocked",
    ),
    "zone cell blocked": (
        GRID + "cargo_zone:\n  - [0, 0]\n  - {from: [1, 0], to: [2, 1]}\n",
        ":7:",
        "cargo_zone cell (2, 0) (item cargo_zone[1]) is blocked",
    ),
    "zone cell outside": (GRID + "start_zone: [[0, 0], [3, 1]]\n", ":5:", "(3, 1) is outside"),
    "zone corner outside": (
        GRID + "start_zone:\n  - from: [0, 0]\n    to: [0, 2]\n",
        ":7:",
        "start_zone[0].to cell (0, 2) is outside the 3 x 2-cell world",
    ),
    "empty zone": (GRID + "start_zone: []\n", ":5:", "field 'start_zone' is empty"),
    "malformed cell": (GRID + "start_zone: [[0.5, 1]]\n", ":5:", "of integers"),
    "malformed rectangle": (
        GRID + "cargo_zone: [{from: [0, 0], upto: [1, 1]}]\n",
        ":5:",
        "exactly the keys 'from' and 'to'",
    ),
    "zone cut off from the starts": (
        "grid: |\n  @!#\n  ##$\n",
        ":1:",
        "no cell of cargo_zone (the grid's cells marked '.' or '$') is free and connected",
    ),
    "empty vehicles with zones": (GRID + "vehicles: []\n", ":5:", "or leave it out"),
    "missing size without a grid": ("start_zone: [[0, 0]]\n", ":1:", "key 'size'"),
}


@pytest.mark.parametrize("case", sorted(BAD_GRIDS))
def test_bad_grid_or_zone_names_file_line_column_and_problem(tmp_path, case):
    text, where, problem = BAD_GRIDS[case]
    path = write(tmp_path, text)
    with pytest.raises(LayoutError) as error:
        load_layout(path)
    message = str(error.value)
    assert message.startswith(f"{path}{where}"), message
    assert problem in message, message


def assert_round_trip(layout: Layout, path: Path) -> Layout:
    back = load_layout(save_layout(layout, path))
    assert np.array_equal(occupancy_grid(back), occupancy_grid(layout))
    for name in ("start_zone", "cargo_zone", "vehicles", "cargo", "size", "cell_size"):
        assert getattr(back, name) == getattr(layout, name), name
    assert back.vehicle_radius == layout.vehicle_radius and back.name == layout.name
    return back


@pytest.mark.parametrize("name", ["dynamic", "simple-fixed", "complex-fixed"])
def test_builtin_layouts_round_trip(tmp_path, name):
    layout = builtin_layout(name)
    assert_round_trip(layout, tmp_path / f"{name}.yaml")
    assert ("grid" in layout_to_dict(layout)) == (name == "complex-fixed")


def test_grid_and_zoned_layouts_round_trip(tmp_path, mapf_data):
    depot = load_layout(write(tmp_path, DEPOT))  # the pillar is off the cell grid: boxes
    assert_round_trip(depot, tmp_path / "depot.yaml")
    assert "grid:" not in (tmp_path / "depot.yaml").read_text()
    aligned = replace(depot, obstacles=depot.obstacles[:-1])
    assert_round_trip(aligned, tmp_path / "aligned.yaml")
    assert "grid: |" in (tmp_path / "aligned.yaml").read_text()
    free = np.argwhere(occupancy_grid(aligned).T == FREE).tolist()
    every = replace(aligned, start_zone=tuple(sorted(map(tuple, free))))
    assert "start_zone" in layout_to_dict(every)  # every free cell, yet not None: spelled out
    assert_round_trip(every, tmp_path / "every.yaml")
    maze = load_movingai_map(mapf_data / "maze-32-32-2.map")
    assert maze.start_zone is None and maze.cargo_zone is None
    assert_round_trip(maze, tmp_path / "maze.yaml")


def test_save_layout_refuses_other_suffixes_and_leaves_no_temporary(tmp_path):
    layout = builtin_layout("simple-fixed")
    with pytest.raises(LayoutError, match="writes YAML"):
        save_layout(layout, tmp_path / "out.json")
    save_layout(layout, tmp_path / "out.yaml")
    assert [p.name for p in tmp_path.iterdir()] == ["out.yaml"]

"""Untrusted layout and map files: only regular files under the size cap are read, YAML merge
keys are refused, ``.map`` headers must match the rows, and box and zone counts are capped
before any collision work (issue 24, items 10 and 13)."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import pytest

from warehouse import LayoutError, load_layout, load_movingai_map
from warehouse.geometry import MAX_BOXES
from warehouse.layout import Box, Layout
from warehouse.readers import MAX_FILE_BYTES, MAX_YAML_NODES, read_text
from warehouse.validate import validate_world
from warehouse.zones import MAX_ZONE_ITEMS

GRID = "name: g\ngrid: |\n  ....\n  .##.\n  ....\n"


def quick(call, *args, limit: float = 5.0) -> LayoutError:
    """The LayoutError ``call(*args)`` raises, checking it came within ``limit`` seconds."""
    start = time.perf_counter()
    with pytest.raises(LayoutError) as error:
        call(*args)
    assert time.perf_counter() - start < limit
    assert "\n" not in str(error.value)
    return error.value


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".map"])
def test_a_fifo_is_refused_without_blocking(tmp_path, suffix):
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)
    done: list[BaseException] = []

    def load() -> None:
        try:
            load_layout(fifo)
        except BaseException as exc:  # noqa: BLE001 - handed to the test thread
            done.append(exc)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(5)
    if worker.is_alive():  # unblock the reader so the thread ends, then fail
        with open(fifo, "w"):
            pass
        pytest.fail("load_layout blocked on a FIFO")
    assert isinstance(done[0], LayoutError) and "not a regular file" in str(done[0])


def test_devices_and_folders_are_refused(tmp_path):
    assert "character device" in str(quick(read_text, Path("/dev/zero"), "layout"))
    assert "folder" in str(quick(read_text, tmp_path, "layout"))
    assert "No such file" in str(quick(read_text, tmp_path / "absent.yaml", "layout"))
    assert "not a regular file" in str(quick(load_movingai_map, Path("/dev/zero")))


@pytest.mark.parametrize("name", ["big.yaml", "big.json", "big.map"])
def test_a_file_over_the_size_cap_is_refused_before_parsing(tmp_path, name):
    path = tmp_path / name
    with path.open("w") as handle:
        handle.write("#" * (MAX_FILE_BYTES + 1))
    message = str(quick(load_layout, path, limit=2.0))
    assert f"{MAX_FILE_BYTES:,} bytes" in message and str(path) in message


def test_a_yaml_merge_key_is_refused(tmp_path):
    path = tmp_path / "merge.yaml"
    path.write_text(GRID + "<<: {name: other}\n")
    message = str(quick(load_layout, path))
    assert f"{path}:6:" in message and "merge key" in message


def test_yaml_node_count_is_capped(tmp_path):
    path = tmp_path / "many.yaml"
    path.write_text(GRID + "description: [" + ", ".join(["1"] * MAX_YAML_NODES) + "]\n")
    assert f"{MAX_YAML_NODES:,}" in str(quick(load_layout, path))


MAP = "type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n"


@pytest.mark.parametrize(
    ("text", "where", "problem"),
    [(MAP + "...\n", ":7:", "more rows than the header's height 2"),
     (MAP.replace("height 2", "height 3"), ":7:", "header says height 3"),
     (MAP.replace("height 2", "height 3") + "\n", ":7:", "header says height 3")],
)
def test_a_map_whose_header_disagrees_with_its_rows_names_the_line(tmp_path, text, where,
                                                                   problem):
    path = tmp_path / "m.map"
    path.write_text(text)
    message = str(quick(load_layout, path))
    assert f"{path}{where}" in message and problem in message


def test_trailing_blank_lines_after_a_map_are_fine(tmp_path):
    path = tmp_path / "m.map"
    path.write_text(MAP + "\n\n")
    assert load_layout(path).shape == (2, 3)


def test_over_cap_box_counts_are_refused_before_collision_work(tmp_path):
    side = 2 * MAX_BOXES // 1000 + 2  # alternate cells blocked: over MAX_BOXES runs
    rows = ["#." * (side // 2)] * 1000
    grid = tmp_path / "grid.yaml"
    grid.write_text("grid: |\n" + "".join(f"  {row}\n" for row in rows))
    assert f"{MAX_BOXES:,}" in str(quick(load_layout, grid, limit=3.0))
    mapped = tmp_path / "grid.map"
    mapped.write_text(f"type octile\nheight 1000\nwidth {side}\nmap\n"
                      + "".join(row.replace("#", "@") + "\n" for row in rows))
    assert f"{MAX_BOXES:,}" in str(quick(load_layout, mapped, limit=3.0))
    boxes = [{"center": [1, 1], "size": [1, 1]}] * (MAX_BOXES + 1)
    listed = tmp_path / "boxes.json"
    listed.write_text(json.dumps({"size": [10, 10], "obstacles": boxes, "start_zone": [[1, 1]]},
                                 separators=(",", ":")))
    message = str(quick(load_layout, listed, limit=3.0))
    assert "obstacles" in message and f"{MAX_BOXES:,}" in message
    built = Layout("b", (10.0, 10.0), obstacles=(Box((0.5, 0.5), (0.1, 0.1)),) * (MAX_BOXES + 1))
    assert f"{MAX_BOXES:,}" in str(quick(validate_world, built))


def test_over_cap_zone_items_are_refused(tmp_path):
    whole = {"from": [0, 0], "to": [999, 999]}
    path = tmp_path / "zones.json"
    items = [whole] * (MAX_ZONE_ITEMS + 1)
    path.write_text(json.dumps({"size": [1000, 1000], "start_zone": items}))
    message = str(quick(load_layout, path, limit=3.0))
    assert "start_zone" in message and f"{MAX_ZONE_ITEMS:,}" in message

"""``python -m planners solve`` on hostile ``--map`` and ``--scen`` paths: a FIFO, a device
and an over-cap file each end at once with exit status 2 and one line (issue 24, item 10)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from planners import ScenarioFileError
from planners.scen import load_scen
from warehouse.readers import MAX_FILE_BYTES

REPO = Path(__file__).resolve().parents[2]


def solve(map_path: Path, scen_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planners", "solve", "--map", str(map_path), "--scen",
         str(scen_path), "--agents", "1"],
        cwd=REPO, capture_output=True, text=True, timeout=30)


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


@pytest.fixture
def huge(tmp_path) -> Path:
    path = tmp_path / "huge.scen"
    with path.open("w") as handle:
        handle.write("version 1\n" + "x" * MAX_FILE_BYTES)
    return path


@pytest.mark.parametrize("flag", ["--map", "--scen"])
@pytest.mark.parametrize("kind", ["fifo", "device", "huge"])
def test_solve_refuses_a_hostile_input_at_once(mapf_data, fifo, huge, flag, kind):
    bad = {"fifo": fifo, "device": Path("/dev/zero"), "huge": huge}[kind]
    map_path, scen_path = mapf_data / "empty-8-8.map", mapf_data / "empty-8-8-random-1.scen"
    out = solve(bad, scen_path) if flag == "--map" else solve(map_path, bad)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0], out.stderr
    expected = "bytes" if kind == "huge" else "not a regular file"
    assert expected in lines[0]


def test_load_scen_names_the_cap(huge):
    with pytest.raises(ScenarioFileError, match=f"{MAX_FILE_BYTES:,} bytes"):
        load_scen(huge)

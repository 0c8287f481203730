"""MovingAI scenario parsing and the ``python -m planners`` CLI (run in subprocesses)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from planners import ScenarioFileError
from planners.scen import load_problem, load_scen

REPO = Path(__file__).resolve().parents[2]


def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "planners", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def test_load_scen_reads_all_fields(mapf_data):
    agents = load_scen(mapf_data / "empty-8-8-random-1.scen")
    assert len(agents) == 32
    first = agents[0]
    assert first.map_name == "empty-8-8.map" and (first.width, first.height) == (8, 8)
    assert first.start == (1, 4) and first.goal == (4, 7)
    assert first.optimal_length == pytest.approx(4.24264069)


@pytest.mark.parametrize(
    ("text", "match"),
    [("", "version"), ("version 1\n1\tm.map\t8\t8\t1\t4\t4\n", "9 tab-separated"),
     ("version 1\n1\tm.map\t8\t8\tone\t4\t4\t7\t4.2\n", "integers"), ("version 1\n", "no agents")],
)
def test_malformed_scen_names_the_line(tmp_path, text, match):
    path = tmp_path / "bad.scen"
    path.write_text(text)
    with pytest.raises(ScenarioFileError, match=match):
        load_scen(path)


def test_scen_cells_are_checked_against_the_map(tmp_path, mapf_data):
    path = tmp_path / "off.scen"
    path.write_text("version 1\n0\tempty-8-8.map\t8\t8\t9\t0\t1\t1\t2\n")
    with pytest.raises(ScenarioFileError, match="off the map"):
        load_problem(mapf_data / "empty-8-8.map", path, 1)
    with pytest.raises(ScenarioFileError, match="16 x 16"):
        load_problem(mapf_data / "empty-16-16.map", mapf_data / "empty-8-8-random-1.scen", 1)


def test_cli_cbs_json(mapf_data):
    out = _cli("solve", "--map", str(mapf_data / "random-32-32-10.map"), "--scen",
               str(mapf_data / "random-32-32-10-random-1.scen"), "--agents", "10", "--solver",
               "cbs", "--time-limit", "30", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in ("status", "sum_of_costs", "makespan", "lower_bound", "runtime_s",
                "nodes_expanded", "paths"):
        assert key in data
    assert data["status"] == "optimal"
    assert len(data["paths"]) == 10
    assert data["sum_of_costs"] == sum(len(p) - 1 for p in data["paths"])
    assert data["paths"][0][0] == list(load_scen(mapf_data / "random-32-32-10-random-1.scen")[0]
                                       .start)


def test_cli_single_agent_octile_length(mapf_data):
    scen = mapf_data / "maze-32-32-2-random-1.scen"
    out = _cli("solve", "--map", str(mapf_data / "maze-32-32-2.map"), "--scen", str(scen),
               "--agents", "1", "--connectivity", "8", "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["length"] == pytest.approx(load_scen(scen)[0].optimal_length)


def test_cli_large_fleet_solver(mapf_data):
    out = _cli("solve", "--map", str(mapf_data / "warehouse-10-20-10-2-1.map"), "--scen",
               str(mapf_data / "warehouse-10-20-10-2-1-random-1.scen"), "--agents", "50",
               "--solver", "pp", "--time-limit", "10", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["status"] in ("solved", "optimal")
    assert data["lower_bound"] <= data["sum_of_costs"]


@pytest.mark.parametrize(
    "args",
    [
        ["solve", "--map", "missing.map", "--scen", "missing.scen", "--agents", "2"],
        ["solve", "--map", "{map}", "--scen", "{scen}", "--agents", "0"],
        ["solve", "--map", "{map}", "--scen", "{scen}", "--agents", "999"],
        ["solve", "--map", "{map}", "--scen", "{scen}", "--agents", "3", "--connectivity", "8"],
        ["solve", "--map", "{map}", "--scen", "{scen}", "--agents", "2", "--solver", "magic"],
        ["solve", "--map", "{map}", "--scen", "{scen}", "--agents", "two"],
        ["solve", "--map", "{map}", "--scen", "{map}", "--agents", "2"],
        ["solve", "--map", "{scen}", "--scen", "{scen}", "--agents", "2"],
        ["solve", "--map", "{map}", "--scen", "{scen}", "--agents", "2", "--time-limit", "-1"],
        ["frobnicate"],
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(mapf_data, args):
    paths = {"map": str(mapf_data / "empty-8-8.map"),
             "scen": str(mapf_data / "empty-8-8-random-1.scen")}
    out = _cli(*(a.format(**paths) for a in args))
    assert out.returncode == 2
    assert out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "error" in out.stderr and "Traceback" not in out.stderr


def test_cli_timeout_exits_1(tmp_path):
    grid = tmp_path / "corridor.map"
    grid.write_text("type octile\nheight 1\nwidth 4\nmap\n....\n")
    scen = tmp_path / "corridor.scen"
    scen.write_text("version 1\n0\tcorridor.map\t4\t1\t0\t0\t3\t0\t3\n"
                    "0\tcorridor.map\t4\t1\t3\t0\t0\t0\t3\n")
    out = _cli("solve", "--map", str(grid), "--scen", str(scen), "--agents", "2",
               "--time-limit", "0.5", "--json")
    assert out.returncode == 1
    assert json.loads(out.stdout)["status"] == "timeout"

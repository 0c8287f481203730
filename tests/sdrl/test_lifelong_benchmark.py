"""``python -m sdrl.benchmark --task lifelong``: lifelong planners and a (tiny) checkpoint
under the shield on a small lifelong layout, the suite, the recordings and the bad flags."""

from __future__ import annotations

import contextlib
import io
import json
import os
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sdrl.benchmark.cli import main as benchmark_main
from sdrl.benchmark.lifelong import (
    LIFELONG_AGGREGATES,
    LifelongMethod,
    tasks_digest,
)
from sdrl.benchmark.lifelong_report import file_stem, plot_lifelong, several_fleets
from sdrl.benchmark.methods import Method, check_shielded
from sdrl.benchmark.suites import (
    LIFELONG_FLEETS,
    LIFELONG_HORIZON,
    generated_layout,
    lifelong_file_group,
    lifelong_groups,
    map_layout,
    with_lifelong_options,
)
from sdrl.errors import SdrlError
from sdrl.reporting import viz
from warehouse.geometry import FREE, occupancy_grid

os.environ.setdefault("RERUN_ANALYTICS", "0")

DEPOT = textwrap.dedent("""\
    name: depot
    grid: |
      @@@........$$
      @@@.##.##..$$
      @@@........$$
      @@@.##.##..$$
      @@@........$$
    drop_zone:
      - {from: [0, 0], to: [0, 4]}
    """)
"""Starts in the west, pickups in the east, deliveries on the west edge."""
HORIZON = 40
ROW_KEYS = {"group", "world", "seed", "layout", "vehicles", "tasks", "horizon", "tasks_digest",
            "deliveries", "throughput", "throughput_per_vehicle", "service_time",
            "collisions_per_vehicle", "idle_fraction", "time_per_step_ms", "shield"}
TOP_KEYS = {*LIFELONG_AGGREGATES, "method", "kind", "task", "suite", "horizon", "groups",
            "instances"}


@pytest.fixture(scope="module")
def depot(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("lifelong") / "depot.yaml"
    path.write_text(DEPOT)
    return path


def bench(capsys, *args: str) -> dict:
    """The --json object of a lifelong run (exit status 0)."""
    assert benchmark_main(["--task", "lifelong", *args, "--json"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == 1
    return json.loads(out)


def refused(capsys, *args: str) -> str:
    """The one-line error of a refused command line (exit status 2)."""
    assert benchmark_main(list(args)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("python -m sdrl.benchmark: error:")
    return err


def on_depot(depot: Path, *args: str) -> tuple[str, ...]:
    return ("--layout", str(depot), "--vehicles", "3", "--tasks", "4", "--horizon",
            str(HORIZON), "--episodes", "2", *args)


@pytest.fixture(scope="module")
def planner_runs(depot) -> dict[str, dict]:
    """rhcr and pibt on the depot, as --json objects."""
    runs = {}
    for args in (("--planner", "rhcr", "--window", "4", "--period", "2"), ("--planner", "pibt")):
        buffer = io.StringIO()  # a module fixture has no capsys
        with contextlib.redirect_stdout(buffer):
            assert benchmark_main(["--task", "lifelong", *args, *on_depot(depot), "--json"]) == 0
        result = json.loads(buffer.getvalue())
        runs[result["method"]] = result
    return runs


def test_planners_produce_rows_with_the_keys_and_no_collision(planner_runs):
    assert set(planner_runs) == {"rhcr(w4,h2)", "pibt"}
    for result in planner_runs.values():
        assert set(result) >= TOP_KEYS and result["task"] == "lifelong"
        assert result["kind"] == "planner" and result["suite"] == "lifelong-depot"
        assert result["horizon"] == HORIZON
        rows = result["instances"]
        assert len(rows) == 2 and all(set(r) >= ROW_KEYS for r in rows)
        assert [r["seed"] for r in rows] == result["groups"][0]["seeds"]
        assert all(r["steps"] == HORIZON and r["collisions_per_vehicle"] == 0 for r in rows)
        assert all(r["throughput"] == r["deliveries"] / HORIZON for r in rows)
        assert result["throughput"]["mean"] > 0  # a short trip: some deliveries in 40 steps
        assert result["groups"][0]["vehicles"] == 3 and result["groups"][0]["tasks"] == 4
    rhcr = planner_runs["rhcr(w4,h2)"]
    assert rhcr["options"]["window"] == 4 and rhcr["options"]["period"] == 2
    assert all(r["planner_replans"] == HORIZON / 2 for r in rhcr["instances"])


def test_a_shielded_checkpoint_runs_on_the_same_task_streams(planner_runs, depot,
                                                             trained_run, capsys):
    checkpoint = trained_run / "checkpoints" / "best.pt"
    result = bench(capsys, "--checkpoint", str(checkpoint), "--shield", "pibt",
                   *on_depot(depot))
    assert result["method"].endswith("+pibt") and result["kind"] == "policy"
    assert result["shield"] == "pibt" and result["checkpoint"] == str(checkpoint)
    rows = result["instances"]
    assert all(set(r) >= ROW_KEYS | {"handovers", "planner_share"} for r in rows)
    assert all(r["collisions_per_vehicle"] == 0 for r in rows)  # the shield's guarantee
    # every method met the same starts and task streams, seed by seed, and seeds differ
    digests = [r["tasks_digest"] for r in rows]
    for other in planner_runs.values():
        assert [r["tasks_digest"] for r in other["instances"]] == digests
    assert len(set(digests)) == len(digests)


def test_the_first_tasks_of_a_seed_do_not_depend_on_the_observation_options(depot):
    group = lifelong_file_group(depot, False, 3, 4, HORIZON, 1, 7)
    seen = []
    for options in ({}, {"obs_radius": 2, "guidance": False, "nearest_cargo": 1}):
        envs = with_lifelong_options(group, options).make(group.layout_for(7))
        envs.reset(seed=7)
        core = envs.core
        seen.append((tasks_digest(core), core.to_cells(core.cargo_cell[0]).tolist(),
                     core.to_cells(core.drop_cell[0]).tolist()))
        envs.close()
    assert seen[0] == seen[1]


def test_a_collision_in_a_shielded_run_is_reported_as_a_bug(depot):
    group = lifelong_file_group(depot, False, 3, 4, HORIZON, 1, 7)
    rows = [{"seed": 7, "collisions_per_vehicle": 0.5}]
    method = LifelongMethod("x+pibt", policy=Method("x+pibt", shield="pibt"))
    with pytest.raises(SdrlError, match=f"bug: the pibt shield .*{group.name}.* seed 7"):
        check_shielded(method.shield, f"lifelong group {group.name}", rows)
    check_shielded("none", group.name, rows)  # the policy's own


def test_the_suite_lists_its_fleets_on_the_map_and_generated_racks(mapf_data):
    groups = lifelong_groups("lifelong", episodes=1, data_dir=mapf_data)
    worlds: dict[str, list[int]] = {}
    for group in groups:
        worlds.setdefault(group.world, []).append(group.vehicles)
        assert group.tasks == group.vehicles and group.horizon == LIFELONG_HORIZON
    assert worlds == {"warehouse-10-20-10-2-1": list(LIFELONG_FLEETS),
                      "racks-64x64": list(LIFELONG_FLEETS)}
    assert list(LIFELONG_FLEETS) == [32, 64, 128, 256]


def test_lifelong_zones_of_a_map_and_of_generated_racks(mapf_data):
    layout = map_layout(mapf_data / "warehouse-10-20-10-2-1.map")
    free = occupancy_grid(layout) == FREE
    pickups, drops = np.array(layout.cargo_zone), np.array(layout.drop_zone)
    assert layout.start_zone is None and free[pickups[:, 1], pickups[:, 0]].all()
    assert set(np.unique(drops[:, 0])) == {1, 2, 158, 159}  # the side columns
    beside = np.zeros_like(free)
    beside[1:-1, 1:-1] = ~free[:-2, 1:-1] | ~free[2:, 1:-1] | ~free[1:-1, :-2] | ~free[1:-1, 2:]
    assert beside[pickups[:, 1], pickups[:, 0]].all()
    pickup_cells = set(layout.cargo_zone)
    assert (1, 30) not in pickup_cells and (159, 30) not in pickup_cells  # beside the border
    small, large = generated_layout(64, 32, 5), generated_layout(64, 256, 5)
    assert small.start_zone == small.drop_zone == large.drop_zone  # the loading area
    assert large.start_zone is None  # 256 do not fit there: every free cell
    assert small.cargo_zone == large.cargo_zone and small.name == large.name


def test_the_recording_holds_the_throughput_curve_and_the_heat_maps(depot, tmp_path, capsys):
    out = tmp_path / "out"
    assert benchmark_main(["--task", "lifelong", "--planner", "rhcr", *on_depot(depot),
                           "--out", str(out), "--record", "1"]) == 0
    printed = capsys.readouterr().out
    assert "| rhcr(w10,h5) |" in printed and "throughput" in printed
    assert (out / "results" / f"{file_stem('rhcr(w10,h5)')}.json").is_file()
    for name in ("table.md", "table.csv", "instances.csv"):
        assert (out / name).stat().st_size > 0
    recordings = sorted((out / "rrd").iterdir())
    assert [p.name for p in recordings] == ["rhcr-w10-h5-depot-k3-c4-100000.rrd"]
    contents = viz.rrd_contents(recordings[0])
    assert contents["/stats/throughput"]["Scalars"] == HORIZON + 1
    assert contents["/stats/deliveries"]["Scalars"] == HORIZON + 1
    assert contents["/world/vehicles"]["Points2D"] == HORIZON + 1
    assert contents["/congestion/waits"]["Tensor"] == 1
    assert contents["/congestion/visits"]["Tensor"] == 1


def _result(method: str, world: str, means: dict[int, float]) -> dict:
    groups = [{"world": world, "vehicles": k, "throughput": {"mean": m, "ci95": [m, m]}}
              for k, m in means.items()]
    return {"method": method, "suite": "lifelong", "groups": groups}


def test_fleet_plots_are_drawn_with_several_fleet_sizes(tmp_path):
    one = [_result("pibt", "a", {32: 0.5})]
    assert not several_fleets(one)
    results = [_result("pibt", "a", {32: 0.5, 64: 0.9}), _result("rhcr(w10,h5)", "b",
                                                                  {32: 0.4, 64: 1.0})]
    assert several_fleets(results)
    plot_lifelong(results, "throughput", tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 0


def test_bad_flags_are_one_line_errors(depot, capsys):
    assert "lifelong planner" in refused(capsys, "--planner", "rhcr", "--suite", "small")
    assert "--horizon must be >= 1" in refused(capsys, "--task", "lifelong", "--planner",
                                               "pibt", "--horizon", "0")
    assert "go with --task lifelong" in refused(capsys, "--planner", "pp", "--horizon", "10")
    assert "--task lifelong" in refused(capsys, "--planner", "pp", "--suite", "lifelong")
    assert "not a lifelong planner" in refused(capsys, "--task", "lifelong", "--planner", "pp")
    assert "not an option of lifelong planner pibt" in refused(
        capsys, "--task", "lifelong", "--planner", "pibt", "--window", "3")
    assert "window >= period" in refused(capsys, "--task", "lifelong", "--planner", "rhcr",
                                         "--window", "2", "--period", "5")
    assert "go with --planner" in refused(capsys, "--task", "lifelong", "--policy", "random",
                                          "--period", "2")
    assert "collect suite" in refused(capsys, "--task", "lifelong", "--planner", "pibt",
                                      "--suite", "small")
    assert "needs --vehicles" in refused(capsys, "--task", "lifelong", "--planner", "pibt",
                                         "--layout", str(depot))
    assert "go with --task collect" in refused(capsys, "--task", "lifelong", "--planner",
                                               "pibt", "--layout", str(depot), "--vehicles",
                                               "3", "--cargo", "3")
    assert "n_cargo = 80" in refused(capsys, "--task", "lifelong", "--planner", "pibt",
                                     "--layout", str(depot), "--vehicles", "40")  # C = K


def test_a_task_rate_names_its_suite_and_reaches_the_env(depot, capsys):
    result = bench(capsys, "--planner", "pibt", *on_depot(depot), "--task-rate", "0.05")
    unlimited = bench(capsys, "--planner", "pibt", *on_depot(depot))
    assert result["suite"].endswith("-rate0.05") and not unlimited["suite"].endswith("0.05")
    # 4 open tasks and about 2 arrivals in 40 steps bound what the fleet can deliver
    assert result["throughput"]["mean"] < unlimited["throughput"]["mean"]
    assert "--task-rate" in refused(capsys, "--planner", "pp", "--task-rate", "0.5")

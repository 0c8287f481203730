"""Hostile inputs (issue 16): every one is a clean one-line error of the package's own type,
naming what is wrong, or the right behaviour, and nothing hangs or eats memory.

Layout and map files (aliases, huge and non-finite numbers, worlds too large, binary text,
deep nesting, duplicate keys), the env's options and actions, the planners' time limits,
weights and seeds (API and CLI), and the solvers' time limit with hundreds of agents.
"""

from __future__ import annotations

import gc
import math
import time
from pathlib import Path

import numpy as np
import pytest

from planners.__main__ import main as planners_main
from planners.errors import InstanceError
from planners.grid.cbs import solve_cbs
from planners.grid.ecbs import solve_ecbs
from planners.grid.fleet import solve_lacam, solve_pibt
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.grid.prioritized import solve_prioritized
from planners.sampling import plan_path
from planners.scen import load_problem
from planners.solvers import solve
from warehouse import ActionError, ConfigError, LayoutError, load_layout
from warehouse.env import WarehouseEnv
from warehouse.geometry import CollisionWorld, occupancy_grid
from warehouse.layout import Box, Layout
from warehouse.readers import MAX_DEPTH
from warehouse.rewards import MAX_REWARD, RewardConfig
from warehouse.scenarios import MAX_OBS_RADIUS, MAX_STEPS, EnvConfig, builtin_layout
from warehouse.textgrid import parse_grid
from warehouse.validate import validate_layout

NAN, INF = math.nan, math.inf

TINY = """\
name: tiny
size: [6, 4]
cell_size: 1.0
vehicle_radius: 0.3
wall_thickness: 0.5
obstacles:
  - {center: [3.5, 1.5], size: [1, 1], yaw: 0}
cargo: [[4.5, 1.5], [1.5, 2.5]]
vehicles: [[0.5, 0.5]]
"""


def write(tmp_path: Path, content: str | bytes, name: str = "layout.yaml") -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def layout_error(path: Path) -> str:
    """The message of the ``LayoutError`` loading ``path`` raises; it is one line."""
    with pytest.raises(LayoutError) as error:
        load_layout(path)
    message = str(error.value)
    assert "\n" not in message and message.startswith(str(path)), message
    return message


def billion_laughs() -> str:
    lines = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def test_billion_laughs_is_refused_at_the_first_alias(tmp_path):
    text = billion_laughs()
    assert len(text) < 400
    message = layout_error(write(tmp_path, text))
    assert ":2:" in message and "alias '*a'" in message


@pytest.mark.parametrize("thickness", ["1.0e+300", "1.0e+20", "1.0e+100", "1.0e-300"])
def test_wall_thickness_is_bounded_before_fcl(tmp_path, thickness):
    text = TINY.replace("wall_thickness: 0.5", f"wall_thickness: {thickness}")
    message = layout_error(write(tmp_path, text))
    assert ":5:" in message and "'wall_thickness'" in message and "10000" in message


@pytest.mark.parametrize(
    ("old", "new", "line", "field"),
    [
        ("size: [6, 4]", "size: [1.0e+300, 4]", ":2:", "'size[0]'"),
        ("cell_size: 1.0", "cell_size: 1.0e-300", ":3:", "'cell_size'"),
        ("cell_size: 1.0", "cell_size: 1.0e+300", ":3:", "'cell_size'"),
        ("vehicle_radius: 0.3", "vehicle_radius: 1.0e-12", ":4:", "'vehicle_radius'"),
        ("size: [1, 1], yaw: 0", "size: [1.0e+300, 1], yaw: 0", ":7:", "'obstacles[0].size[0]'"),
        ("size: [1, 1], yaw: 0", "size: [1, 1], yaw: 1.0e+300", ":7:", "'obstacles[0].yaw'"),
        ("center: [3.5, 1.5]", "center: [.nan, 1.5]", ":7:", "'obstacles[0].center[0]'"),
        ("size: [6, 4]", "size: [" + "1" * 400 + ", 4]", ":2:", "too large"),
        ("size: [6, 4]", "size: [100000, 100000]", ":2:", "'size[0]'"),
        ("size: [6, 4]", "size: [3000, 3000]", ":2:", "1,000,000"),
    ],
)
def test_geometric_numbers_are_bounded(tmp_path, old, new, line, field):
    began = time.perf_counter()
    message = layout_error(write(tmp_path, TINY.replace(old, new)))
    assert line in message and field in message, message
    assert time.perf_counter() - began < 1.0


def test_the_largest_wall_still_leaves_every_cell_free(tmp_path):
    layout = load_layout(write(tmp_path, TINY.replace("wall_thickness: 0.5",
                                                      "wall_thickness: 10000")))
    assert (occupancy_grid(layout) != 0).sum() == 1  # the one box, as with a 0.5 m wall


@pytest.mark.parametrize(
    "changes",
    [
        {"wall_thickness": 1e300},
        {"cell_size": NAN},
        {"size": (3000.0, 3000.0)},
        {"obstacles": (Box((2.0, 2.0), (1.0, 1.0), yaw_deg=INF),)},
    ],
)
def test_layout_objects_are_bounded_before_fcl(changes):
    layout = Layout(name="api", size=(4.0, 4.0), cargo=((2.5, 2.5),), vehicles=((0.5, 0.5),))
    bad = Layout(**{**layout.__dict__, **changes})
    for check in (validate_layout, CollisionWorld, occupancy_grid):
        with pytest.raises(LayoutError, match=r"must be a number in|cells"):
            check(bad)


def test_grid_blocks_and_maps_are_capped_in_cells(tmp_path):
    def fail(line: int, col: int, problem: str) -> LayoutError:
        return LayoutError(f"grid:{line}:{col}: {problem}")

    with pytest.raises(LayoutError, match="1,001,000 cells"):
        parse_grid("\n".join(["." * 1001] * 1000), fail)
    path = write(tmp_path, "type octile\nheight 100000\nwidth 100000\nmap\n", "huge.map")
    assert ":2:" in layout_error(path) and "10,000,000,000 cells" in layout_error(path)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("binary.yaml", bytes(range(256))),
        ("utf16.yaml", TINY.encode("utf-16")),
        ("utf16.json", '{"name": "x"}'.encode("utf-16")),
        ("binary.map", b"type octile\nheight 1\nwidth 2\nmap\n\xff\xfe\n"),
        ("utf16.map", "type octile\nheight 1\nwidth 2\nmap\n..\n".encode("utf-16")),
    ],
)
def test_files_that_are_not_utf8_text(tmp_path, name, content):
    assert "not UTF-8 text" in layout_error(write(tmp_path, content, name))


def test_control_characters_and_odd_keys(tmp_path):
    assert "unacceptable character" in layout_error(write(tmp_path, TINY + "x: \x01\n"))
    message = layout_error(write(tmp_path, TINY + "1: a\nnull: b\n"))
    assert ":10:" in message and "unknown key '1'" in message


def test_deep_nesting(tmp_path):
    deep = "[" * 5000 + "]" * 5000
    message = layout_error(write(tmp_path, "name: " + deep + "\n"))
    assert ":1:" in message and f"deeper than {MAX_DEPTH}" in message
    assert "nested too deeply" in layout_error(write(tmp_path, deep, "deep.json"))


def test_duplicate_keys_name_both_lines(tmp_path):
    text = TINY.replace("cell_size: 1.0\n", "cell_size: 1.0\nsize: [2, 2]\n")
    message = layout_error(write(tmp_path, text))
    assert ":4:" in message and "duplicate key 'size' on lines 2 and 4" in message
    json_text = '{"name": "w", "size": [4, 4],\n "cargo": [[2.5, 2.5]],\n "size": [2, 2]}\n'
    message = layout_error(write(tmp_path, json_text, "dup.json"))
    assert "duplicate key 'size'" in message and "2 x 2" not in message


def test_valid_json_numbers_read_as_json(tmp_path):
    text = '{"name": "w", "size": [6e0, 4],\n "cargo": [[2.5, 2.5]], "vehicles": [[0.5, 0.5]]}'
    assert load_layout(write(tmp_path, text, "ok.json")).size == (6.0, 4.0)


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"max_steps": NAN}, "max_steps"),
        ({"max_steps": 2**70}, "max_steps"),
        ({"obs_radius": 10000}, "obs_radius"),
        ({"nearest_cargo": 10**9}, "nearest_cargo"),
        ({"n_cargo": -1}, "n_cargo"),
        ({"linear_step": NAN}, "linear_step"),
        ({"pick_radius": INF}, "pick_radius"),
        ({"angular_step_deg": NAN}, "angular_step_deg"),
        ({"rewards": {"step": NAN}}, "RewardConfig.step"),
        ({"rewards": {"pick": INF}}, "RewardConfig.pick"),
        ({"rewards": {"gamma": NAN}}, "RewardConfig.gamma"),
        ({"rewards": {"agent": "a lot"}}, "RewardConfig.agent"),
    ],
)
def test_env_options_must_be_finite_and_in_range(options, field):
    with pytest.raises(ConfigError, match=rf"^{field} must be") as error:
        WarehouseEnv("simple-fixed", **options)
    assert "\n" not in str(error.value)


def test_options_at_their_limits_still_pass():
    config = EnvConfig(max_steps=MAX_STEPS, obs_radius=MAX_OBS_RADIUS, linear_step=0.1)
    assert config.obs_radius == MAX_OBS_RADIUS
    with pytest.raises(ConfigError, match="obs_radius must be >= 1 and <= 32"):
        EnvConfig(obs_radius=MAX_OBS_RADIUS + 1)
    assert RewardConfig(step=-MAX_REWARD, gamma=1.0).step == -MAX_REWARD


def test_layout_must_be_a_layout_or_a_path():
    with pytest.raises(ConfigError, match="layout must be a Layout or the path .* got int 123"):
        WarehouseEnv(None, layout=123)


@pytest.mark.parametrize(
    ("action", "shown"),
    [("north", "str 'north'"), (None, "NoneType None"), ({0: 1}, "dict {0: 1}"),
     ([1, [2]], "list [1, [2]]"), ([b"1"] * 5, "list [b'1'")],
)
def test_actions_of_the_wrong_type(action, shown):
    env = WarehouseEnv("complex-fixed")
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"actions must be integers") as error:
        env.step(action)
    assert shown in str(error.value)


@pytest.mark.parametrize("value", [NAN, INF, 1e300, 2.5, -1])
def test_actions_out_of_range_are_not_wrapped(value):
    env = WarehouseEnv("simple-fixed")
    env.reset(seed=0)
    with pytest.raises(ActionError, match="vehicle 0 in env 0 is not one of the integers 0..4"):
        env.step(np.array([value]))


CORRIDOR = GridMap(np.ones((1, 4), dtype=bool))
"""A 4-cell corridor where two agents must swap: CBS alone never proves it impossible."""


@pytest.mark.parametrize("limit", [NAN, INF, -1.0, 0.0, 1e300, "1"])
def test_time_limits_must_be_finite_and_positive(limit):
    with pytest.raises(InstanceError, match="time_limit must be"):
        solve(CORRIDOR, [(0, 0), (3, 0)], [(3, 0), (0, 0)], solver="cbs", time_limit=limit)
    instance = Instance(CORRIDOR, [(0, 0), (3, 0)], [[(3, 0)], [(0, 0)]])
    for solver in (solve_cbs, solve_ecbs):
        if limit == 0.0:  # a spent budget (the tour planner's last stages): a timeout at once
            assert solver(instance, time_limit=limit).status.value == "timeout"
            continue
        with pytest.raises(InstanceError, match="time_limit must be"):
            solver(instance, time_limit=limit)


@pytest.mark.parametrize("weight", [NAN, INF, 0.5, 1e300])
def test_ecbs_weight_must_be_finite_and_at_least_one(weight):
    instance = Instance(CORRIDOR, [(0, 0)], [[(3, 0)]])
    with pytest.raises(InstanceError, match="weight must be a number in"):
        solve_ecbs(instance, time_limit=1.0, weight=weight)


@pytest.mark.parametrize(
    ("options", "match"),
    [({"time_limit": NAN}, "time_limit"), ({"seed": -1}, "seed"), ({"seed": 2**70}, "seed"),
     ({"turning_radius": INF, "motion": "dubins"}, "turning_radius")],
)
def test_sampling_arguments_are_checked(options, match):
    layout = builtin_layout("simple-fixed")
    with pytest.raises(InstanceError, match=rf"^{match} must be"):
        plan_path(layout, layout.vehicles[0], layout.cargo[0], planner="rrtconnect", **options)


def cli_error(capsys, *args: str) -> str:
    """The one-line stderr of ``python -m planners ARGS``, which must exit with status 2."""
    with pytest.raises(SystemExit) as stop:
        planners_main(list(args))
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    ("flags", "match"),
    [(["--time-limit", "nan"], "--time-limit"), (["--time-limit", "inf"], "--time-limit"),
     (["--solver", "ecbs", "--weight", "nan"], "--weight"),
     (["--solver", "ecbs", "--weight", "inf"], "--weight"),
     (["--seed", "-1"], "--seed"), (["--seed", str(2**70)], "--seed")],
)
def test_solve_cli_refuses_bad_numbers(capsys, mapf_data, flags, match):
    args = ["solve", "--map", str(mapf_data / "empty-8-8.map"), "--scen",
            str(mapf_data / "empty-8-8-random-1.scen"), "--agents", "2", *flags]
    assert f"error: {match} must be" in cli_error(capsys, *args)


@pytest.mark.parametrize("flags", [["--seed", "-1"], ["--seed", str(2**70)],
                                   ["--time-limit", "nan"]])
def test_sample_cli_refuses_bad_numbers(capsys, flags):
    assert " must be " in cli_error(capsys, "sample", "--scenario", "simple-fixed", *flags)


def test_solve_cli_refuses_a_binary_map(capsys, tmp_path, mapf_data):
    grid = write(tmp_path, b"type octile\nheight 8\nwidth 8\nmap\n\xff" * 2, "bin.map")
    message = cli_error(capsys, "solve", "--map", str(grid), "--scen",
                        str(mapf_data / "empty-8-8-random-1.scen"), "--agents", "1")
    assert "not UTF-8 text" in message


LIMIT = 0.2


def crowded_warehouse(mapf_data: Path) -> Instance:
    """1,000 agents of a MovingAI warehouse scenario, too many to plan within ``LIMIT`` (LaCAM
    solves 400 in about 0.2 s since issue 23, 1,000 in seconds)."""
    name = "warehouse-10-20-10-2-1"
    problem = load_problem(mapf_data / f"{name}.map", mapf_data / f"{name}-random-1.scen", 1000)
    return Instance(problem.grid, problem.starts, [g[None] for g in problem.goals])


def test_every_solver_honours_a_short_limit_with_hundreds_of_agents(mapf_data):
    instance = crowded_warehouse(mapf_data)
    for solver in (solve_cbs, solve_ecbs, solve_prioritized, solve_lacam, solve_pibt):
        began = time.perf_counter()
        result = solver(instance, time_limit=LIMIT)
        assert result.status.value == "timeout", (solver.__name__, result.status)
        # Before issue 16 CBS took 2.3 s here and ECBS 0.54 s.
        assert result.runtime_s < LIMIT + 0.3, (solver.__name__, result.runtime_s)
        assert time.perf_counter() - began < LIMIT + 0.3


def test_searches_run_without_collector_pauses_and_restore_it(mapf_data):
    """A full collection in a large process once overran a 0.2 s limit by 0.32 s."""
    instance = crowded_warehouse(mapf_data)
    collections: list[int] = []

    def count(phase: str, info: dict) -> None:
        if phase == "start":
            collections.append(info["generation"])

    gc.callbacks.append(count)
    try:
        for solver in (solve_cbs, solve_prioritized, solve_lacam):
            collections.clear()
            solver(instance, time_limit=LIMIT)
            assert collections == [], solver.__name__
            assert gc.isenabled()
        gc.disable()
        solve_prioritized(instance, time_limit=0.05)
        assert not gc.isenabled()  # a caller's paused collector stays paused
    finally:
        gc.enable()
        gc.callbacks.remove(count)

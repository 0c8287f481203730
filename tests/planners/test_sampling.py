"""OMPL sampling planners: validity against brute force, collision-free paths of every planner,
infeasible queries, unicycle poses, bad input, and the ``python -m planners sample`` CLI.

Paths are re-checked here independently of the planner: the footprint is tested by FCL at
0.01 m steps along every segment, and brute-force validity is exact geometry (point to
rotated box distance), not FCL.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.errors import PlannerError
from planners.result import PlanStatus
from planners.sampling import (
    SAMPLING_PLANNERS,
    path_length,
    plan_path,
    visibility_shortest_path,
)
from planners.sampling.validity import FootprintChecker, provably_disconnected
from warehouse.geometry import FREE, CollisionWorld
from warehouse.layout import Box, Layout
from warehouse.scenarios import builtin_layout

REPO = Path(__file__).resolve().parents[2]
SLACK = 0.15
"""Seconds a call may take beyond its time limit (setup, re-check, a simplifier stage)."""

CLUTTER = Layout(
    name="clutter", size=(10.0, 8.0),
    obstacles=(Box((3.0, 3.0), (1.0, 4.0)), Box((6.5, 5.0), (3.0, 0.8), 30.0),
               Box((7.0, 1.5), (1.0, 1.0), 45.0)),
    vehicles=((1.0, 1.0),), cargo=((9.0, 7.0),),
)
DISCS = np.array([[5.0, 2.0, 0.4], [8.5, 3.5, 0.3]])


def _brute_valid(layout: Layout, discs: np.ndarray, x: float, y: float) -> float:
    """Signed clearance of the footprint at (x, y): > 0 valid, < 0 invalid (exact geometry)."""
    r = layout.vehicle_radius
    w, h = layout.size
    gaps = [x - r, w - r - x, y - r, h - r - y]
    for box in layout.obstacles:
        yaw = math.radians(box.yaw_deg)
        dx, dy = x - box.center[0], y - box.center[1]
        lx, ly = math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy
        qx, qy = abs(lx) - box.size[0] / 2, abs(ly) - box.size[1] / 2
        outside = math.hypot(max(qx, 0.0), max(qy, 0.0))
        gaps.append((outside if outside > 0 else max(qx, qy)) - r)
    gaps.extend(math.hypot(x - cx, y - cy) - cr - r for cx, cy, cr in discs)
    return min(gaps)


def _dense_clear(layout: Layout, points: np.ndarray, discs: np.ndarray = DISCS[:0]) -> bool:
    """FCL footprint FREE (and clear of discs) every 0.01 m along the polyline."""
    world = CollisionWorld(layout)
    xy = np.asarray(points)[:, :2]
    for a, b in zip(xy, xy[1:], strict=False):
        count = max(2, math.ceil(np.hypot(*(b - a)) / 0.01) + 1)
        for t in np.linspace(0.0, 1.0, count):
            x, y = a + t * (b - a)
            if world.footprint(x, y) != FREE:
                return False
            if any(math.hypot(x - cx, y - cy) <= cr + layout.vehicle_radius
                   for cx, cy, cr in discs):
                return False
    return True


@settings(max_examples=400, deadline=None)
@given(st.floats(-0.5, 10.5), st.floats(-0.5, 8.5))
def test_validity_agrees_with_exact_geometry(x, y):
    checker = FootprintChecker(CLUTTER, DISCS)
    clearance = _brute_valid(CLUTTER, DISCS, x, y)
    if abs(clearance) > 1e-6:
        assert checker.free(x, y) == (clearance > 0), (x, y, clearance)
        assert (checker.problem(x, y) is None) == (clearance > 0)


def test_segment_check_agrees_with_dense_exact_geometry():
    rng = np.random.default_rng(0)
    checker = FootprintChecker(CLUTTER, DISCS)
    agree = 0
    for _ in range(300):
        a, b = rng.uniform([0, 0], [10, 8]), rng.uniform([0, 0], [10, 8])
        ts = np.linspace(0, 1, 2000)
        clear = min(_brute_valid(CLUTTER, DISCS, *(a + t * (b - a))) for t in ts)
        if abs(clear) > 0.01:  # far from tangency, where 2000 samples may miss the worst point
            assert checker.segment_free(tuple(a), tuple(b)) == (clear > 0), (a, b, clear)
            agree += 1
    assert agree > 200


@pytest.mark.parametrize("planner", SAMPLING_PLANNERS)
def test_every_planner_returns_a_clear_path(planner):
    start, goal = (1.0, 1.0), (9.0, 7.0)
    result = plan_path(CLUTTER, start, goal, planner=planner, time_limit=0.3, seed=1,
                       static_discs=DISCS)
    assert result.status is PlanStatus.SOLVED, result.message
    assert result.runtime_s <= 0.3 + SLACK
    assert result.points.shape[1] == 2 and not result.points.flags.writeable
    np.testing.assert_allclose(result.points[0], start, atol=1e-9)
    np.testing.assert_allclose(result.points[-1], goal, atol=1e-9)
    assert _dense_clear(CLUTTER, result.points, DISCS)
    assert result.length == pytest.approx(path_length(result.points))
    shortest = visibility_shortest_path(CLUTTER, start, goal)
    assert shortest is not None and result.length >= shortest[0] - 1e-6
    assert result.stats["fcl_queries"] > 0 and result.stats["motion_checks"] > 0
    json.dumps(result.to_dict())


def test_static_disc_blocks_the_direct_route():
    layout = Layout(name="open", size=(6.0, 4.0), vehicles=((1.0, 2.0),), cargo=((5.0, 2.0),))
    free = plan_path(layout, (1.0, 2.0), (5.0, 2.0), planner="rrtconnect", time_limit=0.2)
    assert free.length == pytest.approx(4.0)
    disc = [(3.0, 2.0, 0.5)]
    around = plan_path(layout, (1.0, 2.0), (5.0, 2.0), planner="rrtconnect", time_limit=0.2,
                       seed=0, static_discs=disc)
    assert around.status is PlanStatus.SOLVED and around.length > 4.1
    assert _dense_clear(layout, around.points, np.array(disc))


def test_goal_inside_an_obstacle_is_infeasible():
    result = plan_path(CLUTTER, (1.0, 1.0), (3.0, 3.0), time_limit=0.2)
    assert result.status is PlanStatus.INFEASIBLE
    assert "goal" in result.message and "obstacle" in result.message
    assert result.runtime_s < 0.2 and len(result.points) == 0 and result.length is None
    on_disc = plan_path(CLUTTER, (5.0, 2.0), (9.0, 7.0), time_limit=0.2, static_discs=DISCS)
    assert on_disc.status is PlanStatus.INFEASIBLE and "static disc 0" in on_disc.message


def _room(door: float) -> Layout:
    """A 1 m thick wall across x in [4, 5] with a door of ``door`` metres in its middle."""
    h = 8.0
    side = (h - door) / 2
    wall = (Box((4.5, side / 2), (1.0, side)), Box((4.5, h - side / 2), (1.0, side)))
    return Layout(name="room", size=(10.0, h), obstacles=wall, vehicles=((1.0, 1.0),),
                  cargo=((9.0, 7.0),))


def test_walled_off_start_is_infeasible_at_once():
    result = plan_path(_room(0.0), (2.0, 4.0), (8.0, 4.0), planner="rrtstar", time_limit=0.3)
    assert result.status is PlanStatus.INFEASIBLE
    assert "free-space component" in result.message and result.runtime_s < 0.3


@pytest.mark.parametrize("planner", ["rrtstar", "rrtconnect", "bitstar"])
def test_too_narrow_door_times_out_within_the_limit(planner):
    layout = _room(0.55)  # narrower than the 0.6 m footprint, too wide for the grid proof
    assert not provably_disconnected(layout, np.zeros((0, 3)), (2.0, 4.0), (8.0, 4.0))
    result = plan_path(layout, (2.0, 4.0), (8.0, 4.0), planner=planner, time_limit=0.1)
    assert result.status is PlanStatus.TIMEOUT and len(result.points) == 0
    assert result.runtime_s <= 0.1 + SLACK


def test_disconnection_proof_is_conservative():
    layout = builtin_layout("complex-fixed")
    rng = np.random.default_rng(3)
    world = CollisionWorld(layout)
    tried = 0
    while tried < 40:
        a, b = rng.uniform(0.3, [19.7, 13.7], size=(2, 2))
        if world.footprint(*a) != FREE or world.footprint(*b) != FREE:
            continue
        tried += 1
        assert not provably_disconnected(layout, np.zeros((0, 3)), tuple(a), tuple(b))
    assert provably_disconnected(_room(0.0), np.zeros((0, 3)), (2.0, 4.0), (8.0, 4.0))
    wide = _room(1.0)
    assert not provably_disconnected(wide, np.zeros((0, 3)), (2.0, 4.0), (8.0, 4.0))
    assert provably_disconnected(wide, np.array([[4.5, 4.0, 0.6]]), (2.0, 4.0), (8.0, 4.0))


@pytest.mark.parametrize(("motion", "planner"), [("reeds_shepp", "rrtconnect"),
                                                 ("reeds_shepp", "bitstar"),
                                                 ("dubins", "rrtconnect"),
                                                 ("dubins", "rrtstar")])
def test_unicycle_poses_are_dense_and_clear(motion, planner):
    layout = builtin_layout("dynamic")
    start, goal = (1.5, 1.5, 0.0), (6.5, 2.5, math.pi / 2)
    result = plan_path(layout, start, goal, planner=planner, motion=motion, time_limit=0.3,
                       seed=2)
    assert result.status is PlanStatus.SOLVED, result.message
    poses = result.points
    assert poses.ndim == 2 and poses.shape[1] == 3 and len(poses) > 10
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert steps.max() <= 0.1 * layout.cell_size + 1e-9
    np.testing.assert_allclose(poses[0, :2], start[:2], atol=1e-9)
    np.testing.assert_allclose(poses[-1, :2], goal[:2], atol=1e-6)
    for pose, want in ((poses[0], start), (poses[-1], goal)):
        assert math.remainder(pose[2] - want[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    assert _dense_clear(layout, poses)
    assert path_length(poses) - 1e-9 <= result.length
    assert result.length >= math.dist(start[:2], goal[:2])
    assert len(result.to_dict()["path"][0]) == 3


def test_unicycle_accepts_xy_with_heading_zero():
    layout = builtin_layout("dynamic")
    result = plan_path(layout, (1.5, 1.5), (4.5, 1.5), motion="reeds_shepp",
                       planner="rrtconnect", time_limit=0.2)
    assert result.status is PlanStatus.SOLVED
    assert result.length == pytest.approx(3.0) and abs(result.points[-1, 2]) < 1e-9


def test_seeded_rrtconnect_repeats():
    layout = builtin_layout("simple-fixed")
    runs = [plan_path(layout, (0.5, 9.5), (8.5, 1.5), planner="rrtconnect", time_limit=0.3,
                      seed=7) for _ in range(2)]
    assert runs[0].status is PlanStatus.SOLVED
    np.testing.assert_array_equal(runs[0].points, runs[1].points)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"planner": "rrt"}, "planner"), ({"motion": "car"}, "motion"),
    ({"time_limit": 0}, "time_limit"), ({"time_limit": float("nan")}, "time_limit"),
    ({"seed": -1}, "seed"), ({"turning_radius": 0.0, "motion": "dubins"}, "turning_radius"),
    ({"start": (1.0,)}, "start"), ({"start": (1.0, 1.0, 0.0)}, "start"),
    ({"goal": "here"}, "goal"), ({"static_discs": [(1.0, 2.0)]}, "static_discs"),
    ({"static_discs": [(1.0, 2.0, -1.0)]}, "static_discs"),
    ({"planner": "prmstar", "motion": "dubins"}, "dubins"),
    ({"planner": "informed_rrtstar", "motion": "dubins"}, "dubins"),
])
def test_bad_input_names_the_parameter(kwargs, match):
    args = {"start": (1.0, 1.0), "goal": (9.0, 7.0), **kwargs}
    with pytest.raises(PlannerError, match=match):
        plan_path(CLUTTER, args.pop("start"), args.pop("goal"), **args)


def _cli(*args: str) -> subprocess.CompletedProcess:
    out = subprocess.run([sys.executable, "-m", "planners", "sample", *args], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert "leaked" not in out.stderr and "leaked" not in out.stdout
    return out


def test_cli_scenario_json():
    # a time limit a loaded machine still plans in (0.2 s found nothing under 3 busy jobs)
    out = _cli("--scenario", "complex-fixed", "--planner", "rrtstar", "--time-limit", "1.0",
               "--seed", "1", "--json")
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
    data = json.loads(out.stdout)
    layout = builtin_layout("complex-fixed")
    assert data["status"] == "solved" and data["planner"] == "rrtstar"
    assert data["path"][0] == list(layout.vehicles[0]) and data["path"][-1] == list(layout.cargo[0])
    assert data["length"] == pytest.approx(path_length(np.array(data["path"])))
    assert {"runtime_s", "message", "motion"} <= set(data)


def test_cli_layout_file_and_exit_codes(tmp_path):
    layout = tmp_path / "w.yaml"
    layout.write_text("size: [6, 4]\nvehicles: [[1, 2]]\ncargo: [[5, 2]]\n"
                      "obstacles:\n  - {center: [3, 1], size: [1, 2]}\n")
    ok = _cli("--layout", str(layout), "--start", "1,2", "--goal", "5,2", "--json",
              "--time-limit", "1.0", "--planner", "bitstar", "--motion", "reeds_shepp")
    assert ok.returncode == 0, ok.stderr
    assert len(json.loads(ok.stdout)["path"][0]) == 3
    blocked = _cli("--layout", str(layout), "--start", "1,2", "--goal", "3,1", "--json")
    assert blocked.returncode == 1 and json.loads(blocked.stdout)["status"] == "infeasible"
    text = _cli("--layout", str(layout), "--start", "1,2", "--goal", "3,1")
    assert text.returncode == 1 and "status: infeasible" in text.stdout


@pytest.mark.parametrize(("args", "match"), [
    (["--layout", "missing.yaml", "--start", "1,1", "--goal", "2,2"], "no such layout file"),
    (["--scenario", "dynamic", "--start", "1;1"], "--start"),
    (["--scenario", "dynamic", "--goal", "1,2,3"], "--goal"),
    (["--scenario", "dynamic", "--time-limit", "0"], "--time-limit"),
    (["--scenario", "dynamic", "--layout", "x.yaml"], "not allowed"),
])
def test_cli_bad_input_is_one_line_exit_2(args, match):
    out = _cli(*args)
    assert out.returncode == 2 and match in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1

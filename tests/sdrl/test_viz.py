"""The Rerun recordings of sdrl.viz, read back with ``rerun rrd verify`` and ``rrd print``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from sdrl import viz
from sdrl.replay import log_pairs, play_expert
from warehouse.env import WarehouseEnv

RERUN = str(Path(sys.executable).with_name("rerun"))


def _verify(path: Path) -> None:
    result = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_expert_episode_is_logged_step_by_step(tmp_path: Path) -> None:
    env = WarehouseEnv(scenario="simple-fixed")
    expert = play_expert(env, seed=0)
    assert expert is not None and expert.metrics["completion_rate"] == 1.0
    path = tmp_path / "episode.rrd"
    recording = viz.open_recording(path)
    log_pairs(recording, [(expert, expert)])
    viz.close_recording(recording)
    _verify(path)
    contents = viz.rrd_contents(path)
    for part in ("blocked", "obstacles", "walls"):
        assert contents[f"/world/map/{part}"] == {
            "Boxes2D" if part == "blocked" else "LineStrips2D": 1}
    for tree in ("expert", "policy"):
        base = f"/world/{tree}/episode0"
        assert contents[f"{base}/vehicles"]["Points2D"] == expert.steps + 1
        assert contents[f"{base}/trails"]["LineStrips2D"] == expert.steps + 1
        assert contents[f"{base}/cargo"]["Points2D"] == expert.steps + 1
        assert contents[f"{base}/events"]["TextLog"] == 4  # the four pickups, no collision
    assert "/world/expert/episode0/plan" in contents
    # Cargo disappears as it is picked: the last frame has none left.
    assert not np.isnan(expert.cargo[0]).any() and np.isnan(expert.cargo[-1]).all()


def test_episodes_follow_each_other_and_are_cleared(tmp_path: Path) -> None:
    env = WarehouseEnv(scenario="dynamic")
    first, second = play_expert(env, seed=3), play_expert(env, seed=4)
    assert first is not None and second is not None
    path = tmp_path / "two.rrd"
    recording = viz.open_recording(path)
    log_pairs(recording, [(first, first), (second, second)])
    viz.close_recording(recording)
    contents = viz.rrd_contents(path)
    assert contents["/world/expert/episode0"] == {"Clear": 1}
    assert "/world/expert/episode1" not in contents  # the last episode stays in view
    assert contents["/world/policy/episode1/vehicles"]["Points2D"] == second.steps + 1


def test_curves_are_scalars_per_metric(tmp_path: Path) -> None:
    rows = [{"global_step": 10 * i, "return": float(i), "steps": 5.0, "completion_rate": 0.5,
             "collisions": 1.0} for i in range(1, 38)]
    path = tmp_path / "curves.rrd"
    recording = viz.open_recording(path, [("dynamic", "ppo", 2)], timeline="global_step")
    viz.log_curves(recording, "dynamic", "ppo", 2, rows)
    viz.close_recording(recording)
    _verify(path)
    contents = viz.rrd_contents(path)
    curves = {k: v for k, v in contents.items() if k.startswith("/curves/")}
    assert set(curves) == {f"/curves/dynamic/ppo/seed2/{m}" for m in viz.CURVE_METRICS}
    assert all(v == {"Scalars": 37, "SeriesLines": 1} for v in curves.values())


def test_blueprint_has_both_map_views_and_four_curve_panels() -> None:
    blueprint = viz.default_blueprint([("dynamic", "sdrl", 1)])
    maps, curves = blueprint.root_container.contents
    assert [view.name for view in maps.contents] == ["expert", "policy"]
    assert [view.name for view in curves.contents] == list(viz.CURVE_METRICS)
    assert np.array_equal(viz.algo_colour("sdrl"), viz.ALGO_COLOURS["sdrl"])

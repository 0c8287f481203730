"""The Rerun recordings of sdrl.reporting.viz, read back with ``rerun rrd verify`` and
``rrd print``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from sdrl.reporting import viz
from sdrl.reporting.recording import log_pairs, play_expert
from sdrl.training import registry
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
    assert np.array_equal(viz.algo_colour("ppo"), registry.learner("ppo").colour)


def test_losses_are_curves_beside_the_metrics(tmp_path: Path) -> None:
    keys = ("losses/policy_loss", "charts/episodic_return", "eval/return")
    # losses.csv as read back: eval/* only where an evaluation ran, NaN where no episode ended.
    rows = [{"global_step": 256 * i, "losses/policy_loss": 0.1 * i,
             "charts/episodic_return": float("nan") if i == 1 else -float(i),
             **({"eval/return": 1.0} if i % 2 == 0 else {})} for i in range(1, 7)]
    path = tmp_path / "losses.rrd"
    recording = viz.open_recording(path, [("dynamic", "sdrl", 1)], loss_keys=keys)
    viz.log_curves(recording, "dynamic", "sdrl", 1, rows, keys)
    viz.close_recording(recording)
    _verify(path)
    contents = viz.rrd_contents(path)
    base = "/curves/dynamic/sdrl/seed1"
    assert contents[f"{base}/losses/policy_loss"] == {"Scalars": 6, "SeriesLines": 1}
    assert contents[f"{base}/charts/episodic_return"]["Scalars"] == 5
    assert contents[f"{base}/eval/return"]["Scalars"] == 3
    assert f"{base}/return" not in contents  # the metrics are logged from metrics.csv


def _names(container) -> list[str]:
    return [part.name for part in container.contents]


def test_a_replay_opens_on_its_episodes() -> None:
    blueprint = viz.default_blueprint()
    assert blueprint.time_panel.timeline == "step"
    maps, side = blueprint.root_container.contents
    assert _names(maps) == ["expert", "policy"]
    assert _names(side) == ["events"]  # no curve panels without curves


def test_a_replay_with_curves_keeps_them_in_tabs_of_their_own() -> None:
    blueprint = viz.default_blueprint([("dynamic", "sdrl", 1)], loss_keys=["losses/entropy"])
    assert blueprint.time_panel.timeline == "step"
    maps, side = blueprint.root_container.contents
    assert _names(maps) == ["expert", "policy"]
    events, metrics, losses = side.contents
    assert side.active_tab == 0 and events.name == "events"
    assert (metrics.name, losses.name) == ("metrics (global_step)", "losses (global_step)")
    assert _names(metrics) == list(viz.CURVE_METRICS)
    assert _names(losses) == ["losses/entropy"]
    assert losses.contents[0].contents == ["curves/dynamic/sdrl/seed1/losses/entropy"]


def test_curves_alone_open_on_global_step() -> None:
    runs = [("dynamic", "sdrl", 1), ("dynamic", "ppo", 1)]
    blueprint = viz.default_blueprint(runs, timeline="global_step")
    assert blueprint.time_panel.timeline == "global_step"
    assert _names(blueprint.root_container) == list(viz.CURVE_METRICS)
    assert blueprint.root_container.contents[0].contents == [
        viz.curve_path(*run, "return") for run in runs]
    tabs = viz.default_blueprint(runs, "global_step", ["losses/entropy"]).root_container
    assert _names(tabs) == ["metrics (global_step)", "losses (global_step)"]

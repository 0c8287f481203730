"""tools/gen_experts.py: verified Minari datasets, resume, refusals and failures."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import minari
import numpy as np
import pytest

from sdrl.errors import PartialLocked
from sdrl.experts.cache import planner_steps_for
from sdrl.experts.data import load_expert_transitions
from sdrl.experts.generate import generate
from sdrl.experts.minari_io import minari_root
from sdrl.experts.spec import ExpertSpec
from warehouse.spec import EnvSpec

REPO = Path(__file__).resolve().parents[2]
GEN = [sys.executable, str(REPO / "tools" / "gen_experts.py")]


def run_gen(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*GEN, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("experts")
    for scenario, episodes in (("dynamic", 6), ("simple-fixed", 2), ("complex-fixed", 1)):
        generate(ExpertSpec(env=EnvSpec(scenario), episodes=episodes), out, show_progress=False)
    for scenario, episodes in (("dynamic", 2), ("complex-fixed", 1)):
        generate(ExpertSpec(env=EnvSpec(scenario, motion="continuous"), episodes=episodes,
                            planner="ompl"), out, show_progress=False)
    return out


@pytest.mark.parametrize(
    "dataset_id", ["warehouse/dynamic-cbs-v0", "warehouse/simple-fixed-cbs-v0",
                   "warehouse/complex-fixed-cbs-v0", "warehouse/dynamic-ompl-continuous-v0",
                   "warehouse/complex-fixed-ompl-continuous-v0"]
)
def test_round_trip_replays_every_episode_exactly(datasets, dataset_id):
    with minari_root(datasets):
        data = minari.load_dataset(dataset_id)
        env = data.recover_environment()
        episodes = list(data.iterate_episodes())
        extra = list(data.storage.get_episode_metadata(range(len(episodes))))
        meta = data.storage.metadata
    motion = "continuous" if dataset_id.endswith("continuous-v0") else "lattice"
    assert meta["generator_version"] and meta["layout_hash"] and meta["motion"] == motion
    assert env.unwrapped.config.motion == motion
    for episode, info in zip(episodes, extra, strict=True):
        assert {"seed", "planner", "cost", "lower_bound", "planning_time_s"} <= set(info)
        obs, _ = env.reset(seed=int(info["seed"]))
        assert np.array_equal(obs, episode.observations[0])
        for t, action in enumerate(episode.actions):
            obs, reward, terminated, truncated, step_info = env.step(action)
            assert np.array_equal(obs, episode.observations[t + 1])
            assert reward == episode.rewards[t]
        assert terminated and not truncated
        assert step_info["metrics"]["completion_rate"] == 1.0
        assert step_info["metrics"]["collisions"] == 0
    env.close()


def test_summary_is_saved_beside_the_data(datasets):
    summary = json.loads((datasets / "warehouse" / "dynamic-cbs-v0" / "summary.json").read_text())
    assert summary["episodes_kept"] == 6 and summary["mean_steps"] > 5
    assert summary["mean_cost_over_lower_bound"] >= 1.0
    assert summary["planning_time_total_s"] > 0


def test_loader_gives_per_vehicle_transitions(datasets):
    single = load_expert_transitions(datasets / "warehouse" / "dynamic-cbs-v0")
    fleet = load_expert_transitions("warehouse/complex-fixed-cbs-v0", data_dir=datasets)
    for data, vehicles in ((single, 1), (fleet, 5)):
        steps = data.metadata["expert_steps"] * data.metadata["episodes"]
        assert len(data) == steps * vehicles
        assert data.observations.shape == data.next_observations.shape == (len(data), 162)
        assert data.observations.dtype == np.float32 and data.actions.max() <= 4
        assert data.dones.sum() == data.metadata["episodes"] * vehicles
        assert data.metadata["n_vehicles"] == vehicles
    # next_observations are the observations one step later within an episode
    same_episode = single.episode_ids[1:] == single.episode_ids[:-1]
    assert np.array_equal(single.next_observations[:-1][same_episode],
                          single.observations[1:][same_episode])


def test_planner_steps_match_the_dataset(datasets):
    data = load_expert_transitions(datasets / "warehouse" / "simple-fixed-cbs-v0")
    steps = planner_steps_for(EnvSpec("simple-fixed"))
    assert steps(0) == data.metadata["expert_steps"]


def test_killed_run_resumes_to_the_same_dataset(tmp_path):
    """A second generator is refused at once while the first runs, naming it; after a
    ``kill -9`` of the first, the rerun takes its lock over and resumes."""
    args = ["--scenario", "dynamic", "--episodes", "40", "--quiet"]
    reference = run_gen(*args, "--out", str(tmp_path / "ref"))
    assert reference.returncode == 0, reference.stderr
    out = tmp_path / "killed"
    proc = subprocess.Popen([*GEN, *args, "--out", str(out)], stderr=subprocess.DEVNULL)
    partial = out / ".partial" / "warehouse__dynamic-cbs-v0"
    deadline = time.time() + 120
    while len(list(partial.glob("attempt-*.npz"))) < 10 and time.time() < deadline:
        time.sleep(0.05)
    holder = re.escape(f"another generator (pid {proc.pid} on {socket.gethostname()})")
    try:
        with pytest.raises(PartialLocked, match=holder):
            generate(ExpertSpec(env=EnvSpec("dynamic"), episodes=40), out, show_progress=False)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (out / "warehouse" / "dynamic-cbs-v0").exists(), "a partial dataset was published"
    resumed = run_gen(*args, "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert f"took over the lock {partial}.lock left by pid {proc.pid}" in resumed.stderr
    a = load_expert_transitions(tmp_path / "ref" / "warehouse" / "dynamic-cbs-v0")
    b = load_expert_transitions(out / "warehouse" / "dynamic-cbs-v0")
    assert np.array_equal(a.observations, b.observations)
    assert np.array_equal(a.actions, b.actions)
    assert not partial.exists()


def test_refuses_to_overwrite_and_reports_bad_input(tmp_path):
    args = ["--scenario", "simple-fixed", "--episodes", "1", "--quiet", "--out", str(tmp_path)]
    assert run_gen(*args).returncode == 0
    again = run_gen(*args)
    assert again.returncode == 2 and "--overwrite" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    assert run_gen(*args, "--overwrite").returncode == 0

    bad_layout = tmp_path / "bad.yaml"
    bad_layout.write_text("size: [4, 4]\ncargo: [[9, 9]]\nvehicles: [[0.5, 0.5]]\n")
    for extra in (["--layout", str(bad_layout)], ["--scenario", "maze"], ["--planner", "magic"],
                  ["--motion", "continuous", "--planner", "auto"]):
        result = run_gen("--out", str(tmp_path), *extra)
        assert result.returncode == 2, extra
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("")
    result = run_gen("--scenario", "dynamic", "--out", str(not_a_dir / "sub"))
    assert result.returncode == 2 and "cannot write" in result.stderr


def test_a_failing_planner_writes_nothing(tmp_path):
    result = run_gen("--scenario", "complex-fixed", "--episodes", "2", "--time-limit", "0",
                     "--quiet", "--out", str(tmp_path))
    assert result.returncode == 2
    assert "only 0 of 2 episodes verified" in result.stderr and "timeout" in result.stderr
    assert not (tmp_path / "warehouse").exists()

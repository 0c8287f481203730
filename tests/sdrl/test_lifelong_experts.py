"""Lifelong experts: RHCR played step by step, replay-verified, resumable, and trained on."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import minari
import numpy as np
import pytest

import warehouse
from sdrl.errors import GenerationError
from sdrl.experts.data import load_expert_transitions
from sdrl.experts.episode import plan_and_replay, plan_episode
from sdrl.experts.generate import generate
from sdrl.experts.minari_io import minari_root
from sdrl.experts.partial import PartialRun
from sdrl.experts.spec import ExpertSpec, default_planner
from sdrl.train import main as train_main
from warehouse.spec import EnvSpec

LAYOUTS = Path(warehouse.__file__).parent / "layouts"
OPTIONS = {"n_vehicles": 3, "n_cargo": 3, "min_size": 12, "max_size": 12, "max_steps": 40}
"""A small generated world: 3 vehicles, 3 open tasks, 12 x 12 cells, 40-step horizon."""
TINY = EnvSpec("lifelong", options=OPTIONS)
SPEC = ExpertSpec(env=TINY, episodes=3)
FLAGS = ["--scenario", "lifelong", "--n-vehicles", "3", "--n-cargo", "3", "--min-size", "12",
         "--max-size", "12", "--max-steps", "40"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Minari root of a 3-episode lifelong dataset."""
    out = tmp_path_factory.mktemp("lifelong")
    summary = generate(SPEC, out, show_progress=False)
    assert summary.episodes_kept == 3 and summary.solvers == {"rhcr": 3}
    return out


def test_lifelong_worlds_default_to_rhcr_and_refuse_tour_planners():
    assert SPEC.planner == "rhcr" and SPEC.lifelong
    assert SPEC.dataset_id == "warehouse/lifelong-k3-c3-s12-rhcr-v0"
    assert ExpertSpec(env=TINY, planner="pibt").dataset_id.endswith("-pibt-v0")
    on_file = EnvSpec("lifelong", layout=str(LAYOUTS / "complex-fixed.yaml"))
    assert ExpertSpec(env=on_file).dataset_id == "warehouse/complex-fixed-lifelong-rhcr-v0"
    assert default_planner("lattice", "lifelong") == "rhcr"
    with pytest.raises(GenerationError, match="lifelong experts need --planner rhcr"):
        ExpertSpec(env=TINY, planner="pp")
    with pytest.raises(GenerationError, match="drives lifelong tasks"):
        ExpertSpec(env=EnvSpec("dynamic"), planner="rhcr")
    collect = ExpertSpec(env=EnvSpec("dynamic"))
    assert collect.planner == "auto" and not collect.lifelong
    assert set(collect.to_dict()) == {"env", "planner", "sampler", "episodes", "seed",
                                      "time_limit"}


def test_episodes_replay_exactly_without_collisions(dataset):
    with minari_root(dataset):
        data = minari.load_dataset(SPEC.dataset_id)
        env = data.recover_environment()
        episodes = list(data.iterate_episodes())
        metas = list(data.storage.get_episode_metadata(range(len(episodes))))
        meta = data.storage.metadata
    assert (meta["planner"], meta["task"], meta["scenario"]) == ("rhcr", "lifelong", "lifelong")
    assert "rhcr" in meta["algorithm_name"] and json.loads(meta["planner_config"])["window"]
    assert len(meta["episode_deliveries"]) == 3
    for episode, info in zip(episodes, metas, strict=True):
        assert (info["planner"], info["solver"], info["status"]) == ("rhcr", "rhcr", "solved")
        assert len(episode.actions) == OPTIONS["max_steps"]
        obs, _ = env.reset(seed=int(info["seed"]))
        assert np.array_equal(obs, episode.observations[0])
        for t, action in enumerate(episode.actions):
            obs, reward, terminated, truncated, step_info = env.step(action)
            assert np.array_equal(obs, episode.observations[t + 1])
            assert reward == episode.rewards[t]
        assert truncated and not terminated  # lifelong episodes only truncate
        assert step_info["metrics"]["collisions"] == 0
        assert step_info["metrics"]["deliveries"] >= 1
    env.close()
    loaded = load_expert_transitions(dataset / SPEC.dataset_id)
    assert loaded.metadata["planner"] == "rhcr" and not loaded.dones.any()
    assert len(loaded) == 3 * OPTIONS["max_steps"] * OPTIONS["n_vehicles"]
    summary = json.loads((dataset / SPEC.dataset_id / "summary.json").read_text())
    assert summary["mean_deliveries"] >= 1 and summary["mean_throughput"] > 0


def test_interrupted_generation_resumes_to_the_same_dataset(dataset, tmp_path):
    out = tmp_path / "resumed"
    with PartialRun(out, SPEC, overwrite=False) as partial:
        partial.save(plan_and_replay(SPEC, 0, SPEC.attempt_seed(0), {}))
        (partial.root / "attempt-0000001.npz.left-by-a-kill.tmp").write_bytes(b"PK")
    generate(SPEC, out, show_progress=False)
    clean, resumed = (load_expert_transitions(d / SPEC.dataset_id) for d in (dataset, out))
    assert np.array_equal(clean.observations, resumed.observations)
    assert np.array_equal(clean.actions, resumed.actions)
    assert not (out / ".partial" / SPEC.dataset_id.replace("/", "__")).exists()


@pytest.mark.parametrize(("options", "time_limit", "reason"), [
    ({"max_steps": 2}, 10.0, "replay: no delivery"),
    ({}, 0.0, "planner timeout"),
])
def test_rejected_episodes_are_counted_and_never_written(tmp_path, options, time_limit, reason):
    spec = ExpertSpec(env=EnvSpec("lifelong", options={**OPTIONS, **options}), episodes=1,
                      time_limit=time_limit)
    with pytest.raises(GenerationError, match=f"only 0 of 1 episodes verified.*{reason}"):
        generate(spec, tmp_path, show_progress=False)
    assert not (tmp_path / "warehouse").exists()


def test_plan_episode_plays_the_episode_and_puts_the_env_back():
    env = TINY.make()
    obs, _ = env.reset(seed=3)
    planned = plan_episode(env, "rhcr", time_limit=10.0)
    assert planned.actions is not None and planned.actions.shape == (40, 3)
    assert planned.meta["solver"] == "rhcr" and len(planned.paths) == 3
    assert np.array_equal(env.core.observe()[0], obs)
    for joint in planned.actions:
        *_, info = env.step(joint)
    assert info["metrics"]["collisions"] == 0


def test_sdrl_trains_on_generated_lifelong_experts(tmp_path, monkeypatch):
    monkeypatch.setenv("SDRL_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "run"
    code = train_main(["--algo", "sdrl", *FLAGS, "--total-steps", "256", "--num-envs", "2",
                       "--ppo.num-steps", "64", "--expert-episodes", "2", "--eval.episodes", "1",
                       "--eval.no-optimality-gap", "--torch-threads", "1", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["experts"].endswith("warehouse/lifelong-k3-c3-s12-rhcr-v0")
    assert summary["experts"].startswith(str(tmp_path / "cache"))
    assert 0.0 <= summary["completion_rate"] <= 1.0
    with (out / "metrics.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert rows and all(float(r["steps"]) <= OPTIONS["max_steps"] for r in rows)

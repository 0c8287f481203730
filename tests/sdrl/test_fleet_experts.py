"""Fleet-scale experts: procedural and map layouts with 8 to 64 vehicles, replayed from the
dataset, with the planner's makespan, sum of costs and lower bounds per episode."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import minari
import numpy as np
import pytest

from sdrl.errors import GenerationError
from sdrl.experts.data import load_expert_transitions
from sdrl.experts.generate import generate
from sdrl.experts.minari_io import minari_root
from sdrl.experts.spec import ExpertSpec
from sdrl.gen_experts import GenExpertsArgs
from warehouse.spec import EnvSpec

REPO = Path(__file__).resolve().parents[2]
GEN = [sys.executable, str(REPO / "tools" / "gen_experts.py")]
MAP = REPO.parent / "shared" / "data" / "mapf-benchmark" / "warehouse-10-20-10-2-1.map"


def procedural(vehicles: int, cargo: int, side: int) -> EnvSpec:
    return EnvSpec("procedural", options={"n_vehicles": vehicles, "n_cargo": cargo,
                                          "min_size": side, "max_size": side})


def replay_dataset(root: Path, dataset_id: str, vehicles: int) -> list[dict]:
    """Replay every episode from its seed; the episode metadata, checked on the way."""
    with minari_root(root):
        data = minari.load_dataset(dataset_id)
        env = data.recover_environment()
        episodes = list(data.iterate_episodes())
        metas = list(data.storage.get_episode_metadata(range(len(episodes))))
    for episode, meta in zip(episodes, metas, strict=True):
        assert episode.observations.shape[:2] == (len(episode.actions) + 1, vehicles)
        obs, _ = env.reset(seed=int(meta["seed"]))
        assert np.array_equal(obs, episode.observations[0])
        for action in episode.actions:
            obs, _, terminated, truncated, info = env.step(action)
        assert terminated and not truncated
        assert info["metrics"]["collisions"] == 0
        assert info["metrics"]["completion_rate"] == 1.0
        assert info["metrics"]["steps"] <= meta["makespan"]
        assert meta["lower_bound"] <= meta["sum_of_costs"] == meta["cost"]
        assert meta["makespan_lower_bound"] <= meta["makespan"]
        assert meta["makespan_lower_bound"] <= info["metrics"]["steps"]  # bounds any policy
    env.close()
    return metas


@pytest.mark.parametrize(("vehicles", "cargo", "side", "episodes", "solver"),
                         [(8, 24, 32, 3, "tours+cbs"), (64, 128, 64, 2, "tours+pp")])
def test_fleet_experts_replay_clean(tmp_path, vehicles, cargo, side, episodes, solver):
    spec = ExpertSpec(env=procedural(vehicles, cargo, side), episodes=episodes)
    summary = generate(spec, tmp_path, show_progress=False)
    assert summary.episodes_kept == episodes and summary.solvers == {solver: episodes}
    assert summary.mean_makespan_over_lower_bound >= 1.0
    metas = replay_dataset(tmp_path, spec.dataset_id, vehicles)
    assert {m["solver"] for m in metas} == {solver}


def test_map_layout_with_drawn_counts(tmp_path):
    env = EnvSpec(None, layout=str(MAP), options={"n_vehicles": 16, "n_cargo": 32,
                                                  "randomize": True})
    spec = ExpertSpec(env=env, episodes=1)
    assert spec.dataset_id == "warehouse/warehouse-10-20-10-2-1-k16-c32-cbs-v0"
    generate(spec, tmp_path, show_progress=False)
    replay_dataset(tmp_path, spec.dataset_id, 16)


def test_dataset_ids_name_what_differs_from_the_defaults():
    names = {
        "procedural-cbs-v0": EnvSpec("procedural"),
        "procedural-k64-c128-s64-cbs-v0": procedural(64, 128, 64),
        "procedural-s32-cbs-v0": procedural(8, 24, 32),
        "procedural-c48-s20-40-eval-cbs-v0": EnvSpec("procedural", options={
            "n_cargo": 48, "min_size": 20, "max_size": 40, "split": "eval"}),
        "dynamic-k2-cbs-v0": EnvSpec("dynamic", options={"n_vehicles": 2}),
    }
    for name, env in names.items():
        assert ExpertSpec(env=env).dataset_id == f"warehouse/{name}"
    a, b = ExpertSpec(env=procedural(8, 24, 32)), ExpertSpec(env=procedural(8, 24, 48))
    assert a.cache_key() != b.cache_key()


@pytest.mark.parametrize("scenario", ["simple-fixed", "complex-fixed", "dynamic"])
def test_the_planner_registry_kept_the_cached_datasets_of_the_committed_results(scenario):
    """``auto`` and ``pp`` keep the names ``cbs`` and ``prioritized`` in dataset ids and
    cache keys: the committed runs' expert folders are still the ones the cache uses."""
    used = {json.loads(path.read_text())["experts"]
            for path in (REPO / "docs" / "results" / scenario).glob("*/summary.json")} - {None}
    spec = ExpertSpec(env=EnvSpec(scenario))
    assert spec.planner == "auto" and used
    assert {Path(p).relative_to(Path(p).parents[2]).as_posix() for p in used} == {
        f"{spec.cache_key()}/{spec.dataset_id}"}


def test_flags_become_env_options(tmp_path):
    args = GenExpertsArgs(out=tmp_path, layout=MAP, n_vehicles=4, n_cargo=8, max_steps=400)
    assert args.spec().env.options == {"n_vehicles": 4, "n_cargo": 8, "randomize": True,
                                       "max_steps": 400}
    with pytest.raises(GenerationError, match="--min-size"):
        GenExpertsArgs(out=tmp_path, scenario="dynamic", min_size=20).spec()


def test_cli_writes_a_procedural_fleet_dataset(tmp_path):
    result = subprocess.run(
        [*GEN, "--scenario", "procedural", "--n-vehicles", "8", "--n-cargo", "24",
         "--episodes", "2", "--quiet", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    data = load_expert_transitions(tmp_path / "warehouse" / "procedural-cbs-v0")
    assert data.metadata["n_vehicles"] == 8 and data.metadata["episodes"] == 2
    assert len(data) == 8 * data.metadata["expert_steps"] * 2
    assert data.env == EnvSpec("procedural", options={"n_vehicles": 8, "n_cargo": 24})
    with minari_root(tmp_path):
        episode = next(minari.load_dataset("warehouse/procedural-cbs-v0").iterate_episodes())
    steps = len(episode.actions)
    assert episode.observations.shape == (steps + 1, 8, data.metadata["obs_dim"])

    bad = subprocess.run([*GEN, "--scenario", "procedural", "--n-vehicles", "5000",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr

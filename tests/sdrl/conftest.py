"""Fixtures of the learner tests: a scripted geodesic-greedy expert (no planner needed), and
one short PPO run shared by the compare, replay and browser tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sdrl.experts.data import ExpertTransitions
from sdrl.experts.generate import generate
from sdrl.experts.spec import ExpertSpec
from warehouse.geometry import FREE
from warehouse.spec import EnvSpec
from warehouse.vector import WarehouseVectorEnv


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread() -> None:
    """Small networks run fastest on one thread, and the env has the other core."""
    torch.set_num_threads(1)


def greedy_actions(envs: WarehouseVectorEnv) -> np.ndarray:
    """Each vehicle's move that most shortens its geodesic distance to its nearest cargo."""
    core = envs.core
    candidates = core.cell[:, :, None] + core.moves[None, None, :]
    target = core.near_idx[:, :, 0]
    rows = np.take_along_axis(core.cargo_row[:, None, :], target[:, :, None], axis=2)
    dist = core.table[rows * core.cells_per_env + candidates].astype(np.int64)
    dist[core.static[candidates] != FREE] = 1 << 30
    dist[:, :, 0] = 1 << 30
    return dist.argmin(axis=2)


def rollout(
    scenario: str, episodes: int, seed: int, policy: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-vehicle (obs, actions, dones, episode ids) of ``episodes`` single-env episodes."""
    envs = WarehouseVectorEnv(num_envs=1, scenario=scenario)
    rng = np.random.default_rng(seed)
    obs_list, act_list, done_list, ids = [], [], [], []
    for episode in range(episodes):
        obs, _ = envs.reset(seed=seed + episode)
        while True:
            if policy == "greedy":
                actions = greedy_actions(envs)
            else:
                actions = rng.integers(0, 5, size=(1, envs.n_vehicles))
            obs_list.append(obs[0])
            act_list.append(actions[0])
            obs, _, terminated, truncated, _ = envs.step(actions)
            done_list.append(np.repeat(terminated, envs.n_vehicles))
            ids.append(np.full(envs.n_vehicles, episode))
            if terminated[0] or truncated[0]:
                break
    return (np.concatenate(obs_list).astype(np.float32), np.concatenate(act_list),
            np.concatenate(done_list), np.concatenate(ids))


def as_transitions(scenario: str, episodes: int, seed: int) -> ExpertTransitions:
    """Scripted-expert transitions in the loader's format."""
    obs, actions, dones, ids = rollout(scenario, episodes, seed, "greedy")
    following = np.concatenate([obs[1:], obs[-1:]])
    return ExpertTransitions(
        observations=obs, actions=actions.astype(np.int64), next_observations=following,
        dones=dones, episode_ids=ids.astype(np.int64),
        metadata={"scenario": scenario, "obs_dim": obs.shape[1], "n_vehicles": 1,
                  "expert_steps": len(obs) / episodes},
    )


@pytest.fixture(scope="session")
def dynamic_experts() -> ExpertTransitions:
    """Scripted-expert transitions of 30 ``dynamic`` episodes."""
    return as_transitions("dynamic", 30, seed=0)


@pytest.fixture(scope="session")
def simple_experts() -> ExpertTransitions:
    """Scripted-expert transitions of 5 ``simple-fixed`` episodes."""
    return as_transitions("simple-fixed", 5, seed=0)


@pytest.fixture(scope="session")
def random_samples() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Uniform-random-policy samples of 30 ``dynamic`` episodes."""
    return rollout("dynamic", 30, seed=1000, policy="random")


_TINY_RUN = ["--algo", "ppo", "--scenario", "simple-fixed", "--total-steps", "2000",
            "--num-envs", "4", "--eval.episodes", "2", "--eval.no-optimality-gap"]
"""Trainer flags of the shared run (a few seconds of PPO on simple-fixed)."""


@pytest.fixture(scope="module")
def experts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small planner-made simple-fixed dataset (a Minari directory)."""
    out = tmp_path_factory.mktemp("experts")
    spec = ExpertSpec(env=EnvSpec("simple-fixed"), episodes=3)
    generate(spec, out, show_progress=False)
    return out / spec.dataset_id


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished PPO run directory, trained once per test session."""
    run = tmp_path_factory.getbasetemp() / "ppo-simple-fixed-2000"
    subprocess.run([sys.executable, "-m", "sdrl.train", *_TINY_RUN, "--out", str(run)],
                   check=True, capture_output=True)
    return run

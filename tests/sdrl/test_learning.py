"""Learning signals in seconds: PPO and SDRL beat the random policy on ``simple-fixed``."""

from __future__ import annotations

import numpy as np

from sdrl.learners.ppo import PPOConfig
from sdrl.learners.variants import variant
from sdrl.nn.networks import Actor
from sdrl.train import fit
from sdrl.training import registry
from sdrl.training.config import EvalConfig, TrainConfig
from sdrl.training.evaluation import evaluate_policy
from warehouse.spec import EnvSpec

SIMPLE = EnvSpec("simple-fixed")


def random_completion(episodes: int = 40) -> float:
    from warehouse.vector import WarehouseVectorEnv

    envs = WarehouseVectorEnv(num_envs=episodes, scenario="simple-fixed")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    done = np.zeros(episodes, dtype=bool)
    completion = np.zeros(episodes)
    while not done.all():
        *_, info = envs.step(rng.integers(0, 5, size=(episodes, 1)))
        if "_metrics" in info:
            new = info["_metrics"] & ~done
            completion[new] = info["metrics"]["completion_rate"][new]
            done |= new
    return float(completion.mean())


def train_tiny(tmp_path, label: str, experts=None, total_steps: int = 40_960) -> Actor:
    ppo = PPOConfig(num_steps=128, hidden_sizes=(64, 64))
    options = variant(label, registry.learner(label.split("+")[0]).load_config()(ppo=ppo))
    config = TrainConfig(scenario="simple-fixed", num_envs=8, total_steps=total_steps,
                         checkpoint_every=100_000, out=tmp_path, learner=options)
    actor, _ = fit(config, config.env.make_vec(config.num_envs), experts, show_progress=False)
    return actor


def test_ppo_improves_completion_over_the_random_policy(tmp_path):
    actor = train_tiny(tmp_path, "ppo")
    summary = evaluate_policy(actor, SIMPLE, EvalConfig(episodes=40),
                              show_progress=False)
    baseline = random_completion()
    assert baseline < 0.1
    assert summary["completion_rate"] > baseline + 0.2


def test_sdrl_without_a_warm_start_improves_completion_over_the_random_policy(
        tmp_path, simple_experts):
    actor = train_tiny(tmp_path, "sdrl", experts=simple_experts)
    summary = evaluate_policy(actor, SIMPLE, EvalConfig(episodes=40), show_progress=False)
    assert summary["completion_rate"] > random_completion() + 0.2


def test_sdrl_after_the_warm_start_imitates_the_expert_path(tmp_path, simple_experts):
    actor = train_tiny(tmp_path, "sdrl+bc", experts=simple_experts, total_steps=10_240)
    summary = evaluate_policy(actor, SIMPLE, EvalConfig(episodes=20),
                              show_progress=False)
    assert summary["completion_rate"] > 0.9
    assert summary["steps"] < 40  # the scripted expert takes 29 steps


def test_ppo_with_a_shared_trunk_on_two_update_threads_improves_over_the_random_policy(
        tmp_path):
    import torch

    ppo = PPOConfig(num_steps=128, hidden_sizes=(64, 64), shared_trunk=True)
    config = TrainConfig(scenario="simple-fixed", num_envs=8, total_steps=40_960,
                         checkpoint_every=100_000, out=tmp_path, update_threads=2,
                         learner=registry.learner("ppo").load_config()(ppo=ppo))
    actor, _ = fit(config, config.env.make_vec(config.num_envs), None, show_progress=False)
    assert torch.get_num_threads() == config.torch_threads  # acting threads restored
    summary = evaluate_policy(actor, SIMPLE, EvalConfig(episodes=40), show_progress=False)
    assert summary["completion_rate"] > random_completion() + 0.2


def test_large_minibatches_update_on_every_core_and_small_ones_on_the_acting_threads():
    import os

    import torch

    from sdrl.learners.onpolicy import OnPolicy

    def threads(num_envs: int, n_vehicles: int, **given) -> int:
        config = TrainConfig(algo="ppo", scenario="procedural", n_vehicles=n_vehicles,
                             num_envs=num_envs, **given)
        envs = config.env.make_vec(num_envs)
        return OnPolicy(config, envs, None, torch.Generator(), torch.device("cpu")).update_threads

    assert threads(2, 2) == 1  # 128 x 4 / 4 = 128 samples a minibatch
    assert threads(10, 16) == len(os.sched_getaffinity(0))  # 5120
    assert threads(10, 16, update_threads=1) == 1

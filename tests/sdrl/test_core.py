"""Shared core: configs, buffers, normaliser, sampling, env snapshots."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from sdrl.errors import CheckpointError, TrainConfigError
from sdrl.learners.bc import BCBaselineConfig
from sdrl.learners.gail import GAILConfig
from sdrl.learners.onpolicy import GAILBaselineConfig, SDRLConfig
from sdrl.learners.ppo import PPOConfig
from sdrl.nn.buffers import ReplayBuffer, RunningMeanStd
from sdrl.nn.networks import Actor, sample_actions
from sdrl.training.checkpoint import env_snapshot, restore_env
from sdrl.training.config import TrainConfig, from_dict, to_dict
from warehouse.vector import WarehouseVectorEnv


def test_config_round_trips_through_json():
    config = TrainConfig(scenario="simple-fixed", total_steps=5000, learner=GAILBaselineConfig(
        gail=GAILConfig(reward_form="positive", hidden_sizes=(32,))))
    restored = from_dict(TrainConfig, json.loads(json.dumps(to_dict(config))))
    assert restored == config and restored.algo == "gail"
    assert isinstance(restored.learner, GAILBaselineConfig)
    assert restored.learner.gail.hidden_sizes == (32,)


@pytest.mark.parametrize(
    ("kwargs", "flag"),
    [
        ({"num_envs": 0}, "--num-envs"),
        ({"total_steps": 0}, "--total-steps"),
        ({"algo": "ppo", "learner": SDRLConfig()}, "--algo ppo was given options of 'sdrl'"),
        ({"scenario": "dynamic", "layout": "x.yaml"}, "--layout"),
        ({"algo": "dqn"}, "unknown learner 'dqn'"),
    ],
)
def test_invalid_configs_name_the_flag(kwargs, flag):
    with pytest.raises(TrainConfigError, match=flag):
        TrainConfig(**kwargs)


@pytest.mark.parametrize(("build", "flag"), [
    (lambda: PPOConfig(gamma=1.5), "--ppo.gamma"),
    (lambda: GAILConfig(epochs=0), "--gail.epochs"),
    (lambda: SDRLConfig(eta=1.5), "--eta"),
    (lambda: SDRLConfig(eta_final=-0.1), "--eta-final"),
])
def test_learner_config_errors_name_the_flag(build, flag):
    with pytest.raises(TrainConfigError, match=flag):
        build()


def test_defaults_per_algorithm():
    assert TrainConfig().options.eta_at(0.0) == 0.5 and TrainConfig().steps == 1_000_000
    ppo = TrainConfig(algo="ppo")
    assert ppo.options.eta_at(0.0) == 0.0 and not ppo.needs_experts
    assert TrainConfig(algo="gail").options.eta_at(1.0) == 1.0
    assert TrainConfig(algo="bc").needs_experts
    assert TrainConfig(scenario="simple-fixed").steps == 200_000


def test_configs_saved_before_the_learners_owned_their_options_still_load():
    legacy = {key: value for key, value in to_dict(TrainConfig(algo="bc")).items()
              if key != "learner"}
    legacy.update(eta=None, eta_final=None, bc_warm_start=False, sac={},
                  ppo={"hidden_sizes": [32, 32]}, bc={"epochs": 3}, gail={}, oracle={})
    restored = from_dict(TrainConfig, legacy)
    assert isinstance(restored.learner, BCBaselineConfig)
    assert restored.learner.hidden_sizes == (32, 32) and restored.learner.bc.epochs == 3


def test_running_mean_std_matches_numpy_over_batches():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=1000)
    rms = RunningMeanStd(epsilon=0.0)
    for chunk in np.array_split(data, 7):
        rms.update(chunk)
    assert rms.mean == pytest.approx(data.mean())
    assert rms.var == pytest.approx(data.var())
    normalised = rms.normalize(data, clip=10.0)
    assert abs(normalised.mean()) < 1e-6 and normalised.std() == pytest.approx(1.0, rel=1e-4)


def test_replay_buffer_wraps_and_round_trips():
    buffer = ReplayBuffer(capacity=5, obs_dim=2)
    for start in (0, 3):
        rows = np.arange(start, start + 3, dtype=np.float32)
        obs = np.stack([rows, rows], axis=1)
        buffer.add(obs, rows.astype(np.int64), rows, obs + 1, rows > 4)
    assert buffer.size == 5 and buffer.pos == 1
    assert buffer.obs[0, 0] == 5.0  # the sixth transition overwrote the first
    copy = ReplayBuffer(capacity=5, obs_dim=2)
    copy.load_state_dict(buffer.state_dict())
    a = buffer.sample(16, np.random.default_rng(1), torch.device("cpu"))
    b = copy.sample(16, np.random.default_rng(1), torch.device("cpu"))
    for x, y in zip(a, b, strict=True):
        torch.testing.assert_close(x, y)


def test_sample_actions_follows_the_distribution_and_the_generator():
    logits = torch.log(torch.tensor([[0.1, 0.2, 0.3, 0.4, 0.0]]).clamp_min(1e-12)).repeat(20000, 1)
    actions = sample_actions(logits, torch.Generator().manual_seed(0))
    freq = torch.bincount(actions, minlength=5).float() / len(actions)
    torch.testing.assert_close(freq, torch.tensor([0.1, 0.2, 0.3, 0.4, 0.0]), atol=0.015, rtol=0)
    again = sample_actions(logits, torch.Generator().manual_seed(0))
    assert torch.equal(actions, again)


def test_actor_payload_rebuilds_the_same_policy():
    actor = Actor(7, (16, 8), torch.Generator().manual_seed(3))
    copy = Actor.from_payload(actor.payload())
    x = torch.randn(4, 7)
    torch.testing.assert_close(actor(x), copy(x))


def test_env_snapshot_resumes_mid_episode_identically():
    rng = np.random.default_rng(0)
    envs = WarehouseVectorEnv(num_envs=3, scenario="dynamic")
    envs.reset(seed=5)
    for _ in range(50):
        envs.step(rng.integers(0, 5, size=(3, 1)))
    snapshot = env_snapshot(envs)
    actions = rng.integers(0, 5, size=(300, 3, 1))
    expected = [envs.step(a)[:4] for a in actions]
    other = WarehouseVectorEnv(num_envs=3, scenario="dynamic")
    other.reset(seed=99)
    restore_env(other, snapshot)
    for a, (obs, reward, term, trunc) in zip(actions, expected, strict=True):
        got = other.step(a)
        np.testing.assert_array_equal(got[0], obs)
        np.testing.assert_array_equal(got[1], reward)
        np.testing.assert_array_equal(got[2] | got[3], term | trunc)


def test_env_snapshot_refuses_another_batch_size():
    envs = WarehouseVectorEnv(num_envs=2, scenario="dynamic")
    envs.reset(seed=0)
    with pytest.raises(CheckpointError, match="num_envs.* is 2, this engine has 3 envs"):
        restore_env(WarehouseVectorEnv(num_envs=3, scenario="dynamic"), env_snapshot(envs))


def test_a_policy_for_other_observations_is_refused_with_a_clear_error():
    from sdrl.training.config import EvalConfig
    from sdrl.training.evaluation import evaluate_policy
    from warehouse.spec import EnvSpec

    actor = Actor(100, (8,), torch.Generator().manual_seed(0))
    with pytest.raises(CheckpointError, match="observations of size 100.*162"):
        evaluate_policy(actor, EnvSpec("simple-fixed"), EvalConfig(episodes=1), show_progress=False)


def test_optimality_gap_over_completed_instances():
    from sdrl.training.evaluation import optimality_gap

    episodes = [{"completion_rate": 1.0, "steps": 30.0}, {"completion_rate": 0.5, "steps": 100.0},
                {"completion_rate": 1.0, "steps": 50.0}, {"completion_rate": 1.0, "steps": 9.0}]
    planned = {10: 20, 11: 40, 12: 25, 13: None}
    gap, count = optimality_gap(episodes, [10, 11, 12, 13], planned.get, fixed_instance=False,
                                show_progress=False)
    assert count == 2 and gap == pytest.approx((30 / 20 + 50 / 25) / 2)
    gap, count = optimality_gap(episodes, [10, 11, 12, 13], planned.get, fixed_instance=True,
                                show_progress=False)
    assert count == 3 and gap == pytest.approx((30 + 50 + 9) / 20 / 3)

"""``SingleVehicle``: one vehicle with ``Discrete(5)`` actions and flat observations passes
gymnasium's and SB3's env checkers and trains with SB3."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import DQN
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import warehouse
from warehouse import ConfigError, SingleVehicle

SINGLE_IDS = ["warehouse/Dynamic-v0", "warehouse/SimpleFixed-v0"]
WRAPPED_NOTICE = "is different from the unwrapped version"
"""gymnasium's ``check_env`` says so of every wrapped env, ``gym.make("CartPole-v1")`` too."""


@pytest.mark.parametrize("env_id", SINGLE_IDS)
def test_checkers_pass_without_warnings(env_id, capsys):
    env = SingleVehicle(gym.make(env_id))
    assert env.action_space == gym.spaces.Discrete(5)
    assert env.observation_space.shape == (gym.make(env_id).observation_space.shape[1],)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=False)
        sb3_check_env(SingleVehicle(gym.make(env_id)))
        sb3_check_env(SingleVehicle(gym.make(env_id, max_steps=5)))
    assert [str(w.message) for w in caught if WRAPPED_NOTICE not in str(w.message)] == []


def test_same_episode_as_the_wrapped_env():
    single, wrapped = SingleVehicle(gym.make("warehouse/Dynamic-v0")), gym.make(
        "warehouse/Dynamic-v0")
    obs, info = single.reset(seed=3)
    assert np.array_equal(obs, wrapped.reset(seed=3)[0][0])
    for action in [1, 2, 3, 4, 0] * 10:
        obs, reward, terminated, truncated, info = single.step(action)
        expected = wrapped.step(np.array([action]))
        assert np.array_equal(obs, expected[0][0]) and reward == expected[1]
    with pytest.raises(warehouse.ActionError):
        single.step(float("nan"))


def test_fleets_are_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"one vehicle; this one has 5 .*parallel_env"):
        SingleVehicle(gym.make("warehouse/ComplexFixed-v0"))
    with pytest.raises(ConfigError, match="this one has no"):
        SingleVehicle(gym.make("CartPole-v1"))
    one = SingleVehicle(gym.make("warehouse/Procedural-v0", n_vehicles=1, n_cargo=3,
                                 min_size=16, max_size=20))
    assert one.reset(seed=0)[0].shape == one.observation_space.shape


def test_sync_vector_env_of_it_is_cleanrl_ready():
    envs = gym.make_vec("warehouse/SimpleFixed-v0", num_envs=2, vectorization_mode="sync",
                        wrappers=[SingleVehicle])
    assert isinstance(envs.single_action_space, gym.spaces.Discrete)  # CleanRL's DQN check
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, *envs.single_observation_space.shape)


def test_sb3_dqn_runs_a_few_hundred_steps():
    env = SingleVehicle(gym.make("warehouse/SimpleFixed-v0", reset_on_collision=False))
    model = DQN("MlpPolicy", env, learning_starts=50, train_freq=4, buffer_size=1_000,
                policy_kwargs={"net_arch": [16]}, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))

"""The vector engine equals independent single envs, and plugs into gymnasium.make_vec."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import warehouse
from warehouse import ResetNeededError, worlds
from warehouse.env import WarehouseEnv
from warehouse.vector import DEFAULT_NUM_ENVS, WarehouseVectorEnv

CASES = [(s, m) for s in warehouse.SCENARIOS for m in warehouse.MOTIONS
         if not (worlds.world(s).fresh_layouts and m == "continuous")]


@pytest.mark.parametrize(("scenario", "motion"), CASES)
def test_vector_env_equals_single_envs_step_by_step(scenario, motion):
    count, seed, steps = 3, 11, 250
    options = {"max_steps": 40, "reset_on_collision": False} if scenario == "complex-fixed" else {}
    if motion == "continuous":
        options.update(motion=motion, max_steps=60)
    vector = WarehouseVectorEnv(num_envs=count, scenario=scenario, **options)
    singles = [WarehouseEnv(scenario=scenario, **options) for _ in range(count)]
    obs, _ = vector.reset(seed=seed)
    for i, env in enumerate(singles):
        single_obs, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs[i], single_obs)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(steps):
        actions = rng.integers(0, 5, size=(count, vector.n_vehicles))
        obs, rewards, terminated, truncated, info = vector.step(actions)
        for i, env in enumerate(singles):
            s_obs, s_reward, s_term, s_trunc, s_info = env.step(actions[i])
            assert rewards[i] == pytest.approx(s_reward)
            assert (terminated[i], truncated[i]) == (s_term, s_trunc)
            assert np.array_equal(info["positions"][i], s_info["positions"])
            if s_term or s_trunc:
                episodes += 1
                assert info["_metrics"][i] and info["_final_obs"][i]
                assert np.array_equal(info["final_obs"][i], s_obs)
                for key, value in s_info["metrics"].items():
                    assert info["metrics"][key][i] == pytest.approx(value, nan_ok=True), key
                s_obs, _ = env.reset()
            assert np.array_equal(obs[i], s_obs)
    assert episodes >= 3


def test_make_vec_uses_the_batched_engine():
    envs = gym.make_vec(
        "warehouse/SimpleFixed-v0", num_envs=6, vectorization_mode="vector_entry_point"
    )
    assert isinstance(envs.unwrapped, WarehouseVectorEnv)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (6, 1, envs.single_observation_space.shape[1])
    obs, rewards, *_ = envs.step(envs.action_space.sample())
    assert rewards.shape == (6,) and envs.observation_space.contains(obs)
    assert WarehouseVectorEnv().num_envs == DEFAULT_NUM_ENVS == 10


def test_vector_env_needs_a_reset_and_checks_actions():
    envs = WarehouseVectorEnv(num_envs=2, scenario="dynamic")
    with pytest.raises(ResetNeededError):
        envs.step(np.zeros((2, 1), dtype=int))
    envs.reset(seed=0)
    with pytest.raises(warehouse.ActionError, match="vehicle 0 in env 1"):
        envs.step(np.array([[0], [9]]))


def test_partial_reset_and_render():
    envs = WarehouseVectorEnv(num_envs=3, scenario="dynamic", render_mode="ansi")
    first, _ = envs.reset(seed=0)
    again, _ = envs.reset(seed=100, options={"reset_mask": [False, True, False]})
    assert np.array_equal(first[0], again[0]) and not np.array_equal(first[1], again[1])
    frames = envs.render()
    assert len(frames) == 3 and all(frame.count("0") == 1 for frame in frames)


def test_human_render_prints_every_env_at_reset_and_step(capsys):
    envs = WarehouseVectorEnv(num_envs=2, scenario="dynamic", render_mode="human")
    envs.reset(seed=0)
    envs.step(np.zeros((2, 1), dtype=int))
    assert envs.render() is None
    assert capsys.readouterr().out.count("0") == 6  # each env's vehicle, three times

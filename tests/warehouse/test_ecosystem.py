"""The envs inside the ecosystem's wrappers and loops: gymnasium's episode statistics (single
and vector), SB3's ``Monitor``, a CleanRL-style loop, and ``max_episode_steps``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor

import warehouse
from warehouse import ConfigError


def run_episode(env: gym.Env, seed: int = 0) -> tuple[list[tuple], float]:
    """Every step of one episode of random actions, and its summed reward."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    steps: list[tuple] = []
    while not steps or not (steps[-1][2] or steps[-1][3]):
        steps.append(env.step(env.action_space.sample()))
    return steps, sum(step[1] for step in steps)


def assert_statistics_beside_metrics(info: dict, total: float, length: int) -> None:
    assert info["episode"]["r"] == pytest.approx(total, abs=1e-4)
    assert info["episode"]["l"] == length == info["metrics"]["steps"]
    assert info["metrics"]["return"] == pytest.approx(total, abs=1e-4)
    assert set(info["metrics"]) >= {"completion_rate", "collisions", "collisions_agent"}


def test_record_episode_statistics_writes_beside_the_metrics():
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("warehouse/Dynamic-v0"))
    for seed in range(2):  # its assertion used to fire at the first episode end
        steps, total = run_episode(env, seed)
        assert_statistics_beside_metrics(steps[-1][4], total, len(steps))


def test_sb3_monitor_keeps_the_metrics():
    env = Monitor(gym.make("warehouse/ComplexFixed-v0", reset_on_collision=False, max_steps=30))
    steps, total = run_episode(env)
    info = steps[-1][4]
    assert_statistics_beside_metrics(info, total, 30)
    assert info["metrics"]["collisions"] == sum(
        info["metrics"][f"collisions_{kind}"] for kind in ("obstacle", "wall", "agent")
    )


def test_cleanrl_style_loop_over_the_vector_entry_point():
    num_envs = 4
    envs = gym.make_vec(
        "warehouse/SimpleFixed-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        reset_on_collision=False,
        max_steps=25,
    )
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    obs, _ = envs.reset(seed=1)
    envs.action_space.seed(1)
    returns, ended = np.zeros(num_envs), 0
    for _ in range(60):
        obs, reward, terminated, truncated, infos = envs.step(envs.action_space.sample())
        returns += reward
        if "episode" in infos:  # CleanRL's read of the wrapper's statistics
            done = infos["_episode"]
            assert np.array_equal(done, infos["_metrics"])
            assert np.array_equal(done, terminated | truncated)
            for i in np.flatnonzero(done):
                assert infos["episode"]["r"][i] == pytest.approx(returns[i], abs=1e-4)
                assert infos["episode"]["l"][i] == infos["metrics"]["steps"][i] == 25
                assert infos["metrics"]["return"][i] == pytest.approx(returns[i], abs=1e-4)
            returns[done] = 0.0
            ended += int(done.sum())
    assert ended == 2 * num_envs


def test_max_steps_is_the_step_limit_with_metrics():
    env = gym.make("warehouse/Dynamic-v0", max_steps=7)
    for seed in range(2):
        steps, _ = run_episode(env, seed)
        assert len(steps) == 7 and steps[-1][3] and not steps[-1][2]
        assert steps[-1][4]["metrics"]["steps"] == 7
    assert env.spec.max_episode_steps == env.unwrapped.spec.max_episode_steps == 7


def test_make_max_episode_steps_is_gymnasiums_time_limit_outside_the_env():
    env = gym.make("warehouse/Dynamic-v0", max_episode_steps=7)
    steps, _ = run_episode(env)
    assert len(steps) == 7 and steps[-1][3] and not steps[-1][2]
    assert "metrics" not in steps[-1][4]  # the env's own limit is max_steps (documented)
    assert env.spec.max_episode_steps == 7
    assert env.unwrapped.spec.max_episode_steps == env.unwrapped.config.max_steps == 200


def test_spec_reports_the_step_limit():
    assert gym.make("warehouse/Dynamic-v0").spec.max_episode_steps == 200
    assert gym.make("warehouse/SimpleFixed-v0").spec.max_episode_steps == 100
    assert gym.make("warehouse/ComplexFixed-v0", motion="continuous").spec.max_episode_steps == 600
    assert gym.make("warehouse/Dynamic-v0", max_steps=300).spec.max_episode_steps == 300
    assert gym.make("warehouse/Procedural-v0").spec.max_episode_steps is None
    assert gym.make("warehouse/Procedural-v0", max_steps=50).spec.max_episode_steps == 50
    envs = gym.make_vec("warehouse/Dynamic-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert envs.spec.max_episode_steps == 200


def test_no_time_limit_cuts_a_longer_episode_short():
    env = gym.make("warehouse/SimpleFixed-v0", reset_on_collision=False, max_steps=150)
    steps, _ = run_episode(env)
    assert len(steps) == 150 and steps[-1][4]["metrics"]["steps"] == 150


def test_make_vec_max_episode_steps_is_the_step_limit():
    envs = gym.make_vec(
        "warehouse/Procedural-v0",
        num_envs=3,
        max_episode_steps=5,
        vectorization_mode="vector_entry_point",
        min_size=16,
        max_size=16,
    )
    envs.reset(seed=0)
    for step in range(1, 6):
        *_, truncated, info = envs.step(envs.action_space.sample())
        assert truncated.all() == (step == 5)
    assert info["_metrics"].all() and (info["metrics"]["steps"] == 5).all()
    assert envs.spec.max_episode_steps == 5


def test_max_episode_steps_and_max_steps_must_agree():
    assert warehouse.parallel_env(max_episode_steps=9, max_steps=9).env.config.max_steps == 9
    with pytest.raises(ConfigError, match="one setting"):
        gym.make_vec(
            "warehouse/Dynamic-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            max_episode_steps=7,
            max_steps=9,
        )

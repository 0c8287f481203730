"""The PettingZoo faces agree with the gymnasium faces: ``max_cycles``, ``render_fps``, the
errors of a step before reset, of bad, missing and extra actions, and of unknown reset
options."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test

import warehouse
from warehouse import ActionError, ConfigError, ResetNeededError
from warehouse.env import WarehouseEnv
from warehouse.vector import WarehouseVectorEnv


def test_pettingzoos_max_cycles_test_and_api_tests_with_max_cycles():
    max_cycles_test(warehouse.aec)  # the module offers env, raw_env and parallel_env
    parallel_api_test(warehouse.parallel_env(scenario="complex-fixed", max_cycles=9),
                      num_cycles=30)
    api_test(warehouse.aec_env(scenario="complex-fixed", max_cycles=9), num_cycles=30)


@pytest.mark.parametrize("scenario", ["complex-fixed", "procedural"])
def test_max_cycles_truncates_every_agent_with_the_metrics(scenario):
    env = warehouse.parallel_env(scenario=scenario, max_cycles=6, reset_on_collision=False)
    env.reset(seed=0)
    for cycle in range(1, 7):
        _, _, terminations, truncations, infos = env.step({a: 0 for a in env.agents})
        assert all(truncations.values()) == (cycle == 6) and not any(terminations.values())
    assert env.agents == [] and all(info["metrics"]["steps"] == 6 for info in infos.values())
    turns = warehouse.aec_env(scenario=scenario, max_cycles=6, reset_on_collision=False)
    turns.reset(seed=0)
    acted = 0
    for agent in turns.agent_iter():
        ended = turns.terminations[agent] or turns.truncations[agent]
        turns.step(None if ended else 0)
        acted += not ended
    assert acted == 6 * len(turns.possible_agents)
    with pytest.raises(ConfigError, match="max_cycles=6 and max_steps=7 are one setting"):
        warehouse.parallel_env(max_cycles=6, max_steps=7)


def test_metadata_has_render_fps():
    assert warehouse.parallel_env().metadata["render_fps"] == WarehouseEnv.metadata["render_fps"]
    assert warehouse.aec_env().metadata["render_fps"] == WarehouseEnv.metadata["render_fps"]


@pytest.mark.parametrize("make", [warehouse.aec.env, warehouse.aec.raw_env])
def test_aec_step_before_reset_and_after_the_episode_needs_a_reset(make):
    env = make(scenario="simple-fixed", max_steps=2)
    with pytest.raises(ResetNeededError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for agent in env.agent_iter():
        env.step(None if env.terminations[agent] or env.truncations[agent] else 0)
    with pytest.raises(ResetNeededError, match="episode ended"):
        env.step(0)


@pytest.mark.parametrize("bad", [float("nan"), np.float32("inf"), 2.5, 7, -1, "1", [1, 2],
                                 np.array([3]), None])
def test_aec_actions_are_checked_at_their_turn(bad):
    env = warehouse.aec_env(scenario="complex-fixed")
    env.reset(seed=0)
    env.step(0)  # vehicle_0; the world steps after vehicle_4
    with pytest.raises(ActionError, match="vehicle_1's action must be one of the integers 0..4"):
        env.step(bad)
    for action in (np.int32(1), 2.0, np.uint8(3), 4):  # integers of any type are fine
        env.step(action)


def test_aec_dead_step_takes_none_only():
    env = warehouse.aec_env(scenario="simple-fixed", max_steps=1)
    env.reset(seed=0)
    env.step(0)
    with pytest.raises(ActionError, match="vehicle_0 has ended; step it with None"):
        env.step(1)
    env.step(None)
    assert env.agents == []


def test_parallel_step_names_missing_and_extra_agents():
    env = warehouse.parallel_env(scenario="complex-fixed")
    with pytest.raises(ResetNeededError):
        env.step({})
    env.reset(seed=0)
    every = {agent: 0 for agent in env.agents}
    with pytest.raises(ActionError, match=r"missing \['vehicle_3'\], extra none"):
        env.step({a: 0 for a in env.agents if a != "vehicle_3"})
    with pytest.raises(ActionError, match=r"missing none, extra \['vehicle_9'\]"):
        env.step({**every, "vehicle_9": 1})
    with pytest.raises(ActionError, match="vehicle_2's action"):
        env.step({**every, "vehicle_2": float("nan")})
    with pytest.raises(ActionError, match="a dict of agent -> action"):
        env.step([0] * 5)
    assert env.env.core.steps[0] == 0  # nothing above stepped the world
    env.step(every)


def test_reset_options_are_refused_on_every_face():
    faces = {
        "WarehouseEnv": gym.make("warehouse/Dynamic-v0"),
        "WarehouseVectorEnv": WarehouseVectorEnv(2),
        "WarehouseParallelEnv": warehouse.parallel_env(),
        "WarehouseParallelEnv ": warehouse.aec_env(),
    }
    for name, env in faces.items():
        with pytest.raises(ConfigError, match=f"unknown reset option 'max_step'; {name.strip()}'s"):
            env.reset(seed=0, options={"max_step": 5})
        env.reset(seed=0, options={})
    with pytest.raises(ConfigError, match="reset takes: none"):
        faces["WarehouseEnv"].reset(options={"reset_mask": np.array([True])})
    for env in (faces["WarehouseParallelEnv"], faces["WarehouseParallelEnv "]):
        env.reset(seed=0, options={"options": 1})  # PettingZoo's api tests probe with this

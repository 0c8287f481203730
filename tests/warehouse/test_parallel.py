"""The PettingZoo face."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import warehouse

CASES = [(s, m) for s in warehouse.SCENARIOS for m in warehouse.MOTIONS
         if (s, m) != ("procedural", "continuous")]


@pytest.mark.parametrize(("scenario", "motion"), CASES)
def test_parallel_api(scenario, motion):
    parallel_api_test(warehouse.parallel_env(scenario=scenario, motion=motion), num_cycles=200)


def test_agents_get_their_own_rewards_and_end_together():
    env = warehouse.parallel_env(scenario="complex-fixed", reset_on_collision=False, max_steps=5)
    observations, _ = env.reset(seed=0)
    assert sorted(observations) == [f"vehicle_{i}" for i in range(5)]
    for _ in range(5):
        actions = {agent: 0 for agent in env.agents}
        actions["vehicle_0"] = 4  # west, into a free cell
        _, rewards, terminations, truncations, infos = env.step(actions)
    assert rewards["vehicle_1"] == pytest.approx(-0.1)
    assert all(truncations.values()) and env.agents == []
    assert infos["vehicle_3"]["episode"]["steps"] == 5
    assert np.isclose(infos["vehicle_0"]["vehicle_rewards"].sum(), sum(rewards.values()))

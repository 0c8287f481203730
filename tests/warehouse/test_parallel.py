"""The PettingZoo faces: parallel and AEC, their render modes and the global state."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, render_test

import warehouse
from warehouse import worlds

CASES = [(s, m) for s in warehouse.SCENARIOS for m in warehouse.MOTIONS
         if not (worlds.world(s).fresh_layouts and m == "continuous")]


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
    assert infos["vehicle_3"]["metrics"]["steps"] == 5
    assert np.isclose(infos["vehicle_0"]["vehicle_rewards"].sum(), sum(rewards.values()))


@pytest.mark.parametrize(("scenario", "motion"), CASES)
def test_aec_api(scenario, motion):
    api_test(warehouse.aec.env(scenario=scenario, motion=motion), num_cycles=60)


def test_raw_aec_env_is_the_parallel_env_in_turns():
    assert warehouse.aec_env is warehouse.aec.env
    env = warehouse.aec.raw_env(scenario="complex-fixed", max_steps=2)
    api_test(env, num_cycles=10)
    env.reset(seed=0)
    for _ in range(5):  # the world steps once all five vehicles have acted
        assert env.unwrapped.env.core.steps[0] == 0
        env.step(0)
    assert env.unwrapped.env.core.steps[0] == 1


def test_render_modes_pass_render_test(capsys):
    render_test(functools.partial(warehouse.aec_env, scenario="complex-fixed"))
    assert "0" in capsys.readouterr().out  # human mode printed the ansi picture


@pytest.mark.parametrize(("scenario", "motion"), CASES)
def test_state_has_its_space_shape_and_follows_the_vehicles(scenario, motion):
    env = warehouse.parallel_env(scenario=scenario, motion=motion)
    env.reset(seed=0)
    before = env.state()
    assert before.shape == env.state_space.shape and before.dtype == np.float32
    assert env.state_space.contains(before)
    moved = False
    for action in (1, 2, 3, 4):  # one of N, E, S or W moves vehicle_0 (or, continuous, turns it)
        env.step({agent: action if agent == "vehicle_0" else 0 for agent in env.agents})
        moved = moved or not np.array_equal(env.state(), before)
    assert moved and env.state_space.contains(env.state())


def test_state_layers_and_positions():
    env = warehouse.parallel_env(scenario="complex-fixed")
    env.reset(seed=0)
    core, state = env.env.core, env.state()
    cells = core.rows * core.cols
    blocked, vehicles, cargo = state[: 3 * cells].reshape(3, core.rows, core.cols)
    assert vehicles.sum() == 5 and cargo.sum() == 20 and blocked.sum() > 0
    cols_rows = (core.to_cells(core.cell[0]) + 0.5) / (core.cols, core.rows)
    assert np.allclose(state[3 * cells :].reshape(5, 2), cols_rows)
    col, row = core.to_cells(core.cell[0, 0])
    assert vehicles[row, col] == 1 and blocked[row, col] == 0


def test_procedural_state_has_the_frame_shape():
    env = warehouse.parallel_env(scenario="procedural", min_size=16, max_size=24)
    shapes = set()
    for seed in range(3):
        env.reset(seed=seed)
        shapes.add(tuple(env.env.core.episode_shapes()[0]))
        assert env.state().shape == env.state_space.shape == (3 * 24 * 24 + 2 * 8,)
    assert len(shapes) > 1  # different layouts, one state shape


def test_human_render_is_printed(capsys):
    env = warehouse.parallel_env(scenario="dynamic", render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    assert capsys.readouterr().out.count("0") >= 2  # at reset and at render

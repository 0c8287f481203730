"""The gymnasium environment: API conformance, Table 1 rewards, collisions and errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import warehouse
from warehouse import ActionError, ConfigError, ResetNeededError, worlds
from warehouse.actions import EAST, NORTH, SOUTH, WAIT, WEST
from warehouse.env import WarehouseEnv
from warehouse.layout import Box, Layout


def cell_layout(
    size: tuple[int, int],
    vehicles: list[tuple[int, int]],
    cargo: list[tuple[int, int]],
    blocked: list[tuple[int, int]] = (),
) -> Layout:
    """A 1 m cell layout with unit-box obstacles on the given (col, row) cells."""
    centre = lambda c: (c[0] + 0.5, c[1] + 0.5)  # noqa: E731
    return Layout(
        name="hand-made",
        size=(float(size[0]), float(size[1])),
        obstacles=tuple(Box(center=centre(c), size=(1.0, 1.0)) for c in blocked),
        vehicles=tuple(centre(v) for v in vehicles),
        cargo=tuple(centre(c) for c in cargo),
    )


CASES = [(s, m) for s in warehouse.SCENARIOS for m in warehouse.MOTIONS
         if not (worlds.world(s).fresh_layouts and m == "continuous")]
"""Every scenario in every motion model it runs (generated worlds are lattice-only)."""
CORRIDOR = cell_layout((5, 3), vehicles=[(1, 1)], cargo=[(3, 1), (4, 2)], blocked=[(2, 0)])


def play(env: WarehouseEnv, actions: list) -> list[tuple]:
    env.reset(seed=0)
    return [env.step(np.atleast_1d(a)) for a in actions]


@pytest.mark.parametrize(("scenario", "motion"), CASES)
def test_check_env_on_every_scenario(scenario, motion):
    env = gym.make(warehouse.ENV_IDS[scenario], motion=motion).unwrapped
    check_env(env, skip_render_check=False)


def test_procedural_worlds_refuse_the_continuous_model_clearly():
    with pytest.raises(ConfigError, match="lattice motion model only"):
        gym.make("warehouse/Procedural-v0", motion="continuous")


@pytest.mark.parametrize("motion", ["lattice", "continuous"])
def test_check_env_on_a_custom_layout(motion):
    env = gym.make(warehouse.CUSTOM_ENV_ID, layout=CORRIDOR, render_mode="rgb_array",
                   motion=motion)
    check_env(env.unwrapped)


def test_table1_rewards_step_by_step():
    env = WarehouseEnv(scenario=None, layout=CORRIDOR)
    steps = play(env, [WAIT, NORTH, NORTH, EAST, SOUTH, EAST, EAST, SOUTH, EAST])
    rewards = [round(s[1], 6) for s in steps]
    assert rewards == [-0.1, -0.1, -15.1, -15.1, 0.5, 0.5, 30.5, 0.5, 60.5]
    wall, obstacle, pick, last = steps[2][4], steps[3][4], steps[6][4], steps[8][4]
    assert wall["reward_terms"]["wall"][0] == -15.0 and wall["positions"].tolist() == [[1, 0]]
    assert obstacle["reward_terms"]["obstacle"][0] == -15.0
    assert obstacle["positions"].tolist() == [[1, 0]]
    assert pick["reward_terms"]["pick"][0] == 30.0 and pick["cargo_left"] == 1
    assert last["reward_terms"]["complete"][0] == 30.0 and last["cargo_left"] == 0
    assert steps[8][2] is True and not any(s[2] for s in steps[:8])
    episode = last["metrics"]
    assert episode["completion_rate"] == 1.0 and episode["steps"] == 9
    assert episode["collisions"] == 2
    assert episode["collisions_wall"] == 1 and episode["collisions_obstacle"] == 1
    assert episode["collisions_agent"] == 0
    assert episode["return"] == pytest.approx(sum(rewards))


def test_reward_terms_sum_to_vehicle_rewards_and_reward_is_their_mean():
    env = gym.make("warehouse/ComplexFixed-v0", reset_on_collision=False)
    env.reset(seed=3)
    for _ in range(50):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total = sum(info["reward_terms"].values())
        assert np.allclose(total, info["vehicle_rewards"])
        assert reward == pytest.approx(info["vehicle_rewards"].mean())
        if terminated or truncated:
            break


def test_swap_and_vertex_conflicts_cost_both_vehicles_and_both_stay():
    layout = cell_layout((4, 2), vehicles=[(0, 0), (1, 0)], cargo=[(3, 1)])
    env = WarehouseEnv(scenario=None, layout=layout)
    ((_, reward, *_, info),) = play(env, [[EAST, WEST]])
    assert info["positions"].tolist() == [[0, 0], [1, 0]]
    assert info["reward_terms"]["agent"].tolist() == [-30.0, -30.0]
    assert reward == pytest.approx(-30.1)

    layout = cell_layout((4, 2), vehicles=[(0, 0), (2, 0)], cargo=[(3, 1)])
    env = WarehouseEnv(scenario=None, layout=layout)
    ((*_, info),) = play(env, [[EAST, WEST]])
    assert info["positions"].tolist() == [[0, 0], [2, 0]]
    assert info["reward_terms"]["agent"].tolist() == [-30.0, -30.0]


def test_blocked_vehicle_cascades_into_the_one_behind_it():
    layout = cell_layout((4, 2), vehicles=[(0, 0), (1, 0)], cargo=[(3, 1)])
    env = WarehouseEnv(scenario=None, layout=layout)
    ((*_, info),) = play(env, [[EAST, NORTH]])
    assert info["positions"].tolist() == [[0, 0], [1, 0]]
    assert info["reward_terms"]["agent"].tolist() == [-30.0, -30.0]
    assert info["reward_terms"]["wall"].tolist() == [0.0, -15.0]


def test_following_a_vehicle_is_not_a_collision():
    layout = cell_layout((4, 2), vehicles=[(0, 0), (1, 0)], cargo=[(3, 1)])
    env = WarehouseEnv(scenario=None, layout=layout)
    ((*_, info),) = play(env, [[EAST, EAST]])
    assert info["positions"].tolist() == [[1, 0], [2, 0]]
    assert not info["reward_terms"]["agent"].any()


def test_reset_on_collision_terminates_and_max_steps_truncates():
    env = WarehouseEnv(scenario=None, layout=CORRIDOR, reset_on_collision=True)
    ((_, _, terminated, truncated, info),) = play(env, [NORTH])
    assert not terminated  # a free move
    _, _, terminated, truncated, info = env.step([NORTH])
    assert terminated and not truncated and info["metrics"]["collisions_wall"] == 1
    env = WarehouseEnv(scenario=None, layout=CORRIDOR, max_steps=3)
    results = play(env, [WAIT, WAIT, WAIT])
    assert [r[3] for r in results] == [False, False, True]
    assert results[-1][4]["metrics"]["completion_rate"] == 0.0


def test_potential_shaping_and_distance_modes():
    env = WarehouseEnv(scenario=None, layout=CORRIDOR, rewards={"shaping": "potential"})
    ((_, _, _, _, info),) = play(env, [EAST])
    assert info["reward_terms"]["closer"][0] == pytest.approx(0.6 * (2 - 0.99 * 1))
    wall_between = cell_layout((5, 3), vehicles=[(1, 1)], cargo=[(3, 1)], blocked=[(2, 0), (2, 1)])
    geodesic = WarehouseEnv(scenario=None, layout=wall_between)
    manhattan = WarehouseEnv(scenario=None, layout=wall_between, rewards={"distance": "manhattan"})
    assert play(geodesic, [SOUTH])[0][1] == pytest.approx(0.5)
    assert play(manhattan, [SOUTH])[0][1] == pytest.approx(-0.1)


def test_observation_layout():
    env = WarehouseEnv(scenario=None, layout=CORRIDOR)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (1, 3 * 49 + 4 * 3 + 3) and obs.dtype == np.float32
    row = obs[0]
    blocked = row[:49].reshape(7, 7)
    assert blocked[:2].all() and blocked[:, :2].all()
    assert blocked[2, 2:].tolist() == [0, 0, 1, 0, 0]
    assert not row[49:98].any()
    cargo = row[98:147].reshape(7, 7)
    assert cargo[3, 5] == 1 and cargo[4, 6] == 1 and cargo.sum() == 2
    nearest = row[147:159].reshape(3, 4)
    assert nearest[0].tolist() == pytest.approx([2 / 5, 0.0, 2 / 8, 1.0])
    assert nearest[1].tolist() == pytest.approx([3 / 5, 1 / 3, 4 / 8, 1.0])
    assert nearest[2].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert row[-3:].tolist() == pytest.approx([1 / 4, 1 / 2, 1.0])


def test_same_seed_same_trajectory_and_seeds_differ():
    def rollout(seed: int) -> tuple[np.ndarray, list[float]]:
        env = gym.make("warehouse/Dynamic-v0")
        first, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        rewards = [env.step(env.action_space.sample())[1] for _ in range(100)]
        return first, rewards

    a, b, c = rollout(5), rollout(5), rollout(6)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0], c[0])


def test_dynamic_positions_are_redrawn_every_reset():
    env = gym.make("warehouse/Dynamic-v0")
    env.reset(seed=0)
    starts = {tuple(env.reset()[1]["positions"][0]) for _ in range(20)}
    assert len(starts) > 10


def test_bad_actions_and_missing_resets_raise_clear_errors():
    env = WarehouseEnv(scenario="complex-fixed")
    with pytest.raises(ResetNeededError, match="reset"):
        env.step(np.zeros(5, dtype=int))
    env.reset(seed=0)
    with pytest.raises(ActionError, match="vehicle 2"):
        env.step(np.array([0, 0, 7, 0, 0]))
    with pytest.raises(ActionError, match=r"shape \(5,\)"):
        env.step(np.zeros(3, dtype=int))
    env = WarehouseEnv(scenario=None, layout=CORRIDOR, max_steps=1)
    env.reset(seed=0)
    env.step([WAIT])
    with pytest.raises(ResetNeededError):
        env.step([WAIT])


def test_bad_options_raise_config_errors():
    with pytest.raises(ConfigError, match="layout="):
        gym.make(warehouse.CUSTOM_ENV_ID)
    with pytest.raises(ConfigError, match="unknown env option 'speed'"):
        WarehouseEnv(speed=3)
    with pytest.raises(ConfigError, match="unknown scenario"):
        WarehouseEnv(scenario="maze")
    with pytest.raises(ConfigError, match="unknown reward key"):
        WarehouseEnv(rewards={"bonus": 1})
    with pytest.raises(ConfigError, match="render_mode"):
        WarehouseEnv(render_mode="window")


def test_render_modes():
    env = WarehouseEnv(scenario=None, layout=CORRIDOR, render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (3 * 16, 5 * 16, 3) and image.dtype == np.uint8
    assert tuple(image[8, 2 * 16 + 8]) == (70, 70, 80)  # the obstacle cell
    assert tuple(image[16 + 8, 16 + 8]) == (40, 170, 80)  # the vehicle
    text = WarehouseEnv(scenario=None, layout=CORRIDOR, render_mode="ansi")
    text.reset(seed=0)
    assert text.render() == "..#..\n.0.c.\n....c\n"


def test_a_layout_object_is_validated_too():
    bad = cell_layout((4, 2), vehicles=[(0, 0)], cargo=[(1, 0)], blocked=[(1, 0)])
    with pytest.raises(warehouse.LayoutError, match=r"cargo\[0\].*inside an obstacle"):
        WarehouseEnv(scenario=None, layout=bad)

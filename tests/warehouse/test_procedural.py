"""Counts, zones and generated worlds on the batched engine."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import warehouse
from warehouse import ConfigError, LayoutError
from warehouse.distances import bfs_distances
from warehouse.draws import draw_cells
from warehouse.env import WarehouseEnv
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Box, Layout
from warehouse.sources import SPLIT_SEEDS
from warehouse.vector import WarehouseVectorEnv

MAPS = Path(__file__).resolve().parents[3] / "shared" / "data" / "mapf-benchmark"


def zoned_layout() -> Layout:
    """10 x 6 cells: a rack row, starts in the south two rows, cargo beside the rack."""
    return Layout(
        name="zoned",
        size=(10.0, 6.0),
        obstacles=(Box(center=(5.0, 2.5), size=(6.0, 1.0)),),
        start_zone=tuple(sorted((c, r) for r in (4, 5) for c in range(10))),
        cargo_zone=tuple(sorted((c, r) for r in (1, 3) for c in range(2, 8))),
    )


def test_draws_stay_in_their_zones_and_are_distinct():
    env = WarehouseEnv(scenario=None, layout=zoned_layout(), n_vehicles=5, n_cargo=7,
                       randomize=True)
    starts, cargo_zone = set(zoned_layout().start_zone), set(zoned_layout().cargo_zone)
    for seed in range(40):
        env.reset(seed=seed)
        core = env.core
        vehicles = {tuple(c) for c in core.to_cells(core.cell[0])}
        cargo = {tuple(c) for c in core.to_cells(core.cargo_cell[0])}
        assert len(vehicles) == 5 and len(cargo) == 7 and not vehicles & cargo
        assert vehicles <= starts and cargo <= cargo_zone


def test_a_draw_never_starves_the_cargo_of_cells():
    # starts {a, b}, cargo {a}: a vehicle on a would leave no cargo cell
    starts, cargo = np.array([10, 11]), np.array([10])
    for seed in range(30):
        vehicles, drawn = draw_cells(np.random.default_rng(seed), starts, cargo, 1, 1, False)
        assert vehicles.tolist() == [11] and drawn.tolist() == [10]


def test_counts_need_randomize_and_room():
    with pytest.raises(ConfigError, match="randomize=True"):
        WarehouseEnv(scenario=None, layout=zoned_layout(), n_vehicles=3, n_cargo=3)
    with pytest.raises(LayoutError, match="start_zone .* 20 drawable cells .* n_vehicles=21"):
        WarehouseEnv(scenario=None, layout=zoned_layout(), n_vehicles=21, n_cargo=3,
                     randomize=True)
    with pytest.raises(ConfigError, match="n_vehicles must be >= 1"):
        WarehouseEnv(scenario=None, layout=zoned_layout(), n_vehicles=0, randomize=True)


def test_counts_work_on_every_face():
    vector = gym.make_vec("warehouse/Custom-v0", num_envs=4,
                          vectorization_mode="vector_entry_point", layout=zoned_layout(),
                          n_vehicles=3, n_cargo=4, randomize=True)
    obs, _ = vector.reset(seed=0)
    assert obs.shape == (4, 3, 162)
    agents = warehouse.parallel_env(scenario=None, layout=zoned_layout(), n_vehicles=3,
                                    n_cargo=4, randomize=True)
    observations, _ = agents.reset(seed=0)
    assert sorted(observations) == ["vehicle_0", "vehicle_1", "vehicle_2"]


def test_a_large_map_keeps_per_episode_distance_fields_not_all_pairs():
    env = WarehouseVectorEnv(num_envs=2, scenario=None,
                             layout=MAPS / "warehouse-10-20-10-2-1.map", n_vehicles=16,
                             n_cargo=32, randomize=True)
    env.reset(seed=3)
    core = env.core
    assert core.per_env_fields
    assert core.table.nbytes == 2 * 32 * core.cells_per_env * 2  # B x k x cells int16
    free = occupancy_grid(env.layout) == FREE
    cargo = core.to_cells(core.cargo_cell[1])
    truth = bfs_distances(free, cargo)
    vehicles = core.to_cells(core.cell[1])
    expected = truth[:, vehicles[:, 1], vehicles[:, 0]].T
    np.testing.assert_array_equal(core.distances(np.array([1]))[0], expected)


def test_procedural_worlds_replay_from_a_seed_and_differ_between_seeds():
    def names(seed: int) -> list[str]:
        env = WarehouseEnv(scenario="procedural", n_vehicles=2, n_cargo=3, max_size=20)
        out = [env.reset(seed=seed) and env.layout.name]
        for _ in range(3):
            out.append(env.reset()[1] and env.layout.name)
        return out

    first = names(5)
    assert first == names(5)
    assert first != names(6)
    assert len(set(first)) == len(first)  # a fresh layout every episode


def test_procedural_envs_hold_different_layouts_and_render_their_own():
    env = WarehouseVectorEnv(num_envs=6, scenario="procedural", min_size=16, max_size=30,
                             render_mode="rgb_array")
    env.reset(seed=0)
    shapes = {env.core.shape_of(i) for i in range(6)}
    assert len(shapes) > 1
    single = WarehouseEnv(scenario="procedural", min_size=16, max_size=30,
                          render_mode="rgb_array")
    single.reset(seed=2)
    rows, cols = single.core.shape_of(0)
    assert single.render().shape == (rows * 16, cols * 16, 3)
    text = WarehouseEnv(scenario="procedural", render_mode="ansi")
    text.reset(seed=2)
    lines = text.render().splitlines()
    assert (len(lines), len(lines[0])) == text.core.shape_of(0)
    assert sum(line.count(d) for line in lines for d in "01234567") == 8


def test_training_and_evaluation_layouts_are_disjoint_by_construction():
    def seeds(split: str) -> set[int]:
        env = WarehouseVectorEnv(num_envs=8, scenario="procedural", split=split)
        env.reset(seed=0)
        return {int(key[0]) for key in env.core.layout_keys}

    train, evaluation = seeds("train"), seeds("eval")
    assert all(s < SPLIT_SEEDS["eval"] for s in train)
    assert all(s >= SPLIT_SEEDS["eval"] for s in evaluation)


def test_procedural_step_limit_follows_the_layout():
    env = WarehouseVectorEnv(num_envs=5, scenario="procedural", steps_per_cell=2.0)
    env.reset(seed=1)
    expected = 2 * env.core.shapes.sum(axis=1)
    np.testing.assert_array_equal(env.core.max_steps, expected)
    fixed = WarehouseVectorEnv(num_envs=2, scenario="procedural", max_steps=37)
    fixed.reset(seed=1)
    assert (fixed.core.max_steps == 37).all()


def test_a_procedural_snapshot_restores_the_worlds_exactly():
    rng = np.random.default_rng(0)
    env = WarehouseVectorEnv(num_envs=3, scenario="procedural", max_size=20)
    env.reset(seed=5)
    for _ in range(60):
        env.step(rng.integers(0, 5, size=(3, 8)))
    snapshot = env.snapshot()
    actions = rng.integers(0, 5, size=(200, 3, 8))
    expected = [env.step(a)[:2] for a in actions]
    other = WarehouseVectorEnv(num_envs=3, scenario="procedural", max_size=20)
    other.reset(seed=99)
    other.restore(snapshot)
    for a, (obs, reward) in zip(actions, expected, strict=True):
        got_obs, got_reward = other.step(a)[:2]
        np.testing.assert_array_equal(got_obs, obs)
        np.testing.assert_array_equal(got_reward, reward)


def test_bad_world_parameters_are_clear_errors():
    with pytest.raises(ConfigError, match="min_size <= max_size"):
        WarehouseEnv(scenario="procedural", min_size=30, max_size=20)
    with pytest.raises(ConfigError, match="drop layout="):
        WarehouseEnv(scenario="procedural", layout=zoned_layout())

"""Planner guidance in the observation: the shortest-path moves to each nearest cargo."""

from __future__ import annotations

import numpy as np
import pytest

from warehouse import ConfigError
from warehouse.observe import observation_size
from warehouse.spec import EnvSpec

WORLDS = [
    ("dynamic", {}, "lattice"),
    ("complex-fixed", {}, "lattice"),
    ("dynamic", {}, "continuous"),
    ("procedural", {"n_vehicles": 4, "n_cargo": 6, "min_size": 12, "max_size": 20}, "lattice"),
]


def pair(scenario, options, motion, num_envs=3):
    plain = EnvSpec(scenario, motion=motion, options={**options, "guidance": False})
    plain = plain.make_vec(num_envs)
    guided = EnvSpec(scenario, motion=motion, options={**options, "guidance": True})
    return plain, guided.make_vec(num_envs)


def guide_block(envs, obs):
    """``(B, n, m, 4)`` guidance flags of an observation."""
    config = envs.config
    start = observation_size(config.obs_radius, config.nearest_cargo)
    m = config.nearest_cargo
    return obs[..., start : start + 4 * m].reshape(*obs.shape[:2], m, 4)


@pytest.mark.parametrize(("scenario", "options", "motion"), WORLDS)
def test_guidance_appends_to_the_unchanged_observation(scenario, options, motion):
    plain, guided = pair(scenario, options, motion)
    a, _ = plain.reset(seed=4)
    b, _ = guided.reset(seed=4)
    m = guided.config.nearest_cargo
    assert b.shape[-1] == a.shape[-1] + 4 * m
    base = observation_size(plain.config.obs_radius, m)
    rng = np.random.default_rng(0)
    for _ in range(30):
        assert np.array_equal(a[..., :base], b[..., :base])
        assert np.array_equal(a[..., base:], b[..., base + 4 * m :])  # a motion model's extras
        assert set(np.unique(b[..., base : base + 4 * m])) <= {0.0, 1.0}
        actions = rng.integers(0, 5, size=(plain.num_envs, plain.n_vehicles))
        a, *_ = plain.step(actions)
        b, *_ = guided.step(actions)


@pytest.mark.parametrize(("scenario", "options"), [(s, o) for s, o, m in WORLDS if m == "lattice"])
def test_flagged_moves_are_exactly_the_moves_one_step_closer(scenario, options):
    _, envs = pair(scenario, options, "lattice")
    obs, _ = envs.reset(seed=2)
    core = envs.core
    rng = np.random.default_rng(1)
    for _ in range(20):
        flags = guide_block(envs, obs)
        near, present = core.near_idx, core.near_dist < 30000
        rows = np.take_along_axis(core.cargo_row[:, None, :], near, axis=2)
        for move in range(1, 5):
            cell = core.cell + core.moves[move]
            here = core.table[rows * core.cells_per_env + core.cell[:, :, None]]
            there = core.table[rows * core.cells_per_env + cell[:, :, None]]
            expected = (there == here - 1) & present
            assert np.array_equal(flags[..., move - 1].astype(bool), expected)
        obs, *_ = envs.step(rng.integers(0, 5, size=(envs.num_envs, envs.n_vehicles)))


def test_following_the_guidance_collects_every_cargo():
    _, envs = pair("dynamic", {}, "lattice", num_envs=4)
    obs, _ = envs.reset(seed=0)
    completed = np.zeros(4, dtype=bool)
    for _ in range(200):
        flags = guide_block(envs, obs)[:, :, 0]
        actions = np.where(flags.any(-1), flags.argmax(-1) + 1, 0)
        obs, _, terminated, _, info = envs.step(actions)
        if "_metrics" in info:
            completed |= info["_metrics"] & (info["metrics"]["completion_rate"] == 1.0)
    assert completed.all()


def test_guidance_is_on_by_default_for_generated_layouts_only():
    assert EnvSpec("procedural").make_vec(1).single_observation_space.shape == (8, 174)
    for scenario in ("dynamic", "simple-fixed", "complex-fixed"):
        assert EnvSpec(scenario).make_vec(1).single_observation_space.shape[-1] == 162


def test_guidance_needs_geodesic_distances():
    options = {"guidance": True, "rewards": {"distance": "manhattan"}}
    with pytest.raises(ConfigError, match="geodesic"):
        EnvSpec("dynamic", options=options).make_vec(1)

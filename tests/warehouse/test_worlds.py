"""The world-source and layout-family registries: worlds and families registered from a test
are envs, specs, gymnasium ids and CLI subcommands, and the built-ins are read from them."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal, get_args

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import warehouse
from warehouse import ConfigError, EnvSpec, Layout
from warehouse.__main__ import main
from warehouse.config import EnvConfig
from warehouse.generate import families, generate_world
from warehouse.generate.families import LayoutFamily, register_family, unregister_family
from warehouse.layout import Box
from warehouse.sources import FixedLayout, GeneratedWorlds, WorldParams
from warehouse.vector import WarehouseVectorEnv
from warehouse.worlds import SCENARIOS, ScenarioName, World, register, unregister, world, worlds

TINY = Layout(
    name="tiny",
    size=(4.0, 3.0),
    obstacles=(Box(center=(1.5, 1.5), size=(1.0, 1.0)),),
    vehicles=((0.5, 0.5), (3.5, 2.5)),
    cargo=((2.5, 0.5), (0.5, 2.5), (3.5, 0.5)),
)
"""Four cells by three, one obstacle, two vehicles, three cargoes."""


@pytest.fixture
def tiny_world() -> Iterator[World]:
    entry = register(World("tiny", FixedLayout(TINY), "test/Tiny-v0",
                           EnvConfig(reset_on_collision=True, max_steps=12), budget=5_000))
    yield entry
    unregister("tiny")


@pytest.fixture
def small_random() -> Iterator[World]:
    source = GeneratedWorlds(WorldParams(family="random", min_size=12, max_size=14))
    entry = register(World("small-random", source, "test/SmallRandom-v0",
                           EnvConfig(randomize=True, n_vehicles=2, n_cargo=3),
                           budget=7_000, held_out={"split": "eval"}))
    yield entry
    unregister("small-random")


def random_steps(env: gym.vector.VectorEnv, steps: int) -> dict:
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(steps):
        *_, info = env.step(env.action_space.sample())
    return info


def test_a_registered_fixed_world_is_a_scenario_everywhere(tiny_world):
    env = gym.make("test/Tiny-v0")
    check_env(env.unwrapped)
    assert env.unwrapped.layout is TINY and env.unwrapped.config.max_steps == 12
    spec = EnvSpec("tiny", options={"n_vehicles": 1, "randomize": True})
    assert spec.env_id == "test/Tiny-v0" and spec.world.budget == 5_000
    vec = spec.make_vec(3)
    assert vec.n_vehicles == 1
    info = random_steps(vec, 12)  # every episode ends by the world's step limit or earlier
    assert "metrics" in info
    again = gym.make(spec.env_id, **spec.gym_make_kwargs()).unwrapped
    assert again.config == spec.resolve()[1]


def test_a_registered_generated_world_draws_its_own_layouts(small_random):
    envs = gym.make_vec("test/SmallRandom-v0", num_envs=4,
                        vectorization_mode="vector_entry_point")
    random_steps(envs, 5)
    shapes = envs.unwrapped.core.episode_shapes()
    assert ((shapes >= 12) & (shapes <= 14)).all()
    assert all(envs.unwrapped.core.layout_of(i).name.startswith("random-") for i in range(4))
    spec = EnvSpec("small-random", options={"max_size": 13})
    assert spec.held_out.options == {"max_size": 13, "split": "eval"}
    assert spec.layout_hash() != EnvSpec("small-random").layout_hash()
    assert EnvSpec("small-random").layout_hash() != EnvSpec("procedural").layout_hash()
    with pytest.raises(ConfigError, match="no single layout"):
        spec.resolve()


def test_unregistering_removes_the_name_and_the_id():
    register(World("gone", FixedLayout(TINY), "test/Gone-v0"))
    unregister("gone")
    with pytest.raises(ConfigError, match="unknown scenario 'gone'"):
        EnvSpec("gone")
    assert "test/Gone-v0" not in gym.registry
    with pytest.raises(ConfigError, match="built in"):
        unregister("dynamic")


def test_names_and_ids_cannot_be_taken_twice(tiny_world):
    with pytest.raises(ConfigError, match="is registered"):
        register(World("tiny", FixedLayout(TINY), "test/Other-v0"))
    with pytest.raises(ConfigError, match="is taken"):
        register(World("other", FixedLayout(TINY), "warehouse/Dynamic-v0"))
    with pytest.raises(ConfigError, match="held_out option 'splt'"):
        World("bad", GeneratedWorlds(), "test/Bad-v0", held_out={"splt": "eval"})


def test_scenario_choices_and_ids_come_from_the_registry():
    names = tuple(w.name for w in worlds())
    assert SCENARIOS == names == get_args(ScenarioName) == warehouse.SCENARIOS
    for entry in worlds():
        assert gym.registry[entry.env_id].kwargs == {"scenario": entry.name}
        assert EnvSpec(entry.name).env_id == warehouse.ENV_IDS[entry.name] == entry.env_id
    assert gym.registry[warehouse.CUSTOM_ENV_ID].kwargs == {"scenario": None}
    assert tuple(w.name for w in worlds() if w.paper) == warehouse.PAPER_SCENARIOS
    with pytest.raises(ConfigError, match=", ".join(names)):
        EnvSpec("nowhere")


def test_default_budgets_and_held_out_splits_are_entries():
    budgets = {w.name: w.budget for w in worlds()}
    assert budgets == {"dynamic": 1_000_000, "simple-fixed": 200_000,
                       "complex-fixed": 3_000_000, "procedural": 500_000,
                       "lifelong": 500_000}
    assert world(None).budget == 1_000_000 and world(None).env_id == warehouse.CUSTOM_ENV_ID
    assert [w.name for w in worlds() if w.held_out] == ["procedural", "lifelong"]
    assert EnvSpec("dynamic").held_out == EnvSpec("dynamic")


def test_options_a_world_accepts_follow_its_source():
    assert {"min_size", "split"} <= world("procedural").option_names
    assert "min_size" not in world("dynamic").option_names
    with pytest.raises(ConfigError, match="unknown env option 'min_size'"):
        EnvSpec("dynamic", options={"min_size": 20})


@dataclass(frozen=True)
class StripesParams:
    """Rows of wall every third row, each with one gap."""

    family: Literal["stripes"] = field(default="stripes", init=False)
    width: int = 12
    height: int = 12


def stripes_grid(rng: np.random.Generator, params: StripesParams):
    blocked = np.zeros((params.height, params.width), dtype=bool)
    for row in range(2, params.height - 1, 3):
        blocked[row] = True
        blocked[row, rng.integers(0, params.width)] = False
    return blocked, ~blocked, ~blocked


@pytest.fixture
def stripes() -> Iterator[LayoutFamily]:
    entry = register_family(LayoutFamily("stripes", StripesParams, stripes_grid))
    yield entry
    unregister_family("stripes")


def test_a_registered_family_generates_and_is_a_cli_subcommand(stripes, tmp_path, capsys):
    layout = generate_world(3, StripesParams(width=13)).layout
    assert layout.name == "stripes-13x12-s3" and layout.obstacles
    with pytest.raises(SystemExit):
        main(["generate", "--help"])
    assert "{racks,random,stripes}" in capsys.readouterr().out
    assert main(["generate", "stripes", "--width", "14", "--out", str(tmp_path / "s.yaml")]) == 0
    assert warehouse.load_layout(tmp_path / "s.yaml").shape == (12, 14)
    env = WarehouseVectorEnv(num_envs=2, scenario="procedural", family="stripes", min_size=12,
                             max_size=12, n_vehicles=2, n_cargo=2)
    random_steps(env, 3)
    assert env.core.layout_of(0).name.startswith("stripes-12x12")


def test_families_are_the_registry():
    assert [f.name for f in families()] == ["racks", "random"]
    with pytest.raises(ConfigError, match="unknown layout family 'mazes'; choose one of "
                                          "racks, random"):
        WorldParams(family="mazes")
    with pytest.raises(ConfigError, match="needs the fields"):
        LayoutFamily("bare", EnvConfig, stripes_grid)

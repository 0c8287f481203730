"""The registry of world sources: scenario name -> :class:`World`.

Every place that takes a scenario name (``WarehouseEnv(scenario=...)``, ``EnvSpec``, the
gymnasium ids, ``--scenario`` choices, default training budgets, held-out evaluation) reads
this table, so adding a world is one :func:`register` call: it makes the name valid
everywhere and registers its gymnasium id.

=================== =========================== =========== =================================
name                source                      budget      notes
=================== =========================== =========== =================================
``dynamic``         ``layouts/dynamic.yaml``    1,000,000   positions drawn at every reset
``simple-fixed``    ``layouts/simple-fixed``    200,000     fixed; reset on collision
``complex-fixed``   ``layouts/complex-fixed``   3,000,000   fixed; reset on collision
``procedural``      :class:`GeneratedWorlds`    500,000     held out: ``split="eval"``
(custom layout)     ``layout=`` (Custom-v0)     1,000,000   :func:`world` of None
=================== =========================== =========== =================================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from gymnasium.envs.registration import register as gym_register
from gymnasium.envs.registration import registry as gym_registry

from warehouse.config import CONTINUOUS_STEPS_FACTOR, EnvConfig
from warehouse.core import WarehouseCore
from warehouse.errors import ConfigError
from warehouse.layout import Layout
from warehouse.sources import (
    FixedLayout,
    GeneratedWorlds,
    LayoutArg,
    LifelongWorlds,
    WorldSource,
)

__all__ = ["BUILTIN", "CUSTOM", "CUSTOM_ENV_ID", "SCENARIOS", "ScenarioName",
           "World", "register", "unregister", "world", "worlds"]

CUSTOM_ENV_ID = "warehouse/Custom-v0"
"""The registered id of a user's layout (``layout=<Layout or path>``)."""
_ENV_OPTIONS = frozenset(f.name for f in fields(EnvConfig))


@dataclass(frozen=True)
class World:
    """A world source under a scenario name, with what an env of it defaults to.

    Attributes:
        name: the scenario name (``scenario=``, ``--scenario``, ``EnvSpec.scenario``).
        source: where its layouts come from (:class:`FixedLayout`, :class:`GeneratedWorlds`).
        env_id: its gymnasium id (``gym.make(env_id)``).
        defaults: the env options it sets; an env's keywords override them.
        budget: default training budget in env steps (``sdrl.train`` without
            ``--total-steps``).
        held_out: options that turn its env into its evaluation worlds (``{"split":
            "eval"}`` for generated ones); empty: the env is its own.
        paper: one of the paper's scenarios (Section 3).
        summary: one line for listings.
    """

    name: str
    source: WorldSource
    env_id: str
    defaults: EnvConfig = field(default_factory=EnvConfig)
    budget: int = 1_000_000
    held_out: Mapping[str, Any] = field(default_factory=dict)
    paper: bool = False
    summary: str = ""

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise ConfigError(f"a world needs a non-empty name, got {self.name!r}")
        if not isinstance(self.budget, int) or self.budget < 1:
            raise ConfigError(f"world {self.name!r}: budget must be >= 1 env steps, "
                              f"got {self.budget!r}")
        unknown = sorted(set(self.held_out) - self.option_names)
        if unknown:
            raise ConfigError(f"world {self.name!r}: held_out option {unknown[0]!r} is not one "
                              f"of its options ({', '.join(sorted(self.option_names))})")

    @property
    def source_options(self) -> frozenset[str]:
        """The keywords of the source's own options dataclass (e.g. ``min_size``)."""
        kind = self.source.options
        return frozenset(f.name for f in fields(kind)) if kind is not None else frozenset()

    @property
    def option_names(self) -> frozenset[str]:
        """Every keyword an env of this world accepts (besides ``render_mode``)."""
        return _ENV_OPTIONS | self.source_options

    @property
    def fresh_layouts(self) -> bool:
        """A fresh layout every episode (vehicles and cargo always drawn from its zones)."""
        return self.source.fresh_layouts

    def config(self, options: Mapping[str, Any]) -> EnvConfig:
        """The env options of keywords ``options`` (the source's own keywords left out).

        A continuous env's default step limit is ``CONTINUOUS_STEPS_FACTOR`` times the world's.
        """
        env = {k: v for k, v in options.items() if k not in self.source_options}
        base = self.defaults
        if env.get("motion") == "continuous" and "max_steps" not in env:
            base = replace(base, max_steps=base.max_steps * CONTINUOUS_STEPS_FACTOR)
        return base.with_options(**env)

    def resolve(self, layout: LayoutArg, options: Mapping[str, Any]) -> tuple[Layout, EnvConfig]:
        """The layout (``layout`` or the world's own) and the options an env runs with."""
        return self.source.layout(layout), self.config(options)

    def make_core(self, layout: LayoutArg, options: Mapping[str, Any],
                  num_envs: int) -> WarehouseCore:
        """The engine of ``num_envs`` envs with keywords ``options``."""
        return self.source.make_core(self.config(options), layout, options, num_envs)


def _packaged(name: str) -> Path:
    return Path(str(resources.files("warehouse") / "layouts" / f"{name}.yaml"))


_WORLDS: dict[str, World] = {}
CUSTOM = World("custom", FixedLayout(), CUSTOM_ENV_ID,
               summary="a user's layout file or Layout (layout=)")
"""The world of an env given ``layout=`` and no scenario (:func:`world` of None)."""
BUILTIN = (
    World("dynamic", FixedLayout(_packaged("dynamic")), "warehouse/Dynamic-v0",
          EnvConfig(randomize=True, reset_on_collision=False, max_steps=200), 1_000_000,
          paper=True, summary="1 vehicle, 10 cargoes, positions drawn at every reset"),
    World("simple-fixed", FixedLayout(_packaged("simple-fixed")), "warehouse/SimpleFixed-v0",
          EnvConfig(randomize=False, reset_on_collision=True, max_steps=100), 200_000,
          paper=True, summary="1 vehicle, 4 cargoes, fixed; reset on collision"),
    World("complex-fixed", FixedLayout(_packaged("complex-fixed")), "warehouse/ComplexFixed-v0",
          EnvConfig(randomize=False, reset_on_collision=True, max_steps=200), 3_000_000,
          paper=True, summary="5 vehicles, 20 cargoes, fixed; reset on collision"),
    # Guidance on: measured to speed up learning on unseen layouts (docs/training.md).
    World("procedural", GeneratedWorlds(), "warehouse/Procedural-v0",
          EnvConfig(randomize=True, reset_on_collision=False, n_vehicles=8, n_cargo=24,
                    guidance=True), 500_000, held_out={"split": "eval"},
          summary="a fresh generated layout every episode"),
    World("lifelong", LifelongWorlds(), "warehouse/Lifelong-v0",
          EnvConfig(randomize=True, reset_on_collision=False, n_vehicles=8, n_cargo=8,
                    guidance=True, task="lifelong"), 500_000, held_out={"split": "eval"},
          summary="never-ending pickup-and-drop tasks; generated layouts, or layout="),
)
"""The worlds that ship with the package."""


def _register_id(env_id: str, scenario: str | None) -> None:
    if env_id not in gym_registry:
        gym_register(id=env_id, entry_point="warehouse.env:WarehouseEnv",
                     vector_entry_point="warehouse.vector:WarehouseVectorEnv",
                     kwargs={"scenario": scenario})


def register(entry: World) -> World:
    """Add a world: its name becomes a scenario everywhere and its gymnasium id is registered.

    Raises:
        ConfigError: the name or the env id is taken.
    """
    if entry.name in _WORLDS:
        raise ConfigError(f"world {entry.name!r} is registered; unregister it first")
    taken = {w.env_id for w in (*_WORLDS.values(), CUSTOM)}
    if entry.env_id in taken or (entry.env_id in gym_registry
                                 and gym_registry[entry.env_id].kwargs != {"scenario": entry.name}):
        raise ConfigError(f"gymnasium id {entry.env_id!r} is taken; give the world another")
    _WORLDS[entry.name] = entry
    _register_id(entry.env_id, entry.name)
    return entry


def unregister(name: str) -> None:
    """Remove a world added with :func:`register`, and its gymnasium id (built-ins stay)."""
    if any(w.name == name for w in BUILTIN):
        raise ConfigError(f"world {name!r} is built in and cannot be removed")
    entry = world(name)
    del _WORLDS[name]
    gym_registry.pop(entry.env_id, None)


def world(name: str | None) -> World:
    """The world of scenario ``name``; None: a custom layout's (:data:`CUSTOM`).

    Raises:
        ConfigError: no world has that name.
    """
    if name is None:
        return CUSTOM
    if name not in _WORLDS:
        raise ConfigError(f"unknown scenario {name!r}; choose one of {', '.join(_WORLDS)}")
    return _WORLDS[name]


def worlds() -> tuple[World, ...]:
    """Every registered world, built-ins first."""
    return tuple(_WORLDS.values())


for _entry in BUILTIN:
    register(_entry)
_register_id(CUSTOM_ENV_ID, None)

SCENARIOS: tuple[str, ...] = tuple(_WORLDS)
"""Names of the built-in scenarios."""
if TYPE_CHECKING:
    ScenarioName = str
else:
    ScenarioName = Literal[SCENARIOS]
"""A scenario name: at run time the ``Literal`` of the built-in names (command-line choices);
any registered name is accepted where a name is checked (:func:`world`)."""

"""The warehouse world of the SDRL paper: layouts, FCL geometry and fast RL environments.

Importing the package registers the gymnasium id of every world of :mod:`warehouse.worlds`:
``warehouse/Dynamic-v0``, ``warehouse/SimpleFixed-v0``, ``warehouse/ComplexFixed-v0``,
``warehouse/Procedural-v0`` (generated layouts) and ``warehouse/Custom-v0``
(``layout=<Layout or path>``), each with the batched engine as its vector entry point;
:func:`warehouse.worlds.register` adds a world and its id.
"""

from __future__ import annotations

from warehouse.aec import env as aec_env
from warehouse.errors import (
    ActionError,
    ConfigError,
    LayoutError,
    ResetNeededError,
    StateError,
    WarehouseError,
)
from warehouse.extras import VERSION as __version__  # noqa: F401 (not in __all__)
from warehouse.generate import RackParams, RandomParams, generate_layout, generate_world
from warehouse.layout import Box, Layout
from warehouse.loaders import load_layout, load_movingai_map
from warehouse.parallel import parallel_env
from warehouse.rewards import RewardConfig
from warehouse.scenarios import (
    MOTIONS,
    PAPER_SCENARIOS,
    SCENARIOS,
    EnvConfig,
    Motion,
    PaperScenario,
    ScenarioName,
    get_scenario,
)
from warehouse.single import SingleVehicle
from warehouse.spec import CUSTOM_ENV_ID, ENV_IDS, EnvSpec
from warehouse.worlds import World
from warehouse.writers import save_layout

__all__ = [
    "CUSTOM_ENV_ID",
    "ENV_IDS",
    "SCENARIOS",
    "ActionError",
    "Box",
    "ConfigError",
    "EnvConfig",
    "EnvSpec",
    "Layout",
    "LayoutError",
    "MOTIONS",
    "Motion",
    "PAPER_SCENARIOS",
    "PaperScenario",
    "RackParams",
    "RandomParams",
    "ResetNeededError",
    "ScenarioName",
    "SingleVehicle",
    "RewardConfig",
    "StateError",
    "WarehouseError",
    "World",
    "aec_env",
    "generate_layout",
    "generate_world",
    "get_scenario",
    "load_layout",
    "load_movingai_map",
    "parallel_env",
    "save_layout",
]

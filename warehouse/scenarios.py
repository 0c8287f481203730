"""The paper's three scenarios (Section 3): worlds of the registry with a layout file each.

========================== ======== ========= ======= ============ ==================== =========
scenario                   world    vehicles  cargo   obstacles    positions            max_steps
========================== ======== ========= ======= ============ ==================== =========
``dynamic``                12 x 12  1         10      2            random every reset   200
``simple-fixed``           10 x 10  1         4       4            fixed                100
``complex-fixed``          20 x 14  5         20      6 racks + 2  fixed                200
========================== ======== ========= ======= ============ ==================== =========

With ``motion="continuous"`` the step limits are three times these
(``CONTINUOUS_STEPS_FACTOR``) unless ``max_steps`` is given. ``dynamic`` penalises collisions
and goes on; the fixed scenarios end the episode (``terminated``) on any collision. All end
on completion, and are truncated at ``max_steps``.
The layouts live in ``warehouse/layouts/*.yaml`` and load through the same validating loader
as user files, so every cargo is reachable. Their options, gymnasium ids and budgets are
entries of :mod:`warehouse.worlds`; this module names them and reads them from there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from warehouse.config import (
    CONTINUOUS_STEPS_FACTOR,
    MAX_NEAREST_CARGO,
    MAX_OBS_RADIUS,
    MAX_STEPS,
    MOTIONS,
    EnvConfig,
    Motion,
)
from warehouse.layout import Layout
from warehouse.worlds import SCENARIOS, ScenarioName, world, worlds

__all__ = ["CONTINUOUS_STEPS_FACTOR", "MAX_NEAREST_CARGO", "MAX_OBS_RADIUS", "MAX_STEPS",
           "MOTIONS", "PAPER_SCENARIOS", "SCENARIOS", "EnvConfig", "Motion", "PaperScenario",
           "Scenario", "ScenarioName", "builtin_layout", "get_scenario",
           "scenario_options"]

PAPER_SCENARIOS: tuple[str, ...] = tuple(w.name for w in worlds() if w.paper)
"""The paper's scenarios, in the registry's order."""
if TYPE_CHECKING:
    PaperScenario = str
else:
    PaperScenario = Literal[PAPER_SCENARIOS]
"""A paper scenario's name (a ``Literal`` at run time, for command-line choices)."""


@dataclass(frozen=True)
class Scenario:
    """A named layout together with its environment options."""

    name: str
    layout: Layout
    config: EnvConfig


def scenario_options(name: ScenarioName) -> EnvConfig:
    """The env options a registered scenario sets."""
    return world(name).defaults


def builtin_layout(name: ScenarioName) -> Layout:
    """The layout of a scenario with one layout (the paper's three; loaded once)."""
    return world(name).source.layout()


def get_scenario(name: PaperScenario) -> Scenario:
    """The paper's scenario ``name`` (``dynamic``, ``simple-fixed`` or ``complex-fixed``)."""
    return Scenario(name=name, layout=builtin_layout(name), config=world(name).defaults)

"""The paper's three scenarios (Section 3) and the environment options they set.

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
as user files, so every cargo is reachable.
"""

from __future__ import annotations

import reprlib
from dataclasses import dataclass, field, fields, replace
from functools import cache
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any, Literal, get_args

from warehouse.errors import ConfigError
from warehouse.geometry import MAX_CELLS, MAX_LENGTH
from warehouse.layout import Layout
from warehouse.loaders import load_layout
from warehouse.rewards import RewardConfig
from warehouse.validate import check_option, validate_layout

PaperScenario = Literal["dynamic", "simple-fixed", "complex-fixed"]
"""The paper's scenarios (Section 3), each a layout file with its options."""
ScenarioName = Literal["dynamic", "simple-fixed", "complex-fixed", "procedural"]
"""The built-in scenarios: the paper's three, and ``procedural`` (a fresh generated layout
every episode, :mod:`warehouse.worlds`)."""
Motion = Literal["lattice", "continuous"]
"""The motion models (DESIGN: planner outputs are executable in both)."""
MOTIONS: tuple[Motion, ...] = get_args(Motion)
CONTINUOUS_STEPS_FACTOR = 3
"""A continuous episode's default step limit is the scenario's times this: half-cell drives
and turns need about three actions per lattice move."""
MAX_STEPS = 1_000_000_000
"""Largest ``max_steps``: a billion steps is days of simulation, and the counters stay far
from overflowing."""
MAX_OBS_RADIUS = 32
"""Largest ``obs_radius``: a 65 x 65 window is 12,675 values per vehicle, and every env's
grid is padded by the radius."""
MAX_NEAREST_CARGO = 256
"""Largest ``nearest_cargo`` (4 observation values each)."""


@dataclass(frozen=True)
class EnvConfig:
    """Options of a warehouse environment (the scenario sets defaults, kwargs override)."""

    randomize: bool = False
    """Draw new vehicle and cargo cells (distinct, free, connected) at every reset."""
    reset_on_collision: bool = False
    """End the episode (terminated) as soon as any vehicle collides."""
    max_steps: int = 200
    """Truncate the episode after this many steps (1 to 10^9)."""
    rewards: RewardConfig = field(default_factory=RewardConfig)
    """The external reward table and shaping rule."""
    obs_radius: int = 3
    """Radius of the egocentric window: it spans (2 r + 1) x (2 r + 1) cells (1 to 32)."""
    nearest_cargo: int = 3
    """Number of nearest uncollected cargoes described in the observation vector (1 to
    256)."""
    guidance: bool = False
    """Append, for each of the nearest cargoes, which of the four moves start a shortest
    path to it (read from the geodesic distance fields; :mod:`warehouse.observe`)."""
    n_vehicles: int | None = None
    """Vehicles per episode, drawn from the layout's start zone (needs ``randomize``); None:
    the layout's own vehicles."""
    n_cargo: int | None = None
    """Cargoes per episode, drawn from the layout's cargo zone (needs ``randomize``); None:
    the layout's own cargo."""
    motion: Motion = "lattice"
    """``lattice`` (wait or move one cell N/E/S/W) or ``continuous`` (unicycle poses)."""
    linear_step: float = 0.5
    """Continuous model: metres driven by one forward or backward action (positive, at most
    10,000)."""
    angular_step_deg: float = 45.0
    """Continuous model: degrees turned by one turn action, in (0, 180]."""
    pick_radius: float = 0.4
    """Continuous model: a cargo is picked when a vehicle centre comes this close (metres)."""

    def __post_init__(self) -> None:
        check_option("max_steps", self.max_steps, 1, MAX_STEPS, integer=True)
        check_option("obs_radius", self.obs_radius, 1, MAX_OBS_RADIUS, integer=True,
                     note=" (the window holds 3 (2 r + 1)^2 values)")
        check_option("nearest_cargo", self.nearest_cargo, 1, MAX_NEAREST_CARGO, integer=True)
        for name in ("n_vehicles", "n_cargo"):
            count = getattr(self, name)
            if count is not None:
                check_option(name, count, 1, MAX_CELLS, integer=True,
                             note=" (or None for the layout's)")
        if self.motion not in MOTIONS:
            raise ConfigError(f"motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}")
        check_option("linear_step", self.linear_step, 0.0, MAX_LENGTH, above=True, note=" metres")
        check_option("angular_step_deg", self.angular_step_deg, 0.0, 180.0, above=True)
        check_option("pick_radius", self.pick_radius, 0.0, MAX_LENGTH, above=True, note=" metres")
        if not isinstance(self.rewards, RewardConfig):
            raise ConfigError("rewards must be a RewardConfig (or a dict of its fields)")

    def with_options(self, **options: Any) -> EnvConfig:
        """A copy with the given fields replaced; a dict for ``rewards`` is converted."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ConfigError(
                f"unknown env option '{unknown[0]}'; allowed: {', '.join(sorted(known))}"
            )
        if isinstance(options.get("rewards"), dict):
            options["rewards"] = RewardConfig.from_dict(options["rewards"])
        return replace(self, **options)


@dataclass(frozen=True)
class Scenario:
    """A named layout together with its environment options."""

    name: PaperScenario
    layout: Layout
    config: EnvConfig


_OPTIONS: dict[ScenarioName, EnvConfig] = {
    "dynamic": EnvConfig(randomize=True, reset_on_collision=False, max_steps=200),
    "simple-fixed": EnvConfig(randomize=False, reset_on_collision=True, max_steps=100),
    "complex-fixed": EnvConfig(randomize=False, reset_on_collision=True, max_steps=200),
    # Guidance on: measured to speed up learning on unseen layouts (docs/training.md).
    "procedural": EnvConfig(randomize=True, reset_on_collision=False, n_vehicles=8,
                            n_cargo=24, guidance=True),
}
SCENARIOS: tuple[ScenarioName, ...] = get_args(ScenarioName)
"""Names of the built-in scenarios."""
PAPER_SCENARIOS: tuple[PaperScenario, ...] = get_args(PaperScenario)
"""The scenarios with a layout file of their own."""


def scenario_options(name: ScenarioName) -> EnvConfig:
    """The env options a built-in scenario sets."""
    if name not in _OPTIONS:
        raise ConfigError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return _OPTIONS[name]


@cache
def builtin_layout(name: PaperScenario) -> Layout:
    """The layout of one of the paper's scenarios."""
    if name not in PAPER_SCENARIOS:
        raise ConfigError(f"scenario {name!r} has no layout file; choose one of "
                          f"{', '.join(PAPER_SCENARIOS)}")
    with resources.as_file(resources.files("warehouse") / "layouts" / f"{name}.yaml") as path:
        return load_layout(Path(path))


def get_scenario(name: PaperScenario) -> Scenario:
    """The paper's scenario ``name`` (``dynamic``, ``simple-fixed`` or ``complex-fixed``)."""
    return Scenario(name=name, layout=builtin_layout(name), config=_OPTIONS[name])


def resolve(
    scenario: ScenarioName | None, layout: Layout | str | Path | None, options: dict[str, Any]
) -> tuple[Layout, EnvConfig]:
    """The layout and options of an env: a scenario, a layout, or a scenario's options on a layout.

    Args:
        scenario: a built-in scenario name, or None for a custom layout.
        layout: a :class:`Layout` or a path to a layout file; replaces the scenario's layout.
        options: :class:`EnvConfig` fields overriding the defaults.
    """
    if layout is None and scenario is None:
        raise ConfigError("a custom warehouse needs layout=<Layout or path to a layout file>")
    if scenario == "procedural":
        raise ConfigError("procedural worlds have no single layout: make the env with "
                          "scenario='procedural' (warehouse/Procedural-v0) instead")
    base = scenario_options(scenario) if scenario is not None else EnvConfig()
    if layout is None:
        chosen = builtin_layout(scenario)  # type: ignore[arg-type]
    elif isinstance(layout, Layout):
        validate_layout(layout)
        chosen = layout
    elif isinstance(layout, str | PathLike):
        chosen = load_layout(layout)
    else:
        raise ConfigError(
            "layout must be a Layout or the path of a layout file (.yaml, .yml, .json or .map), "
            f"got {type(layout).__name__} {reprlib.repr(layout)}"
        )
    if options.get("motion") == "continuous" and "max_steps" not in options:
        base = replace(base, max_steps=base.max_steps * CONTINUOUS_STEPS_FACTOR)
    return chosen, base.with_options(**options)

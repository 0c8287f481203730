"""The identity of an environment: which world, which motion model, which options.

An :class:`EnvSpec` is built once (by a CLI, a config or a dataset's metadata) and handed
whole to everything that makes or describes the env: the training vector env, the expert
generator and its cache key, the Minari dataset's metadata (and back), evaluation and
replay. It round-trips through JSON (:meth:`EnvSpec.to_dict` / :meth:`EnvSpec.from_dict`),
and :meth:`EnvSpec.gym_make_kwargs` gives the registered id's keywords, so
``gym.make(spec.env_id, **spec.gym_make_kwargs())`` is the same env.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from warehouse.env import WarehouseEnv
from warehouse.errors import ConfigError
from warehouse.layout import Layout
from warehouse.scenarios import MOTIONS, SCENARIOS, EnvConfig, Motion, ScenarioName, resolve
from warehouse.vector import DEFAULT_NUM_ENVS, WarehouseVectorEnv
from warehouse.worlds import GENERATOR_VERSION, WORLD_KEYS

ENV_IDS: dict[ScenarioName, str] = {
    "dynamic": "warehouse/Dynamic-v0",
    "simple-fixed": "warehouse/SimpleFixed-v0",
    "complex-fixed": "warehouse/ComplexFixed-v0",
    "procedural": "warehouse/Procedural-v0",
}
"""The registered gymnasium id of each built-in scenario."""
CUSTOM_ENV_ID = "warehouse/Custom-v0"
"""The registered id of a user's layout (``layout=<Layout or path>``)."""
_OPTION_NAMES = frozenset(f.name for f in fields(EnvConfig)) - {"motion"}
_PROCEDURAL_OPTION_NAMES = _OPTION_NAMES | WORLD_KEYS


@dataclass(frozen=True)
class EnvSpec:
    """A warehouse env: a scenario, or a layout file with a scenario's or the default options.

    Attributes:
        scenario: a built-in scenario; with ``layout`` its options apply to that layout.
        layout: path to a layout file (YAML, JSON or MovingAI map); None for the scenario's.
        motion: the motion model.
        options: further :class:`~warehouse.scenarios.EnvConfig` fields (JSON values:
            ``rewards`` as a dict), e.g. ``{"max_steps": 300}`` or ``{"n_vehicles": 32,
            "n_cargo": 64, "randomize": True}``; for ``procedural`` also the
            :class:`~warehouse.worlds.WorldParams` fields (``min_size``, ``split``, ...).
    """

    scenario: ScenarioName | None = "dynamic"
    layout: str | None = None
    motion: Motion = "lattice"
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scenario is None and self.layout is None:
            raise ConfigError("an env spec needs a scenario or a layout file")
        if self.scenario is not None and self.scenario not in SCENARIOS:
            raise ConfigError(
                f"unknown scenario {self.scenario!r}; choose one of {', '.join(SCENARIOS)}"
            )
        if self.motion not in MOTIONS:
            raise ConfigError(f"unknown motion {self.motion!r}; choose one of {', '.join(MOTIONS)}")
        if isinstance(self.layout, Path):
            object.__setattr__(self, "layout", str(self.layout))
        allowed = _PROCEDURAL_OPTION_NAMES if self.scenario == "procedural" else _OPTION_NAMES
        unknown = sorted(set(self.options) - allowed)
        if unknown:
            raise ConfigError(
                f"unknown env option {unknown[0]!r} (motion is a field of its own); allowed: "
                f"{', '.join(sorted(allowed))}"
            )
        object.__setattr__(self, "options", dict(self.options))

    @classmethod
    def of(
        cls, scenario: ScenarioName | None, layout: str | Path | None, motion: Motion = "lattice",
        options: Mapping[str, Any] | None = None,
    ) -> EnvSpec:
        """The env of a command line's ``--scenario`` / ``--layout`` pair: the layout file
        if given, else the scenario (default ``dynamic``)."""
        if layout is not None:
            return cls(scenario=None, layout=str(layout), motion=motion, options=options or {})
        return cls(scenario=scenario or "dynamic", motion=motion, options=options or {})

    @property
    def held_out(self) -> EnvSpec:
        """The env to evaluate a policy trained on this one: for ``procedural``, the same
        worlds from the evaluation split of layout seeds (never a training layout); any
        other env is its own."""
        if self.scenario != "procedural" or self.layout is not None:
            return self
        return replace(self, options={**self.options, "split": "eval"})

    @property
    def name(self) -> str:
        """The scenario name, or the layout file's stem."""
        return Path(self.layout).stem if self.layout is not None else str(self.scenario)

    @property
    def env_id(self) -> str:
        """The registered gymnasium id this env is made from."""
        if self.layout is None and self.scenario is not None:
            return ENV_IDS[self.scenario]
        return CUSTOM_ENV_ID

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`WarehouseEnv` / :class:`WarehouseVectorEnv`."""
        return {"scenario": self.scenario, "layout": self.layout, "motion": self.motion,
                **self.options}

    def gym_make_kwargs(self) -> dict[str, Any]:
        """Keywords of ``gym.make(self.env_id, ...)`` (the id fixes the scenario)."""
        kwargs = self.env_kwargs()
        if self.env_id != CUSTOM_ENV_ID or kwargs["scenario"] is None:
            del kwargs["scenario"]
        if kwargs["layout"] is None:
            del kwargs["layout"]
        if kwargs["motion"] == "lattice":
            del kwargs["motion"]
        return kwargs

    def make(self, render_mode: str | None = None) -> WarehouseEnv:
        """The single env."""
        return WarehouseEnv(render_mode=render_mode, **self.env_kwargs())

    def make_vec(
        self, num_envs: int = DEFAULT_NUM_ENVS, render_mode: str | None = None
    ) -> WarehouseVectorEnv:
        """The batched vector env of ``num_envs`` copies."""
        return WarehouseVectorEnv(num_envs=num_envs, render_mode=render_mode,
                                  **self.env_kwargs())

    def resolve(self) -> tuple[Layout, EnvConfig]:
        """The layout (validated) and the options the env runs with."""
        return resolve(self.scenario, self.layout, {"motion": self.motion, **self.options})

    def layout_hash(self) -> str:
        """SHA-256 (16 hex digits) of the layout's content: sizes, obstacles, cargo, starts,
        zones; for procedural worlds, of the generator's version and parameters."""
        if self.scenario == "procedural":
            world = {k: v for k, v in self.options.items() if k in WORLD_KEYS}
            text = json.dumps({"generator": GENERATOR_VERSION, **world}, sort_keys=True)
            return hashlib.sha256(text.encode()).hexdigest()[:16]
        layout, _ = self.resolve()
        content = (layout.size, layout.cell_size, layout.vehicle_radius, layout.obstacles,
                   layout.cargo, layout.vehicles, layout.wall_thickness, layout.start_zone,
                   layout.cargo_zone)
        return hashlib.sha256(repr(content).encode()).hexdigest()[:16]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (:meth:`from_dict` rebuilds the spec)."""
        return {"scenario": self.scenario, "layout": self.layout, "motion": self.motion,
                "options": dict(self.options)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EnvSpec:
        """The spec of a :meth:`to_dict` dict; unknown keys are a :class:`ConfigError`."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"unknown env spec key {unknown[0]!r}; allowed: "
                              f"{', '.join(sorted(known))}")
        return cls(**values)

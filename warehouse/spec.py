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
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from warehouse.config import MOTIONS, EnvConfig, Motion
from warehouse.env import WarehouseEnv
from warehouse.errors import ConfigError
from warehouse.layout import Layout
from warehouse.vector import DEFAULT_NUM_ENVS, WarehouseVectorEnv
from warehouse.worlds import BUILTIN, CUSTOM_ENV_ID, ScenarioName, World, world

ENV_IDS: dict[str, str] = {w.name: w.env_id for w in BUILTIN}
"""The registered gymnasium id of each built-in scenario (``world(name).env_id`` for any)."""


@dataclass(frozen=True)
class EnvSpec:
    """A warehouse env: a scenario, or a layout file with a scenario's or the default options.

    Attributes:
        scenario: a built-in scenario; with ``layout`` its options apply to that layout.
        layout: path to a layout file (YAML, JSON or MovingAI map); None for the scenario's.
        motion: the motion model.
        options: further :class:`~warehouse.scenarios.EnvConfig` fields (JSON values:
            ``rewards`` as a dict), e.g. ``{"max_steps": 300}`` or ``{"n_vehicles": 32,
            "n_cargo": 64, "randomize": True}``; and the scenario's source options (for
            ``procedural`` the :class:`~warehouse.sources.WorldParams` fields: ``min_size``,
            ``split``, ...).
    """

    scenario: ScenarioName | None = "dynamic"
    layout: str | None = None
    motion: Motion = "lattice"
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scenario is None and self.layout is None:
            raise ConfigError("an env spec needs a scenario or a layout file")
        entry = world(self.scenario)  # an unknown scenario fails here
        if self.motion not in MOTIONS:
            raise ConfigError(f"unknown motion {self.motion!r}; choose one of {', '.join(MOTIONS)}")
        if isinstance(self.layout, Path):
            object.__setattr__(self, "layout", str(self.layout))
        allowed = entry.option_names - {"motion"}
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
    def world(self) -> World:
        """The registry entry of the scenario (a layout file alone: the custom world)."""
        return world(self.scenario)

    @property
    def held_out(self) -> EnvSpec:
        """The env to evaluate a policy trained on this one: the world's held-out options
        applied (for ``procedural``, the evaluation split of layout seeds, never a training
        layout); an env without them, or of a layout file, is its own."""
        if self.layout is not None or not self.world.held_out:
            return self
        return replace(self, options={**self.options, **self.world.held_out})

    @property
    def name(self) -> str:
        """The scenario name, or the layout file's stem."""
        return Path(self.layout).stem if self.layout is not None else str(self.scenario)

    @property
    def task(self) -> str:
        """The env's ``EnvConfig.task`` (its world's default unless the options set one)."""
        return self.world.config({"motion": self.motion, **self.options}).task

    @property
    def env_id(self) -> str:
        """The registered gymnasium id this env is made from."""
        return self.world.env_id if self.layout is None else CUSTOM_ENV_ID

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
        return self.world.resolve(self.layout, {"motion": self.motion, **self.options})

    def layout_hash(self) -> str:
        """SHA-256 (16 hex digits) of the layout's content: sizes, obstacles, cargo, starts,
        zones; for generated worlds, of the generator's version and parameters."""
        text = self.world.source.content(self.layout, self.options)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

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

"""World sources: where a registered world's episodes get their layouts.

Two kinds, both behind the registry (:mod:`warehouse.worlds`):

- :class:`FixedLayout`: one layout for every episode (a layout file, a :class:`Layout`, or
  the env's ``layout=``); the paper's scenarios and users' layouts.
- :class:`GeneratedWorlds`: a fresh layout from :mod:`warehouse.generate` at every episode;
  ``procedural``. The env's own generator draws each layout's size (``min_size`` to
  ``max_size`` cells a side) and its generator seed, so a reset seed replays the same worlds.

**Training and evaluation layouts are disjoint by construction**: with ``split="train"``
(the default) layout seeds are drawn from ``[0, 2**31)``, with ``split="eval"`` from
``[2**31, 2**32)``; a policy trained on the default split never sees an evaluation layout,
whatever the env seeds.
"""

from __future__ import annotations

import json
import reprlib
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from os import PathLike
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from warehouse.config import EnvConfig
from warehouse.continuous import ContinuousCore
from warehouse.core import WarehouseCore
from warehouse.errors import ConfigError
from warehouse.generate import GeneratorParams, family, generate_world
from warehouse.layout import Layout
from warehouse.lifelong import LifelongCore, ProceduralLifelongCore
from warehouse.loaders import load_layout
from warehouse.mapf import MapfCore
from warehouse.procedural import ProceduralCore, SourcedLayout
from warehouse.validate import validate_layout

Split = Literal["train", "eval"]
GENERATOR_VERSION = "1"
"""Bumped whenever :mod:`warehouse.generate` makes other layouts from the same seeds."""
SPLIT_SEEDS: dict[Split, int] = {"train": 0, "eval": 2**31}
"""First layout seed of each split; each split spans ``2**31`` seeds."""
LayoutArg = Layout | str | PathLike[str] | None
"""An env's ``layout=``: a layout, the path of a layout file, or None (the world's own)."""


class WorldSource(ABC):
    """Where a world's layouts come from; the engine is made from it."""

    options: ClassVar[type[Any] | None] = None
    """The dataclass of the source's own env keywords (None: only :class:`EnvConfig`'s)."""
    fresh_layouts: ClassVar[bool] = False
    """A fresh layout every episode (its vehicles and cargo always drawn from its zones)."""

    @abstractmethod
    def layout(self, given: LayoutArg = None) -> Layout:
        """The one layout of every episode; ``given`` replaces the source's own.

        Raises:
            ConfigError: the source has no single layout.
        """

    @abstractmethod
    def make_core(self, config: EnvConfig, given: LayoutArg, options: Mapping[str, Any],
                  num_envs: int) -> WarehouseCore:
        """The engine of ``num_envs`` envs with ``config`` (``options``: the env's keywords)."""

    @abstractmethod
    def content(self, given: LayoutArg, options: Mapping[str, Any]) -> str:
        """Text that changes whenever the layouts do (hashed into cache keys)."""


def open_layout(layout: LayoutArg) -> Layout:
    """``layout`` validated, or loaded from its file.

    Raises:
        ConfigError: ``layout`` is neither a :class:`Layout` nor a path.
        LayoutError: the layout or file is bad.
    """
    if isinstance(layout, Layout):
        validate_layout(layout)
        return layout
    if isinstance(layout, str | PathLike):
        return load_layout(Path(layout))
    raise ConfigError(
        "layout must be a Layout or the path of a layout file (.yaml, .yml, .json or .map), "
        f"got {type(layout).__name__} {reprlib.repr(layout)}"
    )


@dataclass(frozen=True)
class FixedLayout(WorldSource):
    """One layout for every episode: its vehicles and cargo, or drawn with ``randomize``.

    Attributes:
        default: the world's layout (a :class:`Layout` or a layout file); None: the env must
            be given ``layout=`` (``warehouse/Custom-v0``).
    """

    default: LayoutArg = None

    @cached_property
    def _own(self) -> Layout:  # loaded once: every env of the world shares it
        if self.default is None:
            raise ConfigError("a custom warehouse needs layout=<Layout or path to a layout file>")
        return open_layout(self.default)

    def layout(self, given: LayoutArg = None) -> Layout:
        return self._own if given is None else open_layout(given)

    def make_core(self, config: EnvConfig, given: LayoutArg, options: Mapping[str, Any],
                  num_envs: int) -> WarehouseCore:
        engine: type[WarehouseCore] = WarehouseCore
        if config.motion == "continuous":
            engine = ContinuousCore
        engine = {"lifelong": LifelongCore, "mapf": MapfCore}.get(config.task, engine)
        return engine(self.layout(given), config, num_envs)

    def content(self, given: LayoutArg, options: Mapping[str, Any]) -> str:
        layout = self.layout(given)
        fields = (layout.size, layout.cell_size, layout.vehicle_radius, layout.obstacles,
                  layout.cargo, layout.vehicles, layout.wall_thickness, layout.start_zone,
                  layout.cargo_zone)
        # a drop zone joins the key only where there is one, so older keys stay as they were
        return repr(fields if layout.drop_zone is None else (*fields, layout.drop_zone))


@dataclass(frozen=True)
class WorldParams:
    """The generated worlds of a :class:`GeneratedWorlds` env (its own keywords)."""

    family: str = "racks"
    """Generator family (:mod:`warehouse.generate.families`): ``racks`` (rack-and-aisle
    warehouses), ``random`` (POGEMA-style random obstacles), or a registered one."""
    min_size: int = 16
    """Smallest side of a layout, cells."""
    max_size: int = 32
    """Largest side of a layout, cells (also the engine's frame)."""
    split: Split = "train"
    """Layout seeds of training (``[0, 2**31)``) or evaluation (``[2**31, 2**32)``)."""
    steps_per_cell: float = 4.0
    """Step limit per episode: this times ``rows + cols`` of its layout (unless the env's
    ``max_steps`` is given)."""
    generator: tuple[tuple[str, Any], ...] = ()
    """Further parameters of the family's generator, as ``(name, value)`` pairs (e.g.
    ``(("aisle_width", 2),)``); the size is drawn per layout."""

    def __post_init__(self) -> None:
        if not 12 <= self.min_size <= self.max_size <= 256:
            raise ConfigError(f"need 12 <= min_size <= max_size <= 256, got {self.min_size} "
                              f"and {self.max_size}")
        if self.split not in SPLIT_SEEDS:
            raise ConfigError(f"split must be 'train' or 'eval', got {self.split!r}")
        if self.steps_per_cell <= 0:
            raise ConfigError(f"steps_per_cell must be > 0, got {self.steps_per_cell}")
        pairs = self.generator.items() if isinstance(self.generator, dict) else self.generator
        object.__setattr__(self, "generator", tuple(sorted(tuple(p) for p in pairs)))
        self.params(self.min_size, self.min_size)  # bad family or parameters fail here

    def params(self, rows: int, cols: int) -> GeneratorParams:
        """The generator parameters of a ``rows x cols`` layout."""
        params: GeneratorParams = family(self.family).params(width=cols, height=rows,
                                                             **dict(self.generator))
        return params


WORLD_KEYS = frozenset(f.name for f in fields(WorldParams))
"""The env keywords that describe generated worlds (the rest are :class:`EnvConfig` fields)."""


class GeneratedSource:
    """A :class:`~warehouse.procedural.LayoutSource` over :func:`warehouse.generate`.

    Args:
        world: the worlds' parameters.
        max_steps: a fixed step limit for every episode (None: from the layout's size).
    """

    def __init__(self, world: WorldParams, max_steps: int | None = None):
        self.world, self.fixed_steps = world, max_steps

    @property
    def max_shape(self) -> tuple[int, int]:
        return self.world.max_size, self.world.max_size

    def __call__(self, rng: np.random.Generator) -> SourcedLayout:
        low, high = self.world.min_size, self.world.max_size + 1
        rows, cols = int(rng.integers(low, high)), int(rng.integers(low, high))
        seed = SPLIT_SEEDS[self.world.split] + int(rng.integers(0, 2**31))
        return self.build((seed, rows, cols))

    def build(self, key: tuple[int, ...]) -> SourcedLayout:
        """The layout of a ``(seed, rows, cols)`` key (what a snapshot stores)."""
        seed, rows, cols = key
        world = generate_world(seed, self.world.params(rows, cols))
        steps = self.fixed_steps or max(1, round(self.world.steps_per_cell * (rows + cols)))
        return SourcedLayout(
            layout=world.layout, grid=world.grid, key=(seed, rows, cols), max_steps=steps,
            starts=np.argwhere(world.start_mask)[:, ::-1].astype(np.int64),
            cargo=np.argwhere(world.cargo_mask)[:, ::-1].astype(np.int64),
        )


@dataclass(frozen=True)
class GeneratedWorlds(WorldSource):
    """A fresh generated layout every episode (lattice motion only).

    Attributes:
        world: the worlds' parameters before the env's keywords (:class:`WorldParams`
            fields, e.g. ``min_size=``) replace them.
    """

    options: ClassVar[type[Any] | None] = WorldParams
    fresh_layouts: ClassVar[bool] = True
    world: WorldParams = field(default_factory=WorldParams)

    def params(self, options: Mapping[str, Any]) -> WorldParams:
        """The worlds of an env with keywords ``options``."""
        return replace(self.world, **{k: v for k, v in options.items() if k in WORLD_KEYS})

    def layout(self, given: LayoutArg = None) -> Layout:
        raise ConfigError("generated worlds have no single layout: make the env (gym.make, "
                          "EnvSpec.make or WarehouseEnv) instead")

    def make_core(self, config: EnvConfig, given: LayoutArg, options: Mapping[str, Any],
                  num_envs: int) -> WarehouseCore:
        if given is not None:
            raise ConfigError("procedural worlds generate their layouts; drop layout=")
        source = GeneratedSource(self.params(options), options.get("max_steps"))
        if config.task == "mapf":
            raise ConfigError("task='mapf' runs on a layout with a start and goal per vehicle "
                              "(layout=, e.g. warehouse/Custom-v0); generated worlds have none")
        engine = ProceduralLifelongCore if config.task == "lifelong" else ProceduralCore
        return engine(source, config, num_envs)

    def content(self, given: LayoutArg, options: Mapping[str, Any]) -> str:
        usual = WorldParams()
        own = {f.name: getattr(self.world, f.name) for f in fields(WorldParams)
               if getattr(self.world, f.name) != getattr(usual, f.name)}
        given_world = {k: v for k, v in options.items() if k in WORLD_KEYS}
        return json.dumps({"generator": GENERATOR_VERSION, **own, **given_world}, sort_keys=True)


@dataclass(frozen=True)
class LifelongWorlds(GeneratedWorlds):
    """The lifelong world (``warehouse/Lifelong-v0``): generated layouts, one per episode, or
    a user's layout given as ``layout=`` (then every episode runs on it)."""

    def layout(self, given: LayoutArg = None) -> Layout:
        return super().layout() if given is None else open_layout(given)

    def make_core(self, config: EnvConfig, given: LayoutArg, options: Mapping[str, Any],
                  num_envs: int) -> WarehouseCore:
        if given is None:
            return super().make_core(config, given, options, num_envs)
        return FixedLayout().make_core(config, given, options, num_envs)

    def content(self, given: LayoutArg, options: Mapping[str, Any]) -> str:
        if given is None:
            return super().content(given, options)
        return FixedLayout().content(given, options)

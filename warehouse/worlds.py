"""Generated worlds as a scenario: the ``procedural`` layout source and its parameters.

Every episode of every env of ``warehouse/Procedural-v0`` is a fresh layout from
:mod:`warehouse.generate`: the env's own generator draws the layout's size (``min_size`` to
``max_size`` cells a side) and its generator seed, so a reset seed replays the same worlds.

**Training and evaluation layouts are disjoint by construction**: with ``split="train"``
(the default) layout seeds are drawn from ``[0, 2**31)``, with ``split="eval"`` from
``[2**31, 2**32)``; a policy trained on the default split never sees an evaluation layout,
whatever the env seeds.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np

from warehouse.errors import ConfigError
from warehouse.generate import RackParams, RandomParams, generate_world
from warehouse.procedural import SourcedLayout

Family = Literal["racks", "random"]
Split = Literal["train", "eval"]
GENERATOR_VERSION = "1"
"""Bumped whenever :mod:`warehouse.generate` makes other layouts from the same seeds."""
SPLIT_SEEDS: dict[Split, int] = {"train": 0, "eval": 2**31}
"""First layout seed of each split; each split spans ``2**31`` seeds."""


@dataclass(frozen=True)
class WorldParams:
    """The generated worlds of a ``procedural`` env (keywords of ``Procedural-v0``)."""

    family: Family = "racks"
    """Generator family: rack-and-aisle warehouses or POGEMA-style random obstacles."""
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
        self.params(self.min_size, self.min_size)  # bad generator parameters fail here

    def params(self, rows: int, cols: int) -> RackParams | RandomParams:
        """The generator parameters of a ``rows x cols`` layout."""
        kind = RackParams if self.family == "racks" else RandomParams
        return kind(width=cols, height=rows, **dict(self.generator))


WORLD_KEYS = frozenset(f.name for f in fields(WorldParams))
"""The env keywords that describe the worlds (the rest are :class:`EnvConfig` fields)."""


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

"""The registry of generator families: name -> parameters dataclass and cell-mask function.

A family is one module (its frozen parameters dataclass, with a fixed ``family`` tag and
``width`` / ``height`` in cells, and a function ``(rng, params) -> (blocked, start, cargo)``
of ``(rows, cols)`` bool masks whose free cells are connected) plus one entry in
:data:`BUILTIN`. :func:`~warehouse.generate.generate_world`, ``python -m warehouse generate``
(one subcommand per family) and the procedural worlds' ``family=`` option read this table;
:func:`register_family` adds a family at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from warehouse.errors import ConfigError
from warehouse.generate.params import GeneratorParams
from warehouse.generate.racks import RackParams, rack_grid
from warehouse.generate.scatter import RandomParams, random_grid

Masks = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Blocked cells, start zone and cargo zone, each a ``(rows, cols)`` bool mask."""


@dataclass(frozen=True)
class LayoutFamily:
    """A generator family.

    Attributes:
        name: the family's name (``family=`` of a procedural world, the CLI subcommand).
        params: its frozen parameters dataclass; ``params().family`` is ``name``.
        grid: ``(rng, params) -> (blocked, start, cargo)`` masks, drawn with ``rng`` only.
        summary: one line for listings.
    """

    name: str
    params: type[Any]
    grid: Callable[[np.random.Generator, Any], Masks]
    summary: str = ""

    def __post_init__(self) -> None:
        names = {f.name for f in fields(self.params)}
        if not {"family", "width", "height"} <= names:
            raise ConfigError(f"family {self.name!r}: {self.params.__name__} needs the fields "
                              "family, width and height")
        if self.params().family != self.name:
            raise ConfigError(f"family {self.name!r}: {self.params.__name__}.family is "
                              f"{self.params().family!r}; make them equal")


BUILTIN = (
    LayoutFamily("racks", RackParams, rack_grid,
                 "rows of racks with aisles and a loading area (MovingAI warehouse maps)"),
    LayoutFamily("random", RandomParams, random_grid,
                 "independently blocked cells (POGEMA random maps)"),
)
"""The families that ship with the package."""
_FAMILIES: dict[str, LayoutFamily] = {f.name: f for f in BUILTIN}

if TYPE_CHECKING:
    Family = str
else:
    Family = Literal[tuple(_FAMILIES)]
"""The built-in family names (a ``Literal`` at run time, for command-line choices)."""


def families() -> tuple[LayoutFamily, ...]:
    """Every registered family, built-ins first."""
    return tuple(_FAMILIES.values())


def family(name: str) -> LayoutFamily:
    """The family called ``name``.

    Raises:
        ConfigError: no family has that name.
    """
    if name not in _FAMILIES:
        raise ConfigError(f"unknown layout family {name!r}; choose one of {', '.join(_FAMILIES)}")
    return _FAMILIES[name]


def family_of(params: GeneratorParams) -> LayoutFamily:
    """The family whose parameters ``params`` are."""
    entry = family(params.family)
    if not isinstance(params, entry.params):
        raise ConfigError(f"{type(params).__name__} is not the parameters of family "
                          f"{entry.name!r} ({entry.params.__name__})")
    return entry


def register_family(entry: LayoutFamily) -> LayoutFamily:
    """Add a family (its name must be new); returns it.

    Raises:
        ConfigError: a family of that name is registered.
    """
    if entry.name in _FAMILIES:
        raise ConfigError(f"layout family {entry.name!r} is registered; unregister it first")
    _FAMILIES[entry.name] = entry
    return entry


def unregister_family(name: str) -> None:
    """Remove a family added with :func:`register_family` (built-ins stay)."""
    if any(f.name == name for f in BUILTIN):
        raise ConfigError(f"layout family {name!r} is built in and cannot be removed")
    family(name)
    del _FAMILIES[name]

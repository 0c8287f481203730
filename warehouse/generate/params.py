"""What every generator family's parameters share: sizes, their checks, and the protocol.

Each family's frozen dataclass (in its own module) carries a fixed ``family`` tag (not an
argument), so a parameters value says which generator it is for; the command line picks the
class by subcommand name (:mod:`warehouse.generate.families`).
"""

from __future__ import annotations

from typing import Literal, Protocol

from warehouse.errors import ConfigError

Side = Literal["north", "south", "east", "west"]
"""A side of the world: north is row 0 (``y`` grows downwards), west is column 0."""

MIN_CELLS = 12
"""Smallest world edge a generator accepts, in cells."""
MAX_CELLS = 256
"""Largest world edge a generator accepts, in cells."""


def check_size(cls_name: str, width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if not MIN_CELLS <= value <= MAX_CELLS:
            raise ConfigError(
                f"{cls_name}.{name} is {value}; use a whole number of cells in "
                f"{MIN_CELLS}..{MAX_CELLS}"
            )


def check_at_least(cls_name: str, name: str, value: int, low: int) -> None:
    if value < low:
        raise ConfigError(f"{cls_name}.{name} is {value}; use at least {low}")


class GeneratorParams(Protocol):
    """Parameters of any generator family: its tag and the world's size in cells."""

    @property
    def family(self) -> str:
        """The family's registered name (fixed per class)."""
        ...

    @property
    def width(self) -> int:
        """World width in cells."""
        ...

    @property
    def height(self) -> int:
        """World height in cells."""
        ...

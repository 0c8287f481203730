"""Parameters of the layout generators: one frozen dataclass per family, validated on creation.

The ``family`` tag of each class is fixed (not an argument), so a :data:`GeneratorParams`
value says which generator it is for; the command line picks the class by subcommand name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from warehouse.errors import ConfigError

Family = Literal["racks", "random"]
"""The generator families."""
Side = Literal["north", "south", "east", "west"]
"""A side of the world: north is row 0 (``y`` grows downwards), west is column 0."""

MIN_CELLS = 12
"""Smallest world edge a generator accepts, in cells."""
MAX_CELLS = 256
"""Largest world edge a generator accepts, in cells."""
MAX_DENSITY = 0.35
"""Largest obstacle density of a random map: near 0.41 (the site-percolation threshold of the
square lattice) the free cells fall apart into pockets."""


def _check_size(cls_name: str, width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if not MIN_CELLS <= value <= MAX_CELLS:
            raise ConfigError(
                f"{cls_name}.{name} is {value}; use a whole number of cells in "
                f"{MIN_CELLS}..{MAX_CELLS}"
            )


def _check_at_least(cls_name: str, name: str, value: int, low: int) -> None:
    if value < low:
        raise ConfigError(f"{cls_name}.{name} is {value}; use at least {low}")


@dataclass(frozen=True)
class RackParams:
    """Rows of racks with aisles, cross aisles, a border corridor and a loading area.

    The shape of MovingAI's warehouse maps and of real pick-and-place floors. Racks stand end
    to end in rows along rack_axis, a cross aisle after every few; a free corridor runs
    around them and vehicles start in a loading area along one side. Per seed, the rack
    lengths, the missing racks, the offset of the rack area in its slack and the pillars vary.
    """

    family: Literal["racks"] = field(default="racks", init=False)
    """Family tag (fixed)."""
    width: int = 32
    """World width in cells (12..256)."""
    height: int = 32
    """World height in cells (12..256)."""
    rack_length: int = 4
    """Cells of a rack along its long axis (the direction of the aisles)."""
    rack_length_jitter: int = 1
    """Per column of racks the length varies by up to this many cells (aligned cross aisles)."""
    rack_depth: int = 2
    """Cells of a rack across its long axis (2: a rack faced from both aisles)."""
    aisle_width: int = 1
    """Cells between two rows of racks."""
    cross_aisle_every: int = 2
    """Racks standing end to end between two cross aisles."""
    cross_aisle_width: int = 2
    """Cells of a cross aisle (across the rows)."""
    border: int = 1
    """Cells of the free corridor around the rack area (at least 1, so every aisle meets it)."""
    station_side: Side = "south"
    """Side of the world along which the loading area lies (north is row 0)."""
    station_depth: int = 2
    """Depth in cells of the loading area (all along station_side), where vehicles start."""
    missing_racks: float = 0.1
    """Fraction of the racks left out (rounded down), chosen per seed; in [0, 0.9]."""
    pillars: int = 0
    """1-cell pillars on open floor, each ringed by free cells so none cuts a path; best effort."""
    rack_axis: Literal["x", "y"] = "x"
    """Direction of the racks' long axis and of the aisles (x: along rows)."""

    def __post_init__(self) -> None:
        name = type(self).__name__
        _check_size(name, self.width, self.height)
        for field_name, low in (("rack_length", 1), ("rack_depth", 1), ("aisle_width", 1),
                                ("cross_aisle_every", 1), ("cross_aisle_width", 1),
                                ("border", 1), ("station_depth", 1), ("pillars", 0),
                                ("rack_length_jitter", 0)):
            _check_at_least(name, field_name, getattr(self, field_name), low)
        if self.rack_length_jitter >= self.rack_length:
            raise ConfigError(
                f"{name}.rack_length_jitter is {self.rack_length_jitter}; keep it below "
                f"rack_length ({self.rack_length}) so every rack has a cell"
            )
        if not 0.0 <= self.missing_racks <= 0.9:
            raise ConfigError(f"{name}.missing_racks is {self.missing_racks}; use 0 to 0.9")
        along, across = self.rack_area()
        longest = self.rack_length + self.rack_length_jitter
        if longest > along:
            raise ConfigError(
                f"{name}.rack_length is {self.rack_length}: with rack_length_jitter "
                f"{self.rack_length_jitter} a rack is up to {longest} cells, more than the "
                f"{along} cells that border and station_depth leave along the {self.rack_axis} "
                "axis; shorten the racks or enlarge the world"
            )
        if self.rack_depth > across:
            raise ConfigError(
                f"{name}.rack_depth is {self.rack_depth}: more than the {across} cells that "
                "border and station_depth leave across the rows; make racks shallower or "
                "enlarge the world"
            )

    def rack_area(self) -> tuple[int, int]:
        """Cells ``(along, across)`` the racks' long axis left for racks by border and
        loading area."""
        along, across = (self.width, self.height) if self.rack_axis == "x" else (
            self.height, self.width)
        station_across = self.station_side in (("north", "south") if self.rack_axis == "x"
                                               else ("east", "west"))
        along -= 2 * self.border + (0 if station_across else self.station_depth)
        across -= 2 * self.border + (self.station_depth if station_across else 0)
        return along, across


@dataclass(frozen=True)
class RandomParams:
    """Independently blocked cells, as POGEMA's random maps; cut-off pockets are filled.

    Only the largest 4-connected free component is kept, so every free cell is reachable; a
    draw whose largest component holds under half the free cells is drawn again.
    """

    family: Literal["random"] = field(default="random", init=False)
    """Family tag (fixed)."""
    width: int = 32
    """World width in cells (12..256)."""
    height: int = 32
    """World height in cells (12..256)."""
    density: float = 0.3
    """Probability that a cell is an obstacle, in [0, 0.35]."""

    def __post_init__(self) -> None:
        name = type(self).__name__
        _check_size(name, self.width, self.height)
        if not 0.0 <= self.density <= MAX_DENSITY:
            raise ConfigError(
                f"{name}.density is {self.density}; use 0 to {MAX_DENSITY} (denser maps "
                "break into unreachable pockets)"
            )


GeneratorParams = RackParams | RandomParams
"""Parameters of any generator family; the ``family`` tag tells them apart."""

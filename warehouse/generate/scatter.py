"""The random family: independently blocked cells, as POGEMA's random maps (Skrynnik et al.
2024), with every pocket cut off from the largest free component filled in."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from warehouse.errors import ConfigError
from warehouse.generate.cells import largest_component
from warehouse.generate.params import check_size

MAX_DENSITY = 0.35
"""Largest obstacle density of a random map: near 0.41 (the site-percolation threshold of the
square lattice) the free cells fall apart into pockets."""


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
        check_size(name, self.width, self.height)
        if not 0.0 <= self.density <= MAX_DENSITY:
            raise ConfigError(
                f"{name}.density is {self.density}; use 0 to {MAX_DENSITY} (denser maps "
                "break into unreachable pockets)"
            )


def random_grid(
    rng: np.random.Generator, params: RandomParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blocked cells, start zone and cargo zone of a random map, as ``(rows, cols)`` masks.

    Both zones are the whole kept component. A draw is kept once its largest component
    holds at least half the free cells (at the densities allowed, almost always the first).
    """
    shape = (params.height, params.width)
    while True:
        free = rng.random(shape) >= params.density
        kept = largest_component(free)
        size = int(kept.sum())
        if size and 2 * size >= int(free.sum()):
            return ~kept, kept, kept.copy()

"""The random family: independently blocked cells, as POGEMA's random maps (Skrynnik et al.
2024), with every pocket cut off from the largest free component filled in."""

from __future__ import annotations

import numpy as np

from warehouse.generate.cells import largest_component
from warehouse.generate.params import RandomParams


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

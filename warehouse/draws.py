"""How many vehicles and cargoes an episode has, and where they are drawn.

With ``randomize`` every reset draws the episode's cells with the env's own generator:
``n`` distinct vehicle cells from the start zone, then ``k`` cargo cells from the cargo zone,
none on a vehicle (vehicles that left too few cargo cells are moved to unused start-only
cells first). Where both zones are the same cells (a layout without zones, as in the
paper's ``dynamic`` scenario) one joint draw of ``n + k`` distinct cells is taken instead:
vehicles first, then cargo.
"""

from __future__ import annotations

import numpy as np

from warehouse.config import EnvConfig
from warehouse.errors import ConfigError
from warehouse.layout import Layout


def episode_counts(layout: Layout, config: EnvConfig) -> tuple[int, int]:
    """``(n_vehicles, n_cargo)`` of every episode: the config's counts or the layout's own.

    Raises:
        ConfigError: no vehicles or no cargo at all, or counts other than the layout's fixed
            instance without ``randomize`` (fixed positions cannot be drawn anew).
    """
    n = config.n_vehicles if config.n_vehicles is not None else len(layout.vehicles)
    k = config.n_cargo if config.n_cargo is not None else len(layout.cargo)
    if n < 1 or k < 1:
        raise ConfigError(
            f"layout {layout.name!r} ({layout.source}) has no fixed vehicles or cargo; pass "
            "n_vehicles=K, n_cargo=C and randomize=True to draw them from its zones"
        )
    if not config.randomize and (n, k) != (len(layout.vehicles), len(layout.cargo)):
        raise ConfigError(
            f"n_vehicles={n}, n_cargo={k} differ from layout {layout.name!r}'s fixed "
            f"{len(layout.vehicles)} vehicles and {len(layout.cargo)} cargoes; pass "
            "randomize=True to draw them from its zones"
        )
    return n, k


def draw_cells(
    rng: np.random.Generator, starts: np.ndarray, cargo: np.ndarray, n: int, k: int,
    joint: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """``(n,)`` distinct vehicle cells from ``starts`` and ``(k,)`` cargo cells from ``cargo``
    (flat cells), none shared; ``joint`` when both candidate arrays are the same."""
    if joint:
        picks = starts[rng.choice(len(starts), n + k, replace=False)]
        return picks[:n], picks[n:]
    vehicles = starts[rng.choice(len(starts), n, replace=False)]
    free = cargo[~np.isin(cargo, vehicles)]
    short = k - len(free)
    if short > 0:
        # Too many vehicles took cells both zones share: move that many of them to unused
        # start-only cells. Hall's condition (|starts | cargo| >= n + k, checked when the env
        # is made) guarantees there are enough.
        shared = np.flatnonzero(np.isin(vehicles, cargo))
        spare = starts[~np.isin(starts, cargo) & ~np.isin(starts, vehicles)]
        vehicles[rng.choice(shared, short, replace=False)] = rng.choice(spare, short,
                                                                         replace=False)
        free = cargo[~np.isin(cargo, vehicles)]
    return vehicles, free[rng.choice(len(free), k, replace=False)]

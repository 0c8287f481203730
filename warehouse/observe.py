"""Per-vehicle observations of the batched engine.

A vehicle's observation is a float32 vector of ``3 * w * w + 4 * m + 3`` values, with
``w = 2 * obs_radius + 1`` and ``m = nearest_cargo``:

================================ ===================================================
slice                            content
================================ ===================================================
``[0, w*w)``                     blocked cells (obstacle or wall; off-world is wall),
                                 row-major window centred on the vehicle, north up
``[w*w, 2*w*w)``                 other vehicles in the window (the centre is 0)
``[2*w*w, 3*w*w)``               uncollected cargo in the window
``3*w*w + 4*i + (0, 1, 2, 3)``   i-th nearest uncollected cargo: ``dcol / cols``,
                                 ``drow / rows``, ``distance / (rows + cols)`` (clipped
                                 to 1), and 1 if that cargo exists (else all four 0)
last three                       own ``col / (cols - 1)``, ``row / (rows - 1)``, and the
                                 fraction of cargo left
================================ ===================================================

Nearest means by the reward's distance (geodesic by default), ties broken by cargo index.
The window is a gather of fixed flat offsets from the padded grids, so observing costs
one fancy-index per channel for the whole batch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from warehouse.distances import FAR
from warehouse.geometry import FREE

if TYPE_CHECKING:
    from warehouse.core import WarehouseCore


def observation_size(obs_radius: int, nearest_cargo: int) -> int:
    """Length of one vehicle's observation vector."""
    width = 2 * obs_radius + 1
    return 3 * width * width + 4 * nearest_cargo + 3


class Observer:
    """Builds ``(B, n, obs_dim)`` observations from a :class:`WarehouseCore`'s arrays."""

    def __init__(self, core: WarehouseCore):
        self.core = core
        radius = core.config.obs_radius
        span = np.arange(-radius, radius + 1)
        self.window = (span[:, None] * core.padded_cols + span[None, :]).ravel()
        self.area = self.window.size
        self.centre = self.area // 2
        self.nearest = core.config.nearest_cargo
        self.size = observation_size(radius, self.nearest)
        self.blocked = (core.static != FREE).astype(np.float32)

    def observe(self, envs: np.ndarray | None = None) -> np.ndarray:
        """Observations of all envs, or of the envs whose indices are given."""
        core = self.core
        rows = np.arange(core.num_envs) if envs is None else np.asarray(envs, dtype=np.int64)
        cell, dist_now = core.cell[rows], core.dist_now[rows]
        b, n = cell.shape
        out = np.zeros((b, n, self.size), dtype=np.float32)
        local = cell[:, :, None] + self.window
        a = self.area
        out[:, :, :a] = self.blocked[local]
        env_rows = rows[:, None, None]
        others = core.vehicle_grid[env_rows, local]
        others[:, :, self.centre] = 0
        out[:, :, a : 2 * a] = others
        out[:, :, 2 * a : 3 * a] = core.cargo_grid[env_rows, local] >= 0

        m = min(self.nearest, core.n_cargo)
        order = np.argsort(dist_now, axis=2, kind="stable")[:, :, :m]
        dist = np.take_along_axis(dist_now, order, axis=2)
        present = dist < FAR
        target_cell = np.take_along_axis(
            np.broadcast_to(core.cargo_cell[rows][:, None, :], dist_now.shape), order, axis=2
        )
        t_row, t_col = np.divmod(target_cell, core.padded_cols)
        v_row, v_col = np.divmod(cell, core.padded_cols)
        vec = (
            np.stack(
                [
                    (t_col - v_col[:, :, None]) / core.cols,
                    (t_row - v_row[:, :, None]) / core.rows,
                    np.minimum(dist / (core.rows + core.cols), 1.0),
                    np.ones(dist.shape),
                ],
                axis=3,
            )
            * present[:, :, :, None]
        )
        start = 3 * a
        out[:, :, start : start + 4 * m] = vec.reshape(b, n, 4 * m)
        own = out[:, :, -3:]
        own[:, :, 0] = (v_col - core.pad) / max(core.cols - 1, 1)
        own[:, :, 1] = (v_row - core.pad) / max(core.rows - 1, 1)
        own[:, :, 2] = (core.alive[rows].sum(axis=1) / core.n_cargo)[:, None]
        return out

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

if TYPE_CHECKING:
    from warehouse.core import WarehouseCore

BLOCKED_BIT, VEHICLE_BIT, CARGO_BIT = np.uint8(1), np.uint8(2), np.uint8(4)
"""Bits of the engine's per-env ``layer`` grid, which an observation reads in one gather."""


def observation_size(obs_radius: int, nearest_cargo: int) -> int:
    """Length of one vehicle's observation vector."""
    width = 2 * obs_radius + 1
    return 3 * width * width + 4 * nearest_cargo + 3


class Observer:
    """Builds ``(B, n, obs_dim)`` observations from a :class:`WarehouseCore`'s arrays."""

    extra = 0
    """Values a motion model appends after the lattice layout."""

    def __init__(self, core: WarehouseCore):
        self.core = core
        radius = core.config.obs_radius
        span = np.arange(-radius, radius + 1)
        self.window = (span[:, None] * core.padded_cols + span[None, :]).ravel()
        self.area = self.window.size
        self.centre = self.area // 2
        self.nearest = core.config.nearest_cargo
        self.base_size = observation_size(radius, self.nearest)
        self.size = self.base_size + self.extra
        env_start = np.arange(core.num_envs) * core.cells_per_env
        self.window_at = env_start[:, None, None] + self.window

    def observe(self, envs: np.ndarray | None = None) -> np.ndarray:
        """Observations of all envs, or of the envs whose indices are given."""
        core = self.core
        rows: slice | np.ndarray = slice(None) if envs is None else np.asarray(envs, np.int64)
        cell = core.cell[rows]
        b, n = cell.shape
        out = np.empty((b, n, self.size), dtype=np.float32)
        a = self.area
        index = cell[:, :, None] + self.window_at[rows]
        bits = np.take(core.layer, index)
        out[:, :, :a] = bits & BLOCKED_BIT
        out[:, :, a : 2 * a] = (bits & VEHICLE_BIT) >> 1
        out[:, :, a + self.centre] = 0
        out[:, :, 2 * a : 3 * a] = (bits & CARGO_BIT) >> 2

        m = core.near_idx.shape[2]
        near_idx, near_dist = core.near_idx[rows], core.near_dist[rows]
        present = near_dist < FAR
        dx, dy, own_x, own_y = self.offsets(rows, cell, near_idx)
        start = 3 * a
        vec = out[:, :, start : start + 4 * m].reshape(b, n, m, 4)
        vec[..., 0] = dx * present
        vec[..., 1] = dy * present
        vec[..., 2] = np.minimum(near_dist * present / (core.rows + core.cols), 1.0)
        vec[..., 3] = present
        end = self.base_size
        out[:, :, start + 4 * m : end - 3] = 0.0
        own = out[:, :, end - 3 : end]
        own[:, :, 0] = own_x
        own[:, :, 1] = own_y
        own[:, :, 2] = (core.cargo_left()[rows] / core.n_cargo)[:, None]
        return out

    def offsets(
        self, rows: slice | np.ndarray, cell: np.ndarray, near_idx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Normalised ``(dx, dy)`` to the nearest cargoes ``(b, n, m)`` and own ``(x, y)``
        ``(b, n)``; on the lattice, in cells."""
        core = self.core
        target_cell = np.take_along_axis(core.cargo_cell[rows][:, None, :], near_idx, axis=2)
        t_row, t_col = np.divmod(target_cell, core.padded_cols)
        v_row, v_col = np.divmod(cell, core.padded_cols)
        return ((t_col - v_col[:, :, None]) / core.cols, (t_row - v_row[:, :, None]) / core.rows,
                (v_col - core.pad) / max(core.cols - 1, 1),
                (v_row - core.pad) / max(core.rows - 1, 1))


def nearest_cargo(dist: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` nearest cargoes per vehicle, ties broken by cargo index.

    Args:
        dist: ``(B, n, k)`` distances (``FAR`` for collected cargo); integer cells
            (lattice) or float (continuous).
        count: how many to return (at most ``k``).

    Returns:
        ``(index, distance)``, both ``(B, n, count)``, nearest first.
    """
    k = dist.shape[2]
    if np.issubdtype(dist.dtype, np.floating):
        order = np.argsort(dist, axis=2, kind="stable")[:, :, :count]
        return order, np.take_along_axis(dist, order, axis=2)
    # One integer key per cargo orders by distance, then by index.
    keys = dist * k + np.arange(k)
    if count < k:
        keys = np.partition(keys, count - 1, axis=2)[:, :, :count]
    keys.sort(axis=2)
    return keys % k, keys // k

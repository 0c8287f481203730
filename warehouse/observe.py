"""Per-vehicle observations of the batched engine.

A vehicle's observation is a float32 vector of ``3 * w * w + 4 * m + 3`` values (``+ 4 * m``
with ``guidance``), with ``w = 2 * obs_radius + 1`` and ``m = nearest_cargo``:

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
``3*w*w + 4*m + (0, 1, 2)``      own ``col / (cols - 1)``, ``row / (rows - 1)``, and the
                                 fraction of cargo left
``3*w*w + 4*m + 3 + 4*i + j``    ``guidance`` only: 1 if action ``j + 1`` (north, east,
                                 south, west) moves onto a shortest path to the i-th
                                 nearest cargo (its neighbour cell is strictly closer by
                                 the env's geodesic distance field), else 0; all 0 when
                                 that cargo does not exist or is unreachable
================================ ===================================================

A motion model may append its own values after these (the continuous model: the
heading's ``cos, sin``).

**Guidance** is the planner's next move, read from the engine's own distance fields (the
path hints of Follower and PRIMAL2): on the 4-connected lattice every free neighbour is
one step closer or one step farther, so the flags of a cargo mark exactly the moves that
start a shortest path to it (several where paths branch: no tie-breaking needed). It
ignores other vehicles (the window shows them) and needs ``rewards.distance="geodesic"``.

Nearest means by the reward's distance (geodesic by default), ties broken by cargo index.
With ``EnvConfig.assignment`` other than ``nearest``, cargo 0 of the list is instead the
vehicle's assigned target (:mod:`warehouse.assignment`) and the others its nearest other
uncollected cargoes, so the vector and the guidance point at the target first.
The window is a gather of fixed flat offsets from the padded grids, so observing costs
one fancy-index per channel for the whole batch; guidance is one more gather of
``(B, n, m, 5)`` distances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warehouse.actions import MOVES
from warehouse.distances import FAR

BLOCKED_BIT, VEHICLE_BIT, CARGO_BIT = np.uint8(1), np.uint8(2), np.uint8(4)
"""Bits of the engine's per-env ``layer`` grid, which an observation reads in one gather."""


def observation_size(obs_radius: int, nearest_cargo: int, guidance: bool = False) -> int:
    """Length of one vehicle's lattice observation vector (before a motion model's values)."""
    width = 2 * obs_radius + 1
    return 3 * width * width + 4 * nearest_cargo * (2 if guidance else 1) + 3


@dataclass(frozen=True, slots=True)
class ObsArrays:
    """The engine state an observation reads, env axis first (the engine's arrays, not copies).

    Cells are flat indices into the padded grid (see :mod:`warehouse.core`).

    Attributes:
        layer: ``(B, cells)`` uint8 ``BLOCKED_BIT | VEHICLE_BIT | CARGO_BIT`` grid of each env.
        cell: ``(B, n)`` cell of each vehicle.
        cargo_cell: ``(B, k)`` cell of each cargo.
        near_idx: ``(B, n, m)`` indices of each vehicle's observed cargoes: its target
            first, then its nearest other uncollected ones (``nearest``: all nearest first).
        near_dist: ``(B, n, m)`` their distances, ``FAR`` where there is none.
        cargo_left: ``(B,)`` number of uncollected cargoes.
        table: flat int16 geodesic distance fields (None without geodesic distances): the
            distance from cell ``c`` to cargo ``j`` of env ``b`` is
            ``table[cargo_row[b, j] * cells_per_env + c]``.
        cargo_row: ``(B, k)`` each cargo's field in ``table`` (None with ``table``).
    """

    layer: np.ndarray
    cell: np.ndarray
    cargo_cell: np.ndarray
    near_idx: np.ndarray
    near_dist: np.ndarray
    cargo_left: np.ndarray
    table: np.ndarray | None
    cargo_row: np.ndarray | None


class Observer:
    """Builds ``(B, n, obs_dim)`` observations from the engine's arrays.

    Args:
        num_envs: batch size B.
        rows: lattice rows of the layout (unpadded).
        cols: lattice columns of the layout (unpadded).
        obs_radius: window radius, which is also the padding of the engine's grids.
        n_cargo: cargoes per env.
        nearest_cargo: nearest cargoes described per vehicle (the vector's length).
        guidance: append the shortest-path move flags of each nearest cargo.
    """

    extra = 0
    """Values a motion model appends after the lattice layout."""

    def __init__(
        self, num_envs: int, rows: int, cols: int, obs_radius: int, n_cargo: int,
        nearest_cargo: int, guidance: bool = False,
    ):
        self.rows, self.cols, self.pad, self.n_cargo = rows, cols, obs_radius, n_cargo
        self.padded_cols = cols + 2 * obs_radius
        span = np.arange(-obs_radius, obs_radius + 1)
        self.window = (span[:, None] * self.padded_cols + span[None, :]).ravel()
        self.area = self.window.size
        self.centre = self.area // 2
        self.nearest, self.guidance = nearest_cargo, guidance
        self.base_size = observation_size(obs_radius, nearest_cargo, guidance)
        self.size = self.base_size + self.extra
        cells_per_env = self.cells_per_env = (rows + 2 * obs_radius) * self.padded_cols
        # offsets of the cell itself and of its four neighbours, in action order
        self.moves = MOVES[:, 1] * self.padded_cols + MOVES[:, 0]
        env_start = np.arange(num_envs) * cells_per_env
        self.window_at = env_start[:, None, None] + self.window

    def observe(self, state: ObsArrays, envs: np.ndarray | None = None) -> np.ndarray:
        """Observations of all envs, or of the envs whose indices are given."""
        rows: slice | np.ndarray = slice(None) if envs is None else np.asarray(envs, np.int64)
        cell = state.cell[rows]
        b, n = cell.shape
        out = np.empty((b, n, self.size), dtype=np.float32)
        a = self.area
        index = cell[:, :, None] + self.window_at[rows]
        bits = np.take(state.layer, index)
        out[:, :, :a] = bits & BLOCKED_BIT
        out[:, :, a : 2 * a] = (bits & VEHICLE_BIT) >> 1
        out[:, :, a + self.centre] = 0
        out[:, :, 2 * a : 3 * a] = (bits & CARGO_BIT) >> 2

        m = state.near_idx.shape[2]
        near_idx, near_dist = state.near_idx[rows], state.near_dist[rows]
        present = near_dist < FAR
        dx, dy, own_x, own_y = self.offsets(state, rows, cell, near_idx)
        start = 3 * a
        vec = out[:, :, start : start + 4 * m].reshape(b, n, m, 4)
        vec[..., 0] = dx * present
        vec[..., 1] = dy * present
        vec[..., 2] = np.minimum(near_dist * present / self.distance_scale(rows), 1.0)
        vec[..., 3] = present
        end = start + 4 * self.nearest
        out[:, :, start + 4 * m : end] = 0.0
        own = out[:, :, end : end + 3]
        own[:, :, 0] = own_x
        own[:, :, 1] = own_y
        own[:, :, 2] = (state.cargo_left[rows] / self.n_cargo)[:, None]
        if self.guidance:
            guide = out[:, :, end + 3 : self.base_size]
            guide[:, :, 4 * m :] = 0.0
            guide[:, :, : 4 * m] = self.guide(state, rows, cell, near_idx, present).reshape(
                b, n, 4 * m)
        return out

    def guide(
        self, state: ObsArrays, rows: slice | np.ndarray, cell: np.ndarray,
        near_idx: np.ndarray, present: np.ndarray,
    ) -> np.ndarray:
        """``(b, n, m, 4)`` flags: action ``j + 1`` steps onto a shortest path to the cargo."""
        if state.table is None or state.cargo_row is None:
            raise AssertionError("guidance needs the engine's geodesic distance fields")
        field = np.take_along_axis(state.cargo_row[rows][:, None, :], near_idx, axis=2)
        index = (field * self.cells_per_env + cell[:, :, None])[..., None] + self.moves
        dist = state.table[index]
        return (dist[..., 1:] < dist[..., :1]) & present[..., None]

    def distance_scale(self, rows: slice | np.ndarray) -> int | np.ndarray:
        """What distances are divided by: ``rows + cols`` of the layout."""
        return self.rows + self.cols

    def offsets(
        self, state: ObsArrays, rows: slice | np.ndarray, cell: np.ndarray, near_idx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Normalised ``(dx, dy)`` to the nearest cargoes ``(b, n, m)`` and own ``(x, y)``
        ``(b, n)``; on the lattice, in cells."""
        target_cell = np.take_along_axis(state.cargo_cell[rows][:, None, :], near_idx, axis=2)
        t_row, t_col = np.divmod(target_cell, self.padded_cols)
        v_row, v_col = np.divmod(cell, self.padded_cols)
        return ((t_col - v_col[:, :, None]) / self.cols, (t_row - v_row[:, :, None]) / self.rows,
                (v_col - self.pad) / max(self.cols - 1, 1),
                (v_row - self.pad) / max(self.rows - 1, 1))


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

"""Each vehicle's goal as a controller sees it: the cargo it heads for, and distance fields.

A vehicle's goal is its target (:meth:`WarehouseCore.targets`): its nearest uncollected
cargo, or its assigned one under ``EnvConfig.assignment``; a vehicle with no cargo in
reach keeps the field of cargo 0, whose distances then only break ties.
:class:`EngineGoals` reads the goals and the shortest-path fields to them from an engine
without changing it: the engine's own geodesic tables where it keeps them, else
breadth-first fields from each episode's cargo, built once per episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warehouse.core import WarehouseCore
from warehouse.geometry import FREE


@dataclass(frozen=True)
class GoalView:
    """The goals of every vehicle at one step.

    Attributes:
        goals: ``(B, n)`` cargo index each vehicle heads for.
        rows: ``(B, n)`` the row of its field in :meth:`table`.
        tables: each env's flat fields (one shared array where the envs share it).
        cells: cells per field (the engine's ``cells_per_env``).
    """

    goals: np.ndarray
    rows: np.ndarray
    tables: tuple[np.ndarray, ...]
    cells: int

    def table(self, env: int) -> np.ndarray:
        """Env ``env``'s flat distance fields."""
        return self.tables[env if len(self.tables) > 1 else 0]

    def distance(self, cells: np.ndarray) -> np.ndarray:
        """``(B, n)`` each vehicle's distance to its goal from ``(B, n)`` flat cells."""
        index = self.rows * self.cells + cells
        if len(self.tables) == 1:
            return self.tables[0][index].astype(np.int64)
        return np.stack([t[i] for t, i in zip(self.tables, index, strict=True)]).astype(
            np.int64)


class EngineGoals:
    """Goal views of one engine (see the module doc)."""

    def __init__(self, core: WarehouseCore):
        self.core = core
        self.fields: dict[int, tuple[bytes, np.ndarray]] = {}

    def view(self) -> GoalView:
        """The goals and fields now."""
        core = self.core
        goals = np.maximum(core.targets(), 0)
        if core.geodesic:
            rows = np.take_along_axis(core.point_rows(), goals, axis=1)
            return GoalView(goals, rows, (core.table,), core.cells_per_env)
        tables = tuple(self._episode_fields(e) for e in range(core.num_envs))
        return GoalView(goals, goals, tables, core.cells_per_env)

    def cargo_fields(self, env: int) -> tuple[np.ndarray, np.ndarray]:
        """Env ``env``'s flat distance fields and the ``(k,)`` row of each of its cargoes."""
        core = self.core
        if core.geodesic:
            return core.table, core.cargo_row[env]
        return self._episode_fields(env), np.arange(core.n_cargo)

    def _episode_fields(self, env: int) -> np.ndarray:
        """Breadth-first fields from env ``env``'s cargo cells, cached for its episode."""
        core = self.core
        cargo = core.cargo_cell[env]
        key = cargo.tobytes()
        known = self.fields.get(env)
        if known is None or known[0] != key:
            rows, cols = core.shape_of(env)
            pad, stride = core.pad, core.padded_cols
            grid = core.static_of(env).reshape(-1, stride)[pad : pad + rows, pad : pad + cols]
            table = core.distance_rows(grid == FREE, core.to_cells(cargo)).ravel()
            known = self.fields[env] = (key, table)
        return known[1]

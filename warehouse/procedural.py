"""One engine, many layouts: envs whose every episode is a fresh layout from a source.

A :class:`ProceduralCore` holds ``B`` envs whose layouts differ in obstacles and size. Every
env's grid sits in one padded frame sized for the largest layout the source can make (cells
beyond an env's own layout are wall), so moves and observation windows stay the same flat
offsets for every env and ``step`` keeps no Python loop over envs or vehicles: the only
per-env arrays it adds are the occupancy codes ``(B, cells)`` read with one gather, the
sizes that normalise observations, and the step limits.

At a reset the env's own generator asks the layout source for the next layout, draws the
episode's vehicles and cargo from its zones (:mod:`warehouse.draws`), and builds the
geodesic distance fields from the episode's cargo only: ``k`` BFS fields per env, memory
``B * k * cells`` int16 and, up to ``CELL_MAJOR_BYTES``, as much again for their cell-major
copy (what ``step`` reads), never an all-pairs table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from warehouse.config import EnvConfig, check_memory
from warehouse.core import WarehouseCore
from warehouse.distances import FAR
from warehouse.draws import draw_cells
from warehouse.errors import ConfigError
from warehouse.geometry import FREE, WALL
from warehouse.layout import Layout
from warehouse.observe import BLOCKED_BIT, ObsArrays, Observer


@dataclass(frozen=True)
class SourcedLayout:
    """A layout with what the engine needs of it, made once by the source.

    Attributes:
        layout: the layout (zones, obstacles; no fixed vehicles or cargo needed).
        grid: ``(rows, cols)`` int8 occupancy codes (``warehouse.geometry``), as
            ``occupancy_grid(layout)`` gives.
        starts: ``(S, 2)`` ``(col, row)`` cells vehicles are drawn from.
        cargo: ``(C, 2)`` cells cargo is drawn from.
        max_steps: the episode's step limit on this layout.
        key: what the source rebuilds the same layout from (:meth:`LayoutSource.build`).
    """

    layout: Layout
    grid: np.ndarray
    starts: np.ndarray
    cargo: np.ndarray
    max_steps: int
    key: tuple[int, ...]


class LayoutSource(Protocol):
    """Where a :class:`ProceduralCore` gets its layouts: a function of the env's generator."""

    @property
    def max_shape(self) -> tuple[int, int]:
        """The largest ``(rows, cols)`` it makes (the engine's frame)."""
        ...

    def __call__(self, rng: np.random.Generator) -> SourcedLayout:
        """The next layout, drawn with ``rng`` only (so an env's seed replays it)."""
        ...

    def build(self, key: tuple[int, ...]) -> SourcedLayout:
        """The layout of a :attr:`SourcedLayout.key` again (to restore a snapshot)."""
        ...


CELL_MAJOR_BYTES = 1 << 28
"""Largest distance table also kept cell-major (:meth:`ProceduralCore.distances`)."""


class ProceduralObserver(Observer):
    """The lattice observation with each env's own size in the normalisations."""

    def __init__(self, num_envs: int, rows: int, cols: int, obs_radius: int, n_cargo: int,
                 nearest_cargo: int, shapes: np.ndarray, guidance: bool = False):
        super().__init__(num_envs, rows, cols, obs_radius, n_cargo, nearest_cargo, guidance)
        self.shapes = shapes

    def distance_scale(self, rows: slice | np.ndarray) -> np.ndarray:
        shape = self.shapes[rows]
        return (shape[:, 0] + shape[:, 1])[:, None, None]

    def offsets(
        self, state: ObsArrays, rows: slice | np.ndarray, cell: np.ndarray, near_idx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        shape = self.shapes[rows]
        env_rows, env_cols = shape[:, 0, None], shape[:, 1, None]
        target_cell = np.take_along_axis(state.cargo_cell[rows][:, None, :], near_idx, axis=2)
        t_row, t_col = np.divmod(target_cell, self.padded_cols)
        v_row, v_col = np.divmod(cell, self.padded_cols)
        return ((t_col - v_col[:, :, None]) / env_cols[:, :, None],
                (t_row - v_row[:, :, None]) / env_rows[:, :, None],
                (v_col - self.pad) / np.maximum(env_cols - 1, 1),
                (v_row - self.pad) / np.maximum(env_rows - 1, 1))


class ProceduralCore(WarehouseCore):
    """``num_envs`` lattice episodes, each on a fresh layout from ``source``.

    Its snapshot adds the per-env worlds (occupancy, sizes, step limits, distance fields)
    and each layout's source key, from which a restore rebuilds the layouts themselves.

    Args:
        source: the layout source (:class:`LayoutSource`).
        config: env options; ``n_vehicles`` and ``n_cargo`` are required.
        num_envs: batch size B.
    """

    STATE_FIELDS = (*WarehouseCore.STATE_FIELDS, "static", "static_bits", "shapes",
                    "max_steps", "layout_keys")

    def __init__(self, source: LayoutSource, config: EnvConfig, num_envs: int):
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        if config.motion != "lattice":
            raise ConfigError("procedural worlds run the lattice motion model only; drop "
                              f"motion={config.motion!r}")
        if config.n_vehicles is None or config.n_cargo is None:
            raise ConfigError("procedural worlds need n_vehicles=K and n_cargo=C")
        self.source, self.config, self.num_envs = source, config, num_envs
        self.n_vehicles, self.n_cargo = config.n_vehicles, config.n_cargo
        self.rows, self.cols = source.max_shape
        self._frame(self.rows, self.cols)
        self._check_sizes()
        self.static = np.full((num_envs, self.cells_per_env), WALL, dtype=np.int8)
        self.shapes = np.ones((num_envs, 2), dtype=np.int64)
        self.max_steps: np.ndarray = np.full(num_envs, config.max_steps, dtype=np.int64)
        self.layout_keys = np.full((num_envs, 3), -1, dtype=np.int64)
        self.layouts: list[Layout | None] = [None] * num_envs
        self.grids: list[np.ndarray | None] = [None] * num_envs
        self.geodesic = config.rewards.distance == "geodesic"
        self.paper_shaping = config.rewards.shaping == "paper"
        self.per_env_fields = self.geodesic
        self.by_cell: np.ndarray | None = None
        if self.geodesic:
            self.table = np.full(num_envs * self.n_cargo * self.cells_per_env, FAR,
                                 dtype=np.int16)
        self._allocate()

    def _check_sizes(self) -> None:
        """Refuse counts no layout of the source can hold, and engines this machine's memory
        cannot hold, before anything is allocated."""
        cells = self.rows * self.cols
        for name, count in (("n_vehicles", self.n_vehicles), ("n_cargo", self.n_cargo)):
            if count > cells:
                raise ConfigError(f"{name}={count} does not fit procedural worlds of at most "
                                  f"{self.rows} x {self.cols} = {cells} cells; lower it (or "
                                  "raise max_size)")
        # The distance fields (B x k x cells int16) dominate; the per-cell state arrays add
        # 5 bytes a cell, the vehicle-pair mask n^2.
        fields = 2 * self.n_cargo if self.config.rewards.distance == "geodesic" else 0
        need = self.num_envs * self.cells_per_env * (5 + fields) + self.n_vehicles ** 2
        check_memory(need, f"{self.num_envs} procedural envs of {self.rows} x {self.cols} "
                     f"cells with {self.n_cargo} cargoes", "use fewer envs (or episodes), "
                     "cargoes or a smaller max_size")

    @property
    def layout(self) -> Layout:  # type: ignore[override]
        """Env 0's current layout (:meth:`layout_of` for the others)."""
        return self.layout_of(0)

    def layout_of(self, env: int) -> Layout:
        layout = self.layouts[env]
        if layout is None:
            raise ConfigError(f"env {env} has no layout before its first reset")
        return layout

    def shape_of(self, env: int) -> tuple[int, int]:
        return int(self.shapes[env, 0]), int(self.shapes[env, 1])

    def static_of(self, env: int) -> np.ndarray:
        return self.static[env]

    def _make_observer(self) -> Observer:
        return ProceduralObserver(self.num_envs, self.rows, self.cols, self.pad, self.n_cargo,
                                  self.config.nearest_cargo, self.shapes, self.config.guidance)

    def _install(self, env: int, sourced: SourcedLayout) -> None:
        """Make ``sourced`` env ``env``'s world."""
        rows, cols = sourced.grid.shape
        if rows > self.rows or cols > self.cols:
            raise ConfigError(f"layout {sourced.layout.name!r} is {rows} x {cols} cells, larger "
                              f"than the source's declared maximum {self.rows} x {self.cols}")
        self.static[env] = self.pad_grid(sourced.grid)
        self.static_bits[env] = np.where(self.static[env] != FREE, BLOCKED_BIT, 0)
        self.layout_keys[env] = sourced.key
        self.shapes[env] = rows, cols
        self.max_steps[env] = sourced.max_steps
        self.layouts[env], self.grids[env] = sourced.layout, sourced.grid

    def _draw(self, envs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, k = self.n_vehicles, self.n_cargo
        vehicles = np.empty((len(envs), n), dtype=np.int64)
        cargo = np.empty((len(envs), k), dtype=np.int64)
        for j, env in enumerate(envs):
            rng = self.rngs[env]
            sourced = self.source(rng)
            self._install(int(env), sourced)
            starts, places = self.to_flat(sourced.starts), self.to_flat(sourced.cargo)
            if len(starts) < n or len(places) < k or len(np.union1d(starts, places)) < n + k:
                raise ConfigError(
                    f"layout {sourced.layout.name!r} has {len(starts)} start and {len(places)} "
                    f"cargo cells, too few for {n} vehicles and {k} cargoes"
                )
            vehicles[j], cargo[j] = draw_cells(rng, starts, places, n, k,
                                               np.array_equal(starts, places))
        return vehicles, cargo

    def _cargo_rows(self, envs: np.ndarray, cargo: np.ndarray) -> np.ndarray:
        k, cells = self.n_cargo, self.cells_per_env
        table = self.table.reshape(self.num_envs, k, cells)
        if self.by_cell is None and table.nbytes <= CELL_MAJOR_BYTES:
            self.by_cell = np.ascontiguousarray(table.transpose(0, 2, 1))
        for env, row in zip(envs, cargo, strict=True):
            grid = self.grids[env]
            assert grid is not None  # installed by _draw
            table[env] = self.distance_rows(grid == FREE, self.to_cells(row))
            if self.by_cell is not None:
                self.by_cell[env] = table[env].T
        return envs[:, None] * k + np.arange(k)

    def distances(self, rows: slice | np.ndarray) -> np.ndarray:
        """As :meth:`WarehouseCore.distances`, read from the cell-major copy of the fields:
        a vehicle's distances to every cargo are one short row, not one cache line of the
        ``B * k * cells`` table per cargo."""
        if self.by_cell is None:
            return super().distances(rows)
        env = np.arange(self.num_envs)[rows]
        return self.by_cell[env[:, None], self.cell[rows]].astype(np.int64)

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """As :meth:`WarehouseCore.restore`, then the cell-major copy of the fields refreshed
        and the layouts rebuilt from their keys."""
        super().restore(snapshot)
        if self.by_cell is not None:
            self.by_cell[:] = self.table.reshape(self.num_envs, self.n_cargo, -1).transpose(0, 2, 1)
        for env, key in enumerate(self.layout_keys):
            if key[0] >= 0:
                sourced = self.source.build(tuple(int(x) for x in key))
                self.layouts[env], self.grids[env] = sourced.layout, sourced.grid

    def _static_bits(self, envs: np.ndarray) -> np.ndarray:
        return self.static_bits[envs]

    def _codes(self, cells: np.ndarray) -> np.ndarray:
        return np.take_along_axis(self.static, cells, axis=1)

    def episode_shapes(self) -> np.ndarray:
        """``(B, 2)`` ``(rows, cols)`` of every env's current layout."""
        return self.shapes.copy()

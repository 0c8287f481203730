"""The continuous motion model: unicycle vehicles with float poses on the same batched engine.

A vehicle's pose is ``(x, y, heading)`` in metres and radians, in the layout's frame (``y``
grows downwards, so heading 0 faces east and ``+pi/2`` south). Actions
(``warehouse.actions``): 0 noop, 1 forward and 2 backward (``linear_step`` metres along the
heading), 3 turn left and 4 turn right (``angular_step_deg`` anticlockwise / clockwise on a
north-up map). Episodes start at the lattice model's cells (vehicles and cargo at cell
centres), heading east.

Collisions: a drive whose swept disc footprint touches an obstacle (box with yaw) or leaves
the walled world fails (the vehicle stays) with the obstacle or wall penalty; then every pair
of vehicles whose discs come closer than two radii while both move straight over the step
stays with the agent penalty, repeated until no pair is left (as the lattice model's vertex
and swap conflicts). A disc turns freely. All checks are the arrays of
:mod:`warehouse.collide`, which agree with the FCL world. A vehicle picks an uncollected
cargo when its centre passes within ``pick_radius`` of it during a step (the lower-indexed
vehicle when two reach one cargo at once).

Distances (shaping and observations), in cells: with ``geodesic`` the grid distance from
the vehicle's cell to the cargo's, and the straight-line distance once in the cargo's cell;
with ``manhattan`` the straight-line distance; ``assignment`` matches targets on these
distances too. Everything else (rewards, metrics, reset rules, observation windows over the
cell grid) is the lattice engine's; the observation adds the exact offsets to the observed
cargoes and the vehicle's own position, and the heading as ``(cos, sin)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from warehouse.actions import (
    BACKWARD,
    CONTINUOUS_ACTION_NAMES,
    FORWARD,
    TURN_LEFT,
    TURN_RIGHT,
)
from warehouse.collide import (
    BoxArrays,
    moving_discs_closest,
    outside_world,
    point_segment_distance,
    segment_box_distance,
    wrap_angle,
)
from warehouse.config import EnvConfig
from warehouse.core import WarehouseCore
from warehouse.distances import FAR
from warehouse.errors import ConfigError
from warehouse.layout import Layout, Point
from warehouse.observe import ObsArrays, Observer


@dataclass(frozen=True, slots=True)
class PoseArrays(ObsArrays):
    """The lattice engine's observed arrays and the continuous poses.

    Attributes:
        pose: ``(B, n, 3)`` vehicle poses ``(x, y, heading)`` in metres and radians.
        cargo_xy: ``(B, k, 2)`` cargo positions in metres.
    """

    pose: np.ndarray
    cargo_xy: np.ndarray


class ContinuousObserver(Observer):
    """The lattice observation with exact offsets and positions, plus ``(cos, sin)`` heading.

    Args:
        world_size: the layout's ``(width, height)`` in metres, which normalises positions.
        *args: the :class:`~warehouse.observe.Observer` arguments.
    """

    extra = 2

    def __init__(self, world_size: Point, *args: Any):
        super().__init__(*args)
        self.world_size = world_size

    def offsets(
        self, state: ObsArrays, rows: slice | np.ndarray, cell: np.ndarray, near_idx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        assert isinstance(state, PoseArrays)
        pose = state.pose[rows]
        width, height = self.world_size
        target = np.take_along_axis(
            state.cargo_xy[rows][:, None, :, :], near_idx[..., None], axis=2
        )
        return ((target[..., 0] - pose[:, :, None, 0]) / width,
                (target[..., 1] - pose[:, :, None, 1]) / height,
                pose[..., 0] / width, pose[..., 1] / height)

    def observe(self, state: ObsArrays, envs: np.ndarray | None = None) -> np.ndarray:
        assert isinstance(state, PoseArrays)
        out = super().observe(state, envs)
        rows: slice | np.ndarray = slice(None) if envs is None else np.asarray(envs, np.int64)
        heading = state.pose[rows][..., 2]
        out[:, :, self.base_size] = np.cos(heading)
        out[:, :, self.base_size + 1] = np.sin(heading)
        return out


class ContinuousCore(WarehouseCore):
    """State and step of ``num_envs`` continuous-motion episodes on one layout."""

    # ``start_xy`` is not state: each step sets it before reading it.
    STATE_FIELDS = (*WarehouseCore.STATE_FIELDS, "pose", "cargo_xy")
    # Fractional cells: an integer array would truncate the distances written at reset.
    distance_dtype = np.float64

    def __init__(self, layout: Layout, config: EnvConfig, num_envs: int):
        super().__init__(layout, config, num_envs)
        if config.pick_radius >= layout.cell_size / 2:
            raise ConfigError(
                f"pick_radius {config.pick_radius} must be below half the cell size "
                f"({layout.cell_size / 2}) so that a vehicle reaches one cargo at a time"
            )
        self.radius = layout.vehicle_radius
        self.cell_size = layout.cell_size
        self.boxes = BoxArrays(layout.obstacles)
        self.box_clearance = self._box_clearance()
        self.turn = math.radians(config.angular_step_deg)
        self.pose = np.zeros((num_envs, self.n_vehicles, 3), dtype=np.float64)
        self.start_xy = self.pose[..., :2]
        self.cargo_xy = np.zeros((num_envs, self.n_cargo, 2), dtype=np.float64)
        self.action_names = CONTINUOUS_ACTION_NAMES
        if self.geodesic:
            self._extend_table_into_blocked_cells()

    def _extend_table_into_blocked_cells(self) -> None:
        """Give blocked cells next to free ones a distance: a vehicle centre can stand in a
        cell whose centre is too close to a yawed obstacle for the footprint."""
        shape = (-1, self.rows + 2 * self.pad, self.padded_cols)
        table = self.table.reshape(shape).astype(np.int32)
        for _ in range(2):
            padded = np.pad(table, ((0, 0), (1, 1), (1, 1)), constant_values=FAR)
            neighbours = np.min(
                [
                    padded[:, 1 + dr : padded.shape[1] - 1 + dr, 1 + dc : padded.shape[2] - 1 + dc]
                    for dr in (-1, 0, 1)
                    for dc in (-1, 0, 1)
                    if dr or dc
                ],
                axis=0,
            )
            table = np.where(table >= FAR, np.minimum(neighbours + 1, FAR), table)
        self.table = table.astype(np.int16).ravel()

    def _box_clearance(self) -> np.ndarray:
        """Per flat padded cell, a lower bound on the distance from any of its points to any
        box: drives starting in a cell whose bound exceeds a step plus the radius skip the
        exact test (most drives, in the hot path)."""
        clearance = np.zeros(self.cells_per_env)
        if not self.boxes.count:
            clearance[:] = np.inf
            return clearance
        flat = self.to_flat(np.argwhere(np.ones((self.rows, self.cols)))[:, ::-1])
        centres = self.centres_of(flat)
        to_box = segment_box_distance(centres, centres, self.boxes).min(axis=1)
        clearance[flat] = to_box - self.cell_size * math.sqrt(0.5)
        return clearance

    # ------------------------------------------------------------------ coordinates
    def cells_of(self, xy: np.ndarray) -> np.ndarray:
        """Flat padded cells of ``(..., 2)`` points in metres."""
        col = np.clip(np.floor(xy[..., 0] / self.cell_size), 0, self.cols - 1).astype(np.int64)
        row = np.clip(np.floor(xy[..., 1] / self.cell_size), 0, self.rows - 1).astype(np.int64)
        return (row + self.pad) * self.padded_cols + col + self.pad

    def centres_of(self, flat: np.ndarray) -> np.ndarray:
        """``(..., 2)`` centres in metres of flat padded cells."""
        return (self.to_cells(flat) + 0.5) * self.cell_size

    def distances(self, rows: slice | np.ndarray) -> np.ndarray:
        """``(b, n, k)`` float distances in cells from the vehicles of the given envs."""
        offset = self.pose[rows][:, :, None, :2] - self.cargo_xy[rows][:, None, :, :]
        straight = np.hypot(offset[..., 0], offset[..., 1]) / self.cell_size
        if not self.geodesic:
            return straight
        grid = super().distances(rows)
        return np.where(grid == 0, straight, grid.astype(np.float64))

    # ------------------------------------------------------------------ motion
    def _place(self, envs: np.ndarray) -> None:
        self.pose[envs, :, :2] = self.centres_of(self.cell[envs])
        self.pose[envs, :, 2] = 0.0
        self.cargo_xy[envs] = self.centres_of(self.cargo_cell[envs])

    def _move(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        xy, heading = self.pose[..., :2], self.pose[..., 2]
        self.start_xy = xy
        drive = (actions == FORWARD).astype(np.float64) - (actions == BACKWARD)
        turn = (actions == TURN_RIGHT).astype(np.float64) - (actions == TURN_LEFT)
        step = drive * self.config.linear_step
        proposed = xy + step[..., None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        moving = drive != 0
        hit_obstacle = np.zeros_like(moving)
        near = np.flatnonzero(
            moving & (self.box_clearance[self.cell] < self.config.linear_step + self.radius)
        )
        if near.size:
            start, end = xy.reshape(-1, 2)[near], proposed.reshape(-1, 2)[near]
            clearance = segment_box_distance(start, end, self.boxes).min(axis=-1)
            hit_obstacle.reshape(-1)[near] = clearance < self.radius
        hit_wall = moving & ~hit_obstacle & outside_world(proposed, self.layout.size, self.radius)
        target = np.where((hit_obstacle | hit_wall)[..., None], xy, proposed)
        hit_agent = np.zeros_like(moving)
        if self.n_vehicles > 1:
            target, hit_agent = self._resolve_vehicle_conflicts_xy(xy, target)
        self.pose = np.concatenate(
            [target, wrap_angle(heading + turn * self.turn)[..., None]], axis=-1
        )
        return self.cells_of(target), hit_obstacle, hit_wall, hit_agent

    def _resolve_vehicle_conflicts_xy(
        self, start: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        hit = np.zeros(target.shape[:2], dtype=bool)
        for _ in range(self.n_vehicles):
            close = moving_discs_closest(start, target) < 2 * self.radius
            conflict = np.asarray((close & self._not_self).any(axis=2))
            if not conflict.any():
                break
            hit |= conflict
            target = np.where(conflict[..., None], start, target)
        return target, hit

    def _arrivals(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        near = np.zeros((self.num_envs, self.n_vehicles, self.n_cargo), dtype=bool)
        env, vehicle = np.nonzero((self.start_xy != self.pose[..., :2]).any(axis=-1))
        if env.size:  # only a drive picks: vehicles start apart from cargo, turns stay put
            reach = point_segment_distance(
                self.cargo_xy[env], self.start_xy[env, vehicle][:, None, :],
                self.pose[env, vehicle, None, :2],
            )
            near[env, vehicle] = (reach <= self.config.pick_radius) & self.alive[env]
        # One cargo, one vehicle: a cargo goes to the lowest-indexed vehicle reaching it.
        near &= np.cumsum(near, axis=1) == 1
        env_idx, _, cargo_idx = np.nonzero(near)
        return near.sum(axis=2), env_idx, cargo_idx

    # ------------------------------------------------------------------ reporting
    def _make_observer(self) -> Observer:
        return ContinuousObserver(
            self.layout.size, self.num_envs, self.rows, self.cols, self.pad, self.n_cargo,
            self.config.nearest_cargo, self.config.guidance,
        )

    def _observed(self) -> PoseArrays:
        return PoseArrays(
            self.layer, self.cell, self.cargo_cell, self.near_idx, self.near_dist, self.left,
            *self._fields(), self.pose, self.cargo_xy,
        )

    def positions(self) -> np.ndarray:
        """``(B, n, 2)`` vehicle positions ``(x, y)`` in metres."""
        return self.pose[..., :2].copy()

    def poses(self) -> np.ndarray:
        """``(B, n, 3)`` vehicle poses ``(x, y, heading)``."""
        return self.pose.copy()

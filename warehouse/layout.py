"""Warehouse layouts: immutable geometry in metres.

Coordinates follow the MovingAI map files and images: ``x`` runs along columns, ``y`` along
rows and grows downwards. The cell of a point is ``(floor(x / cell_size), floor(y /
cell_size))`` as ``(col, row)``; cell ``(c, r)`` is centred at ``((c + .5) * cell_size, (r +
.5) * cell_size)``. The world ``[0, width] x [0, height]`` is enclosed by walls.

The file loaders (YAML/JSON layouts, MovingAI ``.map`` grids) live in
:mod:`warehouse.loaders`; this module imports nothing that needs a layout, so geometry and
validation can depend on it one way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Point = tuple[float, float]
Cell = tuple[int, int]
"""A lattice cell ``(col, row)``."""


@dataclass(frozen=True)
class Box:
    """A box obstacle.

    Attributes:
        center: centre ``(x, y)`` in metres.
        size: extent ``(sx, sy)`` in metres along its own axes, before rotation.
        yaw_deg: rotation about the vertical axis in degrees (counter-clockwise in x-y).
    """

    center: Point
    size: Point
    yaw_deg: float = 0.0

    def corners(self) -> np.ndarray:
        """The four corners as a ``(4, 2)`` array in metres."""
        half = np.array(self.size) / 2.0
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
        yaw = math.radians(self.yaw_deg)
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        return local @ rot.T + np.array(self.center)


@dataclass(frozen=True)
class Layout:
    """A warehouse: world size, walls, box obstacles, cargo spots and vehicle starts.

    Attributes:
        name: short identifier, used in dataset ids and logs.
        size: world ``(width, height)`` in metres; both multiples of ``cell_size``.
        cell_size: edge of a lattice cell in metres.
        vehicle_radius: radius of the disc footprint of every vehicle, metres.
        obstacles: box obstacles (racks, pillars).
        cargo: cargo positions in metres (each in its own free cell).
        vehicles: vehicle start positions in metres (each in its own free cell).
        wall_thickness: thickness of the enclosing walls (outside the world), metres.
        start_zone: cells ``(col, row)`` that vehicle starts are drawn from when positions are
            randomised, sorted; None: every free cell.
        cargo_zone: cells that cargo is drawn from, sorted; None: every free cell.
        drop_zone: cells where lifelong tasks deliver (``EnvConfig.task="lifelong"``),
            sorted; None: the start zone's cells.
        source: where the layout came from (a file path or ``"<builtin>"``), for messages.
    """

    name: str
    size: Point
    cell_size: float = 1.0
    vehicle_radius: float = 0.3
    obstacles: tuple[Box, ...] = ()
    cargo: tuple[Point, ...] = ()
    vehicles: tuple[Point, ...] = ()
    wall_thickness: float = 0.5
    start_zone: tuple[Cell, ...] | None = None
    cargo_zone: tuple[Cell, ...] | None = None
    drop_zone: tuple[Cell, ...] | None = None
    source: str = field(default="<builtin>", compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        """Lattice shape ``(rows, cols)``."""
        return round(self.size[1] / self.cell_size), round(self.size[0] / self.cell_size)

    def cell_of(self, point: Point) -> tuple[int, int]:
        """The ``(col, row)`` cell containing a point in metres."""
        return math.floor(point[0] / self.cell_size), math.floor(point[1] / self.cell_size)

    def cell_center(self, col: int, row: int) -> Point:
        """The centre of cell ``(col, row)`` in metres."""
        return (col + 0.5) * self.cell_size, (row + 0.5) * self.cell_size

    def cargo_cells(self) -> np.ndarray:
        """Cargo cells as an ``(n_cargo, 2)`` int array of ``(col, row)``."""
        return np.array([self.cell_of(p) for p in self.cargo], dtype=np.int64).reshape(-1, 2)

    def vehicle_cells(self) -> np.ndarray:
        """Vehicle start cells as an ``(n_vehicles, 2)`` int array of ``(col, row)``."""
        return np.array([self.cell_of(p) for p in self.vehicles], dtype=np.int64).reshape(-1, 2)

    def replace_agents(self, vehicles: np.ndarray, cargo: np.ndarray) -> Layout:
        """A copy with vehicles and cargo moved to the centres of the given ``(col, row)`` cells."""
        return self.with_agents(
            [self.cell_center(int(c), int(r)) for c, r in vehicles],
            [self.cell_center(int(c), int(r)) for c, r in cargo],
        )

    def with_agents(self, vehicles: Any, cargo: Any) -> Layout:
        """A copy with vehicles and cargo at the given ``(x, y)`` points in metres."""
        return Layout(
            name=self.name,
            size=self.size,
            cell_size=self.cell_size,
            vehicle_radius=self.vehicle_radius,
            obstacles=self.obstacles,
            cargo=tuple((float(x), float(y)) for x, y in cargo),
            vehicles=tuple((float(x), float(y)) for x, y in vehicles),
            wall_thickness=self.wall_thickness,
            start_zone=self.start_zone,
            cargo_zone=self.cargo_zone,
            drop_zone=self.drop_zone,
            source=self.source,
        )

"""The continuous env's vehicle as the planners see it: unicycle steps and their collisions."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.errors import InstanceError
from warehouse.collide import BoxArrays, outside_world, point_segment_distance, segment_box_distance
from warehouse.layout import Layout
from warehouse.scenarios import EnvConfig

Disc = tuple[float, float, float]
"""A circular obstacle ``(x, y, radius)`` in metres (a vehicle parked or waiting)."""


@dataclass(frozen=True)
class Unicycle:
    """The motion primitives of the continuous env and the footprint that sweeps them.

    Attributes:
        linear_step: metres per forward or backward action.
        angular_step: radians per turn action.
        radius: the disc footprint's radius.
        pick_radius: how close the centre must pass to a cargo to pick it.
    """

    linear_step: float
    angular_step: float
    radius: float
    pick_radius: float

    @classmethod
    def of(cls, layout: Layout, config: EnvConfig) -> Unicycle:
        """The vehicle of a continuous env on ``layout`` with ``config``."""
        return cls(config.linear_step, math.radians(config.angular_step_deg),
                   layout.vehicle_radius, config.pick_radius)

    @property
    def headings(self) -> int:
        """Number of headings reachable from heading 0 by turns."""
        count = 2 * math.pi / self.angular_step
        if abs(count - round(count)) > 1e-9:
            raise InstanceError(
                f"angular step {math.degrees(self.angular_step)} deg does not divide 360; "
                "the tracker needs a finite set of headings"
            )
        return round(count)


class FreeSpace:
    """Swept-disc checks against a layout's boxes, walls and extra discs (numpy, batched)."""

    def __init__(self, layout: Layout, radius: float, discs: tuple[Disc, ...] = ()):
        self.layout, self.radius = layout, radius
        self.boxes = BoxArrays(layout.obstacles)
        self.discs = np.array(discs, dtype=np.float64).reshape(-1, 3)

    def clear(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Whether the footprint swept along each segment ``start -> end`` ``(..., 2)`` is free."""
        ok = ~(outside_world(start, self.layout.size, self.radius)
               | outside_world(end, self.layout.size, self.radius))
        if self.boxes.count:
            ok &= segment_box_distance(start, end, self.boxes).min(axis=-1) >= self.radius
        if len(self.discs):
            gap = point_segment_distance(self.discs[:, :2], start[..., None, :], end[..., None, :])
            ok &= (gap >= self.discs[:, 2] + self.radius).all(axis=-1)
        return ok

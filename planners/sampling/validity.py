"""Validity of vehicle positions and sweeps: the layout's FCL world plus static discs.

A position is valid when the vehicle's disc footprint touches neither obstacle nor wall
(:meth:`~warehouse.geometry.CollisionWorld.footprint` is ``FREE``) and its centre is farther
than ``radius + vehicle_radius`` from every static disc ``(x, y, radius)`` (parked vehicles).
A straight sweep is valid when FCL's capsule query
(:meth:`~warehouse.geometry.CollisionWorld.segment`) is ``FREE`` and the segment keeps that
distance from every disc, so straight motions are checked exactly, not by sampling.

:func:`provably_disconnected` is the cheap, conservative infeasibility test: it only answers
True when no valid path can join the two points.
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np

from warehouse.distances import reachable_from
from warehouse.geometry import FREE, OBSTACLE, CollisionWorld, occupancy_grid
from warehouse.layout import Layout, Point

_FCL_MARGIN = 1e-3
"""Fraction of the vehicle radius given up to FCL's tolerance in the conservative grid."""


class FootprintChecker:
    """FCL-backed validity of footprints and straight sweeps.

    Args:
        layout: the world (obstacles, walls, vehicle radius).
        discs: ``(D, 3)`` static disc obstacles ``(x, y, radius)`` in metres.

    Attributes:
        world: the FCL world; ``world.queries`` counts FCL queries.
        checks: number of position checks answered by :meth:`free`.
    """

    def __init__(self, layout: Layout, discs: np.ndarray):
        self.world = CollisionWorld(layout)
        self.discs = tuple(
            (float(x), float(y), float(r) + layout.vehicle_radius) for x, y, r in discs
        )
        self.checks = 0
        # OMPL's PRM calls back from two threads; FCL's reused footprint object is shared.
        self._lock = threading.Lock()

    def free(self, x: float, y: float) -> bool:
        """True when the footprint centred at ``(x, y)`` is valid."""
        self.checks += 1
        with self._lock:
            if self.world.footprint(x, y) != FREE:
                return False
        return all(math.hypot(x - cx, y - cy) > clear for cx, cy, clear in self.discs)

    def segment_free(self, start: Point, end: Point) -> bool:
        """True when the footprint swept along the segment ``start -> end`` is valid."""
        with self._lock:
            if self.world.segment(start, end) != FREE:
                return False
        return all(_segment_distance(start, end, (cx, cy)) > clear for cx, cy, clear in self.discs)

    def problem(self, x: float, y: float) -> str | None:
        """What makes ``(x, y)`` invalid, in words, or None when it is valid."""
        w, h = self.world.layout.size
        if not (0.0 <= x <= w and 0.0 <= y <= h):
            return f"it lies outside the world [0, {w:g}] x [0, {h:g}]"
        with self._lock:
            code = self.world.footprint(x, y)
        if code != FREE:
            return f"the footprint hits {'an obstacle' if code == OBSTACLE else 'a wall'}"
        for i, (cx, cy, clear) in enumerate(self.discs):
            if math.hypot(x - cx, y - cy) <= clear:
                return f"the footprint overlaps static disc {i} at ({cx:g}, {cy:g})"
        return None

    def first_blocked(self, points: np.ndarray) -> int | None:
        """Index ``i`` of the first segment ``points[i] -> points[i + 1]`` that is not valid."""
        xy = [(float(p[0]), float(p[1])) for p in points]
        if len(xy) == 1:
            return None if self.free(*xy[0]) else 0
        for i, (a, b) in enumerate(zip(xy, xy[1:], strict=False)):
            if not self.segment_free(a, b):
                return i
        return None


def _segment_distance(a: Point, b: Point, p: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    norm = dx * dx + dy * dy
    t = 0.0 if norm == 0.0 else min(1.0, max(0.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / norm))
    return math.hypot(a[0] + t * dx - p[0], a[1] + t * dy - p[1])


def provably_disconnected(layout: Layout, discs: np.ndarray, start: Point, goal: Point) -> bool:
    """True only if no valid path joins ``start`` to ``goal`` (both valid positions).

    The world is cut into square cells of side ``h`` (a fraction of ``cell_size``); a cell is
    *surely blocked* when every point of the closed cell is invalid, which holds when a
    footprint of radius ``vehicle_radius - h / sqrt(2)`` at its centre already collides
    (:func:`~warehouse.geometry.occupancy_grid` of that finer, thinner layout) or its centre
    is that close to a static disc. A valid path only crosses cells that are not surely
    blocked, moving between cells that share an edge (a path through a cell corner also
    touches the two cells beside it), so if the goal's cell is not 4-connected to the start's
    over those cells (:func:`~warehouse.distances.reachable_from`) no path exists. When
    unsure (a world size off the finer lattice), the answer is False.
    """
    radius = layout.vehicle_radius
    k = math.ceil(math.sqrt(2.0) * layout.cell_size / radius)  # so h / sqrt(2) <= radius / 2
    h = layout.cell_size / k
    cols, rows = layout.size[0] / h, layout.size[1] / h
    if abs(cols - round(cols)) > 1e-6 or abs(rows - round(rows)) > 1e-6:
        return False
    slack = h / math.sqrt(2.0) + _FCL_MARGIN * radius
    blocked = occupancy_grid(replace(layout, cell_size=h, vehicle_radius=radius - slack)) != FREE
    if len(discs):
        cy, cx = (np.mgrid[0 : blocked.shape[0], 0 : blocked.shape[1]] + 0.5) * h
        for x, y, r in discs:
            blocked = blocked | (np.hypot(cx - x, cy - y) <= r + radius - slack)
    cells = [
        (min(int(p[0] // h), blocked.shape[1] - 1), min(int(p[1] // h), blocked.shape[0] - 1))
        for p in (start, goal)
    ]
    if any(blocked[r, c] for c, r in cells):
        return False  # a valid point in a surely blocked cell: FCL's tolerance; do not guess
    reach = reachable_from(~blocked, np.array(cells[:1]))
    return not bool(reach[cells[1][1], cells[1][0]])

"""Collision geometry: the FCL world of a layout, and the occupancy grid derived from it.

This module is the one owner of collision checks. :class:`CollisionWorld` holds the layout's
box obstacles (with yaw) and its four enclosing walls as python-fcl objects in broad-phase
managers and answers point, footprint (disc) and swept-segment (capsule) queries. The 2-D
world is modelled as a unit-thick slab: boxes and walls span ``z`` in ``[-0.5, 0.5]``, the disc
footprint is a cylinder over the same span and a swept disc is a capsule lying in ``z = 0``,
so every 3-D intersection is exactly the 2-D one.

:func:`occupancy_grid` rasterises a layout: a cell is blocked iff the vehicle footprint
centred on it collides, as FCL decides; obstacles take precedence over walls for the kind.

FCL only ever sees layouts within :func:`bounds_problem`'s limits (``MIN_LENGTH`` to
``MAX_LENGTH`` metres, at most ``MAX_BOXES`` boxes and ``MAX_CELLS`` cells):
:class:`CollisionWorld` refuses others.
"""

from __future__ import annotations

import math
from functools import lru_cache
from numbers import Real
from typing import cast

import fcl
import numpy as np

from warehouse.errors import LayoutError
from warehouse.layout import Box, Layout, Point

FREE = 0
"""Grid code of a free cell."""
OBSTACLE = 1
"""Grid code of a cell whose footprint touches an obstacle."""
WALL = 2
"""Grid code of a cell whose footprint touches a wall (also used for the padding outside)."""

_SLAB = 1.0

MAX_LENGTH = 10_000.0
"""Largest world side, cell size, vehicle radius, wall thickness or box side (and box centre
coordinate), in metres. FCL computes in doubles with absolute tolerances, so geometry far
beyond a warehouse's scale loses the precision the cell tests need: a 1e20 m wall blocks
free cells and a 1e300 m one crashes FCL."""
MIN_LENGTH = 1e-3
"""Smallest cell size, vehicle radius, wall thickness or box side, in metres: FCL's and the
validators' tolerances are about 1e-9 m, a millionth of this."""
MAX_YAW_DEG = 360.0
"""Largest box yaw in absolute value, in degrees (one full turn either way)."""
MAX_CELLS = 1_000_000
"""Most cells a world may have (1,000 x 1,000, say): the occupancy grid costs one FCL query
per cell (about 5 us), so this bounds rasterising to seconds; the largest MovingAI map of
the MAPF benchmark (orz900d, 1491 x 656) fits."""


MAX_BOXES = 100_000
"""Most box obstacles a layout may have (explicit boxes plus a grid's or map's row runs).
Every box is checked and handed to FCL one by one; the benchmark maps in ``../shared/data``
need at most 566 runs, while a 1,000 x 1,000 grid with 30 % of its cells blocked at random
makes 210,000."""


def boxes_count_problem(what: str, count: int) -> str | None:
    """Why ``count`` boxes (of ``what``) are too many (over ``MAX_BOXES``), or None."""
    if count <= MAX_BOXES:
        return None
    return (
        f"{what} makes {count:,} boxes, more than the {MAX_BOXES:,} allowed; merge boxes, "
        "block whole runs of cells or use larger cells"
    )


def cells_problem(rows: int, cols: int) -> str | None:
    """Why a ``rows x cols`` world is too large (over ``MAX_CELLS``), or None."""
    if rows * cols <= MAX_CELLS:
        return None
    return (
        f"the world has {cols} x {rows} = {rows * cols:,} cells, more than the {MAX_CELLS:,} "
        "allowed; use larger cells or a smaller world"
    )


def _range_problem(name: str, value: object, low: float, high: float, unit: str) -> str | None:
    # A NaN fails the comparison too, and a Real compares exactly (also a 400-digit int).
    real = isinstance(value, Real) and not isinstance(value, bool)
    if real and low <= cast(float, value) <= high:
        return None
    return f"{name} must be a number in [{low:g}, {high:g}]{unit}, got {value!r}"


def length_problem(name: str, value: object) -> str | None:
    """Why ``value`` is not a length in ``[MIN_LENGTH, MAX_LENGTH]`` metres, or None."""
    return _range_problem(name, value, MIN_LENGTH, MAX_LENGTH, " m")


_BOX_FIELDS = (
    ("center[0]", -MAX_LENGTH, MAX_LENGTH, " m"),
    ("center[1]", -MAX_LENGTH, MAX_LENGTH, " m"),
    ("size[0]", MIN_LENGTH, MAX_LENGTH, " m"),
    ("size[1]", MIN_LENGTH, MAX_LENGTH, " m"),
    ("yaw", -MAX_YAW_DEG, MAX_YAW_DEG, " deg"),
)


def _boxes_problem(boxes: tuple[Box, ...]) -> tuple[str, str] | None:
    rows = [(*b.center, *b.size, b.yaw_deg) for b in boxes]
    try:
        table = np.array(rows, dtype=np.float64).reshape(-1, len(_BOX_FIELDS))
        low, high = np.array([(f[1], f[2]) for f in _BOX_FIELDS]).T
        if ((low <= table) & (table <= high)).all():
            return None  # the common case, vectorised: maps have thousands of boxes
    except (TypeError, ValueError):
        pass
    for i, row in enumerate(rows):
        for value, (name, lo, hi, unit) in zip(row, _BOX_FIELDS, strict=True):
            problem = _range_problem(f"obstacles[{i}].{name}", value, lo, hi, unit)
            if problem is not None:
                return f"obstacles[{i}].{name}", problem
    return None


def bounds_problem(layout: Layout) -> tuple[str, str] | None:
    """The first number of a layout outside the limits FCL is trusted with, as ``(field path,
    problem)``, or None: lengths in ``[MIN_LENGTH, MAX_LENGTH]`` m, box centres within
    ``MAX_LENGTH`` m of the origin, yaws within ``MAX_YAW_DEG``, at most ``MAX_BOXES`` boxes
    and ``MAX_CELLS`` cells."""
    lengths = {
        "size[0]": layout.size[0],
        "size[1]": layout.size[1],
        "cell_size": layout.cell_size,
        "vehicle_radius": layout.vehicle_radius,
        "wall_thickness": layout.wall_thickness,
    }
    for path, value in lengths.items():
        problem = length_problem(path, value)
        if problem is not None:
            return path, problem
    too_many = boxes_count_problem("the layout", len(layout.obstacles))
    if too_many is not None:
        return "obstacles", too_many
    boxes = _boxes_problem(layout.obstacles)
    if boxes is not None:
        return boxes
    cells = cells_problem(*layout.shape)
    return None if cells is None else ("size", cells)


def _rotation_z(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _box_object(box: Box) -> fcl.CollisionObject:
    geom = fcl.Box(box.size[0], box.size[1], _SLAB)
    tf = fcl.Transform(_rotation_z(math.radians(box.yaw_deg)), np.array([*box.center, 0.0]))
    return fcl.CollisionObject(geom, tf)


def wall_boxes(layout: Layout) -> tuple[Box, ...]:
    """The four enclosing walls as boxes just outside ``[0, width] x [0, height]``."""
    w, h = layout.size
    t = layout.wall_thickness
    return (
        Box(center=(w / 2, -t / 2), size=(w + 2 * t, t)),
        Box(center=(w / 2, h + t / 2), size=(w + 2 * t, t)),
        Box(center=(-t / 2, h / 2), size=(t, h)),
        Box(center=(w + t / 2, h / 2), size=(t, h)),
    )


def _manager(boxes: tuple[Box, ...]) -> fcl.DynamicAABBTreeCollisionManager:
    manager = fcl.DynamicAABBTreeCollisionManager()
    if boxes:
        manager.registerObjects([_box_object(b) for b in boxes])
    manager.setup()
    return manager


class CollisionWorld:
    """FCL collision queries against a layout's obstacles and walls.

    Args:
        layout: the layout whose obstacles and walls make up the world.

    A query returns the grid code of what it hits: ``OBSTACLE``, ``WALL`` or ``FREE``.

    Raises:
        LayoutError: if a number of the layout is outside :func:`bounds_problem`'s limits.
    """

    def __init__(self, layout: Layout):
        problem = bounds_problem(layout)
        if problem is not None:
            raise LayoutError(f"{layout.source}: {problem[1]}")
        self.layout = layout
        self._obstacles = _manager(layout.obstacles)
        self._walls = _manager(wall_boxes(layout))
        self._has_obstacles = bool(layout.obstacles)
        self._disc = fcl.CollisionObject(
            fcl.Cylinder(layout.vehicle_radius, _SLAB), fcl.Transform()
        )
        self._point = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform())
        self.queries = 0

    def _hit(self, obj: fcl.CollisionObject, walls: bool = True) -> int:
        self.queries += 1
        if self._has_obstacles:
            data = fcl.CollisionData(request=fcl.CollisionRequest())
            self._obstacles.collide(obj, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                return OBSTACLE
        if not walls:
            return FREE
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        self._walls.collide(obj, data, fcl.defaultCollisionCallback)
        return WALL if data.result.is_collision else FREE

    def point(self, x: float, y: float) -> int:
        """What the point ``(x, y)`` lies in."""
        self._point.setTranslation(np.array([x, y, 0.0]))
        return self._hit(self._point)

    def footprint(self, x: float, y: float, walls: bool = True) -> int:
        """What the vehicle's disc footprint centred at ``(x, y)`` touches (obstacles only,
        ``FREE`` or ``OBSTACLE``, when ``walls`` is False)."""
        self._disc.setTranslation(np.array([x, y, 0.0]))
        return self._hit(self._disc, walls)

    def segment(self, start: Point, end: Point) -> int:
        """What the footprint touches when swept along the straight segment ``start -> end``."""
        dx, dy = end[0] - start[0], end[1] - start[1]
        length = math.hypot(dx, dy)
        if length < 1e-12:
            return self.footprint(*start)
        # An FCL capsule's axis is z; tip it into the plane, then turn it along the segment.
        tilt = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        rotation = _rotation_z(math.atan2(dy, dx)) @ tilt
        centre = np.array([(start[0] + end[0]) / 2, (start[1] + end[1]) / 2, 0.0])
        capsule = fcl.CollisionObject(
            fcl.Capsule(self.layout.vehicle_radius, length), fcl.Transform(rotation, centre)
        )
        return self._hit(capsule)


_MARGIN = 1e-6
"""Metres by which the rasteriser's shortcuts stay clear of a box's edge, a thousand times
FCL's tolerances, so that FCL would decide every skipped cell the same way."""


def box_corners(boxes: tuple[Box, ...]) -> np.ndarray:
    """``(N, 4, 2)`` corners of many boxes at once, as :meth:`Box.corners` gives each."""
    if not boxes:
        return np.zeros((0, 4, 2))
    table = np.array([(*b.center, *b.size, b.yaw_deg) for b in boxes], dtype=np.float64)
    yaw = np.radians(table[:, 4])
    cos, sin = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (table[:, None, 2:4] / 2.0)
    x = local[..., 0] * cos - local[..., 1] * sin + table[:, None, 0]
    y = local[..., 0] * sin + local[..., 1] * cos + table[:, None, 1]
    return np.stack([x, y], axis=-1)


def range_mask(shape: tuple[int, int], low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` bool: the union of the inclusive cell ranges ``low..high`` (``(N, 2)``
    ``(col, row)`` arrays, clipped to the world), by summed corner marks: one pass over the
    world however many ranges overlap (filling each would cost its area)."""
    rows, cols = shape
    low = np.clip(low, 0, (cols, rows))
    high = np.clip(high + 1, 0, (cols, rows))
    keep = (low < high).all(axis=1)
    low, high = low[keep], high[keep]
    marks = np.zeros((rows + 1, cols + 1), dtype=np.int64)
    for r, c, sign in ((low, low, 1), (low, high, -1), (high, low, -1), (high, high, 1)):
        np.add.at(marks, (r[:, 1], c[:, 0]), sign)
    return marks.cumsum(axis=0).cumsum(axis=1)[:rows, :cols] > 0


def _shortcuts(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, cols)`` masks ``(near, inside)``: cells whose footprint's bounding square
    comes within ``_MARGIN`` of some box's bounding box (the only ones FCL can find touching
    an obstacle), and cells centred more than ``_MARGIN`` inside an unrotated box (FCL
    finds those touching it, as the disc's centre is in the box)."""
    cs, radius = layout.cell_size, layout.vehicle_radius
    corners = box_corners(layout.obstacles)
    low, high = corners.min(axis=1), corners.max(axis=1)  # (N, 2) x, y
    reach = radius + _MARGIN
    near = range_mask(layout.shape, np.ceil((low - reach) / cs - 0.5).astype(np.int64),
                 np.floor((high + reach) / cs - 0.5).astype(np.int64))
    square = np.array([b.yaw_deg == 0.0 for b in layout.obstacles], dtype=bool)
    inside = range_mask(layout.shape,
                   np.floor((low[square] + _MARGIN) / cs - 0.5).astype(np.int64) + 1,
                   np.ceil((high[square] - _MARGIN) / cs - 0.5).astype(np.int64) - 1)
    return near, inside


@lru_cache(maxsize=64)
def occupancy_grid(layout: Layout) -> np.ndarray:
    """The ``(rows, cols)`` int8 grid of ``FREE``/``OBSTACLE``/``WALL`` codes of a layout.

    FCL decides every cell it could find touching something: the cells whose footprint
    reaches the world's edge (the walls') and the cells near a box; the others are
    ``FREE``, and cells centred deep inside an unrotated box ``OBSTACLE``, without a query
    (a map's obstacles cost a few queries instead of one per cell).

    Cached per layout (layouts are immutable and hashable); the returned array is read-only.
    """
    world = CollisionWorld(layout)
    rows, cols = layout.shape
    grid = np.zeros((rows, cols), dtype=np.int8)
    near, inside = _shortcuts(layout)
    grid[inside] = OBSTACLE
    # The walls lie outside the world, so only footprints reaching its edge can touch them.
    depth = max(1, math.floor((layout.vehicle_radius + _MARGIN) / layout.cell_size - 0.5) + 1)
    ring = np.ones((rows, cols), dtype=bool)
    ring[depth:-depth, depth:-depth] = False
    for r, c in np.argwhere((near | ring) & ~inside).tolist():
        grid[r, c] = world.footprint(*layout.cell_center(c, r), walls=bool(ring[r, c]))
    grid.setflags(write=False)
    return grid

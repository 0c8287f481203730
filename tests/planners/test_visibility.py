"""Visibility-graph shortest paths against hand-computed cases and FCL."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners.sampling import visibility_shortest_path
from planners.sampling.visibility import ARC_SEGMENTS, _roadmap, grown_polygon
from warehouse.geometry import FREE, CollisionWorld
from warehouse.layout import Box, Layout


def _layout(*boxes: Box, size=(10.0, 10.0)) -> Layout:
    return Layout(name="vis", size=size, obstacles=boxes, vehicles=((1.0, 1.0),),
                  cargo=((9.0, 9.0),))


def _fcl_clear(layout: Layout, points: np.ndarray) -> bool:
    world = CollisionWorld(layout)
    return all(world.segment(tuple(a), tuple(b)) == FREE
               for a, b in zip(points, points[1:], strict=False))


def test_empty_world_is_a_straight_line():
    length, points = visibility_shortest_path(_layout(), (1.0, 2.0), (8.0, 9.0))
    assert length == pytest.approx(math.hypot(7.0, 7.0), abs=1e-12)
    np.testing.assert_allclose(points, [[1.0, 2.0], [8.0, 9.0]])
    assert not points.flags.writeable


@pytest.mark.parametrize("far", [(), (Box((9.0, 1.0), (0.5, 0.5)), Box((1.0, 9.0), (0.5, 1.0)))])
def test_detour_around_one_box_matches_the_analytic_length(far):
    # Square [4, 6]^2, disc radius r = 0.3, start and goal level with its centre: the path
    # is tangent to the rounded corner at (4, 6), runs along y = 6 + r, and mirrors back.
    # Boxes far off the path must change nothing.
    r = 0.3
    layout = _layout(Box((5.0, 5.0), (2.0, 2.0)), *far)
    d = math.hypot(3.0, 1.0)  # start (1, 5) to the corner centre (4, 6)
    arc = r * (math.atan2(1.0, 3.0) + math.asin(r / d))
    exact = 2 * (math.sqrt(d * d - r * r) + arc) + 2.0
    length, points = visibility_shortest_path(layout, (1.0, 5.0), (9.0, 5.0))
    assert exact - 1e-9 <= length <= exact + 1e-3
    assert _fcl_clear(layout, points)


def test_rotated_box_matches_its_axis_aligned_twin():
    tall = _layout(Box((5.0, 5.0), (1.0, 4.0)))
    turned = _layout(Box((5.0, 5.0), (4.0, 1.0), 90.0))
    a = visibility_shortest_path(tall, (2.0, 3.0), (8.0, 6.0))
    b = visibility_shortest_path(turned, (2.0, 3.0), (8.0, 6.0))
    assert a is not None and b is not None and a[0] == pytest.approx(b[0], abs=1e-9)
    diamond = _layout(Box((5.0, 5.0), (2.0, 2.0), 45.0))
    length, points = visibility_shortest_path(diamond, (1.0, 5.0), (9.0, 5.0))
    assert length > 8.0 and _fcl_clear(diamond, points)


def test_overlapping_boxes_behave_as_their_union():
    union = _layout(Box((5.0, 5.0), (4.0, 2.0)))
    pieces = _layout(Box((4.5, 5.0), (3.0, 2.0)), Box((5.5, 5.0), (3.0, 2.0)))
    a = visibility_shortest_path(union, (1.0, 5.5), (9.0, 4.0))
    b = visibility_shortest_path(pieces, (1.0, 5.5), (9.0, 4.0))
    assert a is not None and b is not None and a[0] == pytest.approx(b[0], abs=1e-9)
    # vertices buried in the other polygon are not graph nodes
    assert len(_roadmap(pieces).nodes) < 2 * 4 * ARC_SEGMENTS


def test_grown_polygon_hugs_the_rounded_box():
    # Convex sets nest iff their support functions do: compare them in 720 directions.
    box, r = Box((1.0, 2.0), (2.0, 1.0), 30.0), 0.3
    polygon = grown_polygon(box.corners(), r)
    excess = r / math.cos(math.pi / (4 * ARC_SEGMENTS)) - r
    for angle in np.linspace(0, 2 * math.pi, 720, endpoint=False):
        n = np.array([math.cos(angle), math.sin(angle)])
        rounded = (box.corners() @ n).max() + r
        assert rounded - 1e-9 <= (polygon @ n).max() <= rounded + excess + 1e-9


def test_no_path_cases_return_none():
    wall = _layout(Box((5.0, 2.5), (1.0, 5.0)), Box((5.0, 7.5), (1.0, 5.0)))
    assert visibility_shortest_path(wall, (2.0, 5.0), (8.0, 5.0)) is None
    narrow = _layout(Box((5.0, 2.2), (1.0, 4.4)), Box((5.0, 7.8), (1.0, 4.4)))  # 1.2 m gap
    found = visibility_shortest_path(narrow, (2.0, 5.0), (8.0, 5.0))
    assert found is not None and _fcl_clear(narrow, found[1])
    single = _layout(Box((5.0, 5.0), (2.0, 2.0)))
    assert visibility_shortest_path(single, (5.0, 5.0), (8.0, 5.0)) is None  # start inside
    assert visibility_shortest_path(single, (0.1, 5.0), (8.0, 5.0)) is None  # against a wall
    assert visibility_shortest_path(single, (2.0, 5.0), (2.0, 5.0))[0] == 0.0

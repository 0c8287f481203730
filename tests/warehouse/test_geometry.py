"""FCL geometry against brute-force plane geometry."""

from __future__ import annotations

import math

import numpy as np

from warehouse.geometry import FREE, OBSTACLE, WALL, CollisionWorld, occupancy_grid
from warehouse.layout import Box, Layout


def disc_hits_box(x: float, y: float, radius: float, box: Box) -> bool:
    """Exact disc-rectangle overlap: the distance from the centre to the rotated box."""
    yaw = math.radians(box.yaw_deg)
    dx, dy = x - box.center[0], y - box.center[1]
    local_x = math.cos(yaw) * dx + math.sin(yaw) * dy
    local_y = -math.sin(yaw) * dx + math.cos(yaw) * dy
    hx, hy = box.size[0] / 2, box.size[1] / 2
    nearest_x, nearest_y = min(max(local_x, -hx), hx), min(max(local_y, -hy), hy)
    return math.hypot(local_x - nearest_x, local_y - nearest_y) <= radius


def random_layout(rng: np.random.Generator, radius: float = 0.3) -> Layout:
    boxes = tuple(
        Box(
            center=(float(rng.uniform(1, 11)), float(rng.uniform(1, 9))),
            size=(float(rng.uniform(0.2, 3)), float(rng.uniform(0.2, 1.5))),
            yaw_deg=float(rng.uniform(0, 180)),
        )
        for _ in range(5)
    )
    return Layout(name="random", size=(12.0, 10.0), vehicle_radius=radius, obstacles=boxes)


def test_occupancy_grid_agrees_with_exact_geometry_on_rotated_boxes():
    rng = np.random.default_rng(7)
    checked = blocked = 0
    for _ in range(20):
        layout = random_layout(rng)
        grid = occupancy_grid(layout)
        rows, cols = layout.shape
        for r in range(rows):
            for c in range(cols):
                x, y = layout.cell_center(c, r)
                expected = any(
                    disc_hits_box(x, y, layout.vehicle_radius, b) for b in layout.obstacles
                )
                assert (grid[r, c] == OBSTACLE) == expected, (layout, c, r)
                checked += 1
                blocked += expected
    assert checked == 20 * 120 and blocked > 100


def test_cells_touching_the_walls_are_wall_coded():
    layout = Layout(name="fat", size=(4.0, 3.0), vehicle_radius=0.6)
    grid = occupancy_grid(layout)
    assert (grid[0, :] == WALL).all() and (grid[:, 0] == WALL).all()
    assert (grid[1, 1:3] == FREE).all()


def test_point_footprint_and_segment_queries():
    box = Box(center=(5.0, 5.0), size=(2.0, 2.0), yaw_deg=45.0)
    world = CollisionWorld(
        Layout(name="q", size=(10.0, 10.0), vehicle_radius=0.3, obstacles=(box,))
    )
    half_diagonal = math.sqrt(2.0)
    assert world.point(5.0, 5.0) == OBSTACLE
    assert world.point(5.0 + half_diagonal + 0.01, 5.0) == FREE
    assert world.footprint(5.0 + half_diagonal + 0.25, 5.0) == OBSTACLE
    assert world.footprint(5.0 + half_diagonal + 0.35, 5.0) == FREE
    assert world.footprint(0.2, 5.0) == WALL
    assert world.segment((1.0, 5.0), (9.0, 5.0)) == OBSTACLE
    assert world.segment((1.0, 1.0), (9.0, 1.0)) == FREE
    # A diagonal pass beside the box's edge: free at 0.35 m clearance, hit at 0.25 m.
    edge = 1.0
    for clearance, expected in ((0.35, FREE), (0.25, OBSTACLE)):
        offset = (edge + clearance) * math.sqrt(2.0)
        start, end = (5.0 + offset - 2, 5.0 - 2), (5.0 + offset + 2, 5.0 + 2)
        assert world.segment(start, end) == expected, clearance


def test_segment_agrees_with_dense_footprint_sampling():
    rng = np.random.default_rng(3)
    for _ in range(10):
        layout = random_layout(rng)
        world = CollisionWorld(layout)
        for _ in range(20):
            a = (float(rng.uniform(0.5, 11.5)), float(rng.uniform(0.5, 9.5)))
            b = (float(rng.uniform(0.5, 11.5)), float(rng.uniform(0.5, 9.5)))
            samples = np.linspace(0, 1, 400)
            sampled = any(
                any(
                    disc_hits_box(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), 0.3, box)
                    for box in layout.obstacles
                )
                for t in samples
            )
            swept = world.segment(a, b) == OBSTACLE
            # Dense samples can only miss a graze, never invent a hit.
            assert swept or not sampled
            if swept and not sampled:
                finer = np.linspace(0, 1, 20000)
                assert any(
                    disc_hits_box(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), 0.31, box)
                    for box in layout.obstacles
                    for t in finer
                )

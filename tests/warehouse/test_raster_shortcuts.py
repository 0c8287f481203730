"""The rasteriser's shortcuts: FCL queried only where it could find a hit, and the grid equal
to one FCL query per cell (issue 24, item 10: large layouts in seconds)."""

from __future__ import annotations

import time

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from warehouse.geometry import CollisionWorld, occupancy_grid
from warehouse.layout import Box, Layout
from warehouse.textgrid import run_boxes


def every_cell(layout: Layout) -> np.ndarray:
    world = CollisionWorld(layout)
    rows, cols = layout.shape
    return np.array([[world.footprint(*layout.cell_center(c, r)) for c in range(cols)]
                     for r in range(rows)], dtype=np.int8)


cells = st.sampled_from([0.25, 0.5, 1.0, 1.5])
boxes = st.lists(
    st.tuples(st.floats(0.1, 0.9), st.floats(0.1, 0.9), st.floats(0.02, 0.4),
              st.floats(0.02, 0.4), st.sampled_from([0.0, 0.0, 15.0, 45.0, 90.0, -30.0])),
    max_size=8,
)


@settings(max_examples=200, deadline=None)
@given(cs=cells, cols=st.integers(1, 9), rows=st.integers(1, 9), share=st.floats(0.05, 1.6),
       spec=boxes, snap=st.booleans())
def test_the_grid_equals_one_fcl_query_per_cell(cs, cols, rows, share, spec, snap):
    width, height = cols * cs, rows * cs
    placed = []
    for fx, fy, fw, fh, yaw in spec:
        x, y, w, h = fx * width, fy * height, fw * width + 0.01, fh * height + 0.01
        if snap:  # edges exactly on cell boundaries, the grids' case
            x, y = round(x / cs) * cs, round(y / cs) * cs
            w, h = max(1, round(w / cs)) * cs, max(1, round(h / cs)) * cs
        placed.append(Box((x, y), (w, h), yaw if not snap else 0.0))
    # Radii up to 1.6 cells: footprints wider than a cell reach past the border ring too.
    layout = Layout("r", (width, height), cs, share * cs, tuple(placed))
    occupancy_grid.cache_clear()
    assert np.array_equal(occupancy_grid(layout), every_cell(layout))


def test_a_million_cell_map_rasterises_in_seconds():
    blocked = np.random.default_rng(0).random((1000, 1000)) < 0.08  # about 74,000 boxes
    layout = Layout("big", (1000.0, 1000.0), obstacles=run_boxes(blocked, 1.0))
    start = time.perf_counter()
    grid = occupancy_grid(layout)
    assert time.perf_counter() - start < 10
    assert np.array_equal(grid != 0, blocked)

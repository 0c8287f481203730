"""Drawable cells of zoned layouts: the drawing component, clipping, and the count checks."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warehouse import ConfigError, Layout, LayoutError
from warehouse.geometry import FREE, OBSTACLE
from warehouse.zones import check_counts, drawable_cells

# Two components: a 2 x 3 block on the left, a 3 x 1 column on the right (cols 4).
GRID = """\
..#.
..#.
..#.
"""


def grid_of(text: str) -> np.ndarray:
    chars = np.array([list(row) for row in text.strip().split("\n")])
    return np.where(chars == "#", OBSTACLE, FREE).astype(np.int8)


def layout_for(grid: np.ndarray, **fields) -> Layout:
    rows, cols = grid.shape
    return Layout(name="hand", size=(float(cols), float(rows)), source="hand.yaml", **fields)


def cells(array: np.ndarray) -> list[tuple[int, int]]:
    return [tuple(cell) for cell in array.tolist()]


def test_without_zones_the_largest_component_is_drawn_row_major():
    grid = grid_of(GRID)
    starts, cargo = drawable_cells(layout_for(grid), grid)
    assert starts.dtype == np.int64 and starts.shape == (6, 2)
    assert cells(starts) == [(0, 0), (1, 0), (0, 1), (1, 1), (0, 2), (1, 2)]
    assert np.array_equal(starts, cargo)


def test_the_start_zone_picks_the_component_and_zones_are_clipped_to_it():
    grid = grid_of(GRID)
    layout = layout_for(
        grid,
        start_zone=((0, 0), (3, 0), (3, 1), (3, 2)),  # three of four on the right
        cargo_zone=((1, 1), (2, 0), (3, 2)),  # (2, 0) is blocked, (1, 1) cut off
    )
    starts, cargo = drawable_cells(layout, grid)
    assert cells(starts) == [(3, 0), (3, 1), (3, 2)]
    assert cells(cargo) == [(3, 2)]


def test_fixed_vehicles_pick_their_components():
    grid = grid_of(GRID)
    right = layout_for(grid, vehicles=((3.5, 0.5),))
    starts, cargo = drawable_cells(right, grid)
    assert cells(starts) == [(3, 0), (3, 1), (3, 2)] and np.array_equal(starts, cargo)
    both = layout_for(grid, vehicles=((3.5, 0.5), (0.5, 2.5)), start_zone=((1, 2), (3, 1)))
    assert cells(drawable_cells(both, grid)[0]) == [(3, 1), (1, 2)]


def test_a_tie_goes_to_the_component_whose_first_cell_comes_first():
    grid = grid_of(GRID)
    # One zone cell on each side: the right one comes first, but the block's first cell,
    # (0, 0), comes before the column's, (3, 0).
    layout = layout_for(grid, start_zone=((0, 2), (3, 0)))
    assert cells(drawable_cells(layout, grid)[0]) == [(0, 2)]
    flipped = grid[:, ::-1].copy()
    layout = layout_for(flipped, start_zone=((0, 0), (3, 2)))
    assert cells(drawable_cells(layout, flipped)[0]) == [(0, 0)]


def components(free: np.ndarray) -> np.ndarray:
    """Reference labelling by a plain breadth-first search, -1 on blocked cells."""
    label = np.full(free.shape, -1)
    for start in zip(*np.nonzero(free), strict=True):
        if label[start] >= 0:
            continue
        label[start] = start[0] * free.shape[1] + start[1]
        queue = deque([start])
        while queue:
            r, c = queue.popleft()
            for nr, nc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
                inside = 0 <= nr < free.shape[0] and 0 <= nc < free.shape[1]
                if inside and free[nr, nc] and label[nr, nc] < 0:
                    label[nr, nc] = label[start]
                    queue.append((nr, nc))
    return label


masks = st.integers(1, 7).flatmap(
    lambda cols: st.lists(
        st.lists(st.booleans(), min_size=cols, max_size=cols), min_size=1, max_size=7
    )
)


@settings(max_examples=80, deadline=None)
@given(blocked=masks, zone=masks)
def test_drawable_cells_match_a_reference_search(blocked, zone):
    free = ~np.array(blocked)
    rows, cols = free.shape
    zone_mask = np.zeros_like(free)
    zone_mask[: min(rows, len(zone)), : min(cols, len(zone[0]))] = np.array(zone)[:rows, :cols]
    in_zone = tuple(sorted((int(c), int(r)) for r, c in np.argwhere(zone_mask)))
    grid = np.where(free, FREE, OBSTACLE).astype(np.int8)
    layout = layout_for(grid, start_zone=in_zone or None)
    starts, cargo = drawable_cells(layout, grid)
    label = components(free)
    wanted = zone_mask & free if in_zone else free
    if not wanted.any():
        assert len(starts) == 0 and len(cargo) == 0
        return
    # The most start cells wins; ties go to the component whose first cell comes first
    # (its label is its first cell's row-major index).
    ids, counts = np.unique(label[wanted], return_counts=True)
    best = ids[counts == counts.max()].min()
    expected = np.argwhere(wanted & (label == best))[:, ::-1]
    assert np.array_equal(starts, expected)
    assert np.array_equal(cargo, np.argwhere(label == best)[:, ::-1])


def test_check_counts_names_the_zone_and_the_counts():
    grid = grid_of(GRID)
    layout = layout_for(grid, start_zone=((3, 0), (3, 1)), cargo_zone=((3, 1), (3, 2)))
    check_counts(layout, grid, 1, 2)
    cases = {
        (3, 1): "start_zone of layout 'hand' has 2 drawable cells (free and in the drawing "
        "component) but n_vehicles=3",
        (1, 3): "cargo_zone of layout 'hand' has 2 drawable cells",
        (2, 2): "have 3 distinct drawable cells together but n_vehicles + n_cargo = 4",
    }
    for (k, c), message in cases.items():
        with pytest.raises(LayoutError) as error:
            check_counts(layout, grid, k, c)
        assert str(error.value).startswith("hand.yaml: ") and message in str(error.value)
    with pytest.raises(LayoutError, match=r"start_zone \(every free cell\) and cargo_zone"):
        check_counts(layout_for(grid), grid, 4, 3)
    with pytest.raises(ConfigError, match="n_cargo must be >= 1"):
        check_counts(layout, grid, 1, 0)

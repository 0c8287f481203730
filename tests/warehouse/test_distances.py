"""Distance fields: ``bfs_distances`` against a plain breadth-first search and scipy's."""

from __future__ import annotations

from collections import deque

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from warehouse.distances import UNREACHABLE, bfs_distances
from warehouse.generate import RackParams, generate_world
from warehouse.geometry import FREE


def plain_bfs(free: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """``(rows, cols)`` step distances from the ``(col, row)`` source, one cell at a time."""
    rows, cols = free.shape
    dist = np.full(free.shape, UNREACHABLE, dtype=np.int32)
    col, row = source
    if not free[row, col]:
        return dist
    dist[row, col] = 0
    queue = deque([(row, col)])
    while queue:
        r, c = queue.popleft()
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < rows and 0 <= nc < cols and free[nr, nc] and dist[nr, nc] < 0:
                dist[nr, nc] = dist[r, c] + 1
                queue.append((nr, nc))
    return dist


def scipy_bfs(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """``(S, rows, cols)`` distances of scipy's unweighted shortest paths on the lattice."""
    index = np.arange(free.size).reshape(free.shape)
    across, down = free[:, :-1] & free[:, 1:], free[:-1] & free[1:]
    tail = np.concatenate([index[:, :-1][across], index[:-1][down]])
    head = np.concatenate([index[:, 1:][across], index[1:][down]])
    graph = csr_matrix((np.ones(2 * len(tail)), (np.r_[tail, head], np.r_[head, tail])),
                       shape=(free.size, free.size))
    dist = shortest_path(graph, unweighted=True, indices=sources[:, 1] * free.shape[1]
                         + sources[:, 0])
    return np.where(np.isinf(dist), UNREACHABLE, dist).astype(np.int32).reshape(
        len(sources), *free.shape)


@settings(max_examples=60, deadline=None)
@given(rows=st.integers(1, 24), cols=st.integers(1, 24), density=st.floats(0.0, 0.6),
       count=st.sampled_from([0, 1, 2, 7, 15, 16, 33, 64, 65, 130]),
       seed=st.integers(0, 2**32 - 1))
def test_fields_equal_a_plain_bfs_from_every_source(rows, cols, density, count, seed):
    rng = np.random.default_rng(seed)
    free = rng.random((rows, cols)) >= density
    sources = np.stack([rng.integers(0, cols, count), rng.integers(0, rows, count)], axis=1)
    dist = bfs_distances(free, sources)
    assert dist.shape == (count, rows, cols) and dist.dtype == np.int32
    for field, source in zip(dist, sources, strict=True):
        np.testing.assert_array_equal(field, plain_bfs(free, (int(source[0]), int(source[1]))))


def test_a_source_on_an_obstacle_reaches_nothing():
    free = np.ones((4, 5), dtype=bool)
    free[2, 3] = False
    dist = bfs_distances(free, np.array([[3, 2], [0, 0]]))
    assert (dist[0] == UNREACHABLE).all()
    assert dist[1, 3, 4] == 7 and dist[1, 2, 3] == UNREACHABLE


def test_fields_equal_scipys_on_small_and_large_rack_worlds():
    rng = np.random.default_rng(0)
    for side, count in ((32, 5), (32, 40), (64, 16), (64, 100), (200, 20)):
        free = generate_world(1, RackParams(side, side)).grid == FREE
        cells = np.argwhere(free)[:, ::-1]
        sources = cells[rng.integers(0, len(cells), count)]
        np.testing.assert_array_equal(bfs_distances(free, sources), scipy_bfs(free, sources))

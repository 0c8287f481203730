"""Cell-mask helpers of the generators: components, rack faces, boxes, zone tuples.

Everything works on ``(rows, cols)`` bool masks with whole-array numpy operations, so a
256 x 256 map costs milliseconds. Connected components use min-label hooking with pointer
jumping (Shiloach & Vishkin 1982): each round merges every tree with a neighbouring one, so
the rounds are logarithmic in the number of cells rather than linear in the map's diameter.
"""

from __future__ import annotations

import numpy as np

from warehouse.layout import Box


def largest_component(free: np.ndarray) -> np.ndarray:
    """The largest 4-connected component of ``free`` as a bool mask (ties: lowest cell).

    Args:
        free: ``(rows, cols)`` bool, True where a vehicle may stand.
    """
    index = np.arange(free.size).reshape(free.shape)
    across = free[:, :-1] & free[:, 1:]
    down = free[:-1, :] & free[1:, :]
    ends_a = np.concatenate([index[:, :-1][across], index[:-1, :][down]])
    ends_b = np.concatenate([index[:, 1:][across], index[1:, :][down]])
    parent = index.ravel().copy()
    while ends_a.size:
        root_a, root_b = parent[ends_a], parent[ends_b]
        apart = root_a != root_b
        ends_a, ends_b, root_a, root_b = ends_a[apart], ends_b[apart], root_a[apart], root_b[apart]
        # Hook the larger root under the smaller: parents only decrease, so no cycles form.
        np.minimum.at(parent, np.maximum(root_a, root_b), np.minimum(root_a, root_b))
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped
    roots = parent[free.ravel()]
    if roots.size == 0:
        return np.zeros_like(free)
    sizes = np.bincount(roots, minlength=free.size)
    return (parent == int(np.argmax(sizes))).reshape(free.shape) & free


def touching(mask: np.ndarray) -> np.ndarray:
    """Cells 4-adjacent to a True cell of ``mask`` (not counting the cell itself)."""
    out = np.zeros_like(mask)
    out[1:, :] |= mask[:-1, :]
    out[:-1, :] |= mask[1:, :]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def grid_boxes(blocked: np.ndarray, cell_size: float = 1.0) -> tuple[Box, ...]:
    """Blocked cells as few axis-aligned boxes: row runs, stacked where rows repeat them.

    A run of blocked cells in a row is one box; runs with the same column span in
    consecutive rows merge into one taller box, so a rack is one box however deep it is.
    """
    rows, cols = blocked.shape
    padded = np.zeros((rows, cols + 2), dtype=np.int8)
    padded[:, 1:-1] = blocked
    step = np.diff(padded, axis=1)
    run_rows, run_starts = np.nonzero(step == 1)
    _, run_ends = np.nonzero(step == -1)  # row-major, so the i-th end closes the i-th start
    if not run_rows.size:
        return ()
    order = np.lexsort((run_rows, run_ends, run_starts))
    run_rows, run_starts, run_ends = run_rows[order], run_starts[order], run_ends[order]
    fresh = np.ones(len(order), dtype=bool)
    fresh[1:] = (
        (run_starts[1:] != run_starts[:-1])
        | (run_ends[1:] != run_ends[:-1])
        | (run_rows[1:] != run_rows[:-1] + 1)
    )
    first = np.flatnonzero(fresh)
    last = np.append(first[1:], len(order)) - 1
    top, bottom = run_rows[first], run_rows[last] + 1
    left, right = run_starts[first], run_ends[first]
    return tuple(
        Box(
            center=((c0 + c1) / 2 * cell_size, (r0 + r1) / 2 * cell_size),
            size=((c1 - c0) * cell_size, (r1 - r0) * cell_size),
        )
        for c0, c1, r0, r1 in zip(
            left.tolist(), right.tolist(), top.tolist(), bottom.tolist(), strict=True
        )
    )

"""Preview pictures of layouts: blocked cells dark, the start and cargo zones in colour.

One RGB pixel block per cell, written as PNG with :func:`matplotlib.image.imsave` (which
needs no plotting backend, so importing this module leaves matplotlib's global backend
alone).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warehouse.atomic import atomic_path
from warehouse.extras import absent_module
from warehouse.geometry import FREE

try:
    import matplotlib.image
except ModuleNotFoundError:  # the 'viewer' extra: layouts generate without it, previews refuse
    matplotlib = absent_module("viewer", "a layout preview")

COLOURS = {
    "blocked": (51, 51, 51),
    "free": (255, 255, 255),
    "start": (78, 121, 167),
    "cargo": (242, 142, 43),
    "both": (89, 161, 79),
}
"""RGB of each kind of cell: a blocked cell, a free cell in no zone, a start-zone cell, a
cargo-zone cell, a cell in both zones."""


def zone_image(
    grid: np.ndarray, start_mask: np.ndarray, cargo_mask: np.ndarray, cell_pixels: int = 8
) -> np.ndarray:
    """The ``(rows * cell_pixels, cols * cell_pixels, 3)`` uint8 picture of a layout.

    Args:
        grid: ``(rows, cols)`` occupancy codes (:mod:`warehouse.geometry`).
        start_mask: ``(rows, cols)`` bool, the start zone.
        cargo_mask: ``(rows, cols)`` bool, the cargo zone.
        cell_pixels: edge of a cell in pixels.
    """
    kind = np.select(
        [grid != FREE, start_mask & cargo_mask, start_mask, cargo_mask],
        [0, 4, 2, 3],
        default=1,
    )
    palette = np.array([COLOURS[k] for k in ("blocked", "free", "start", "cargo", "both")],
                       dtype=np.uint8)
    return np.repeat(np.repeat(palette[kind], cell_pixels, axis=0), cell_pixels, axis=1)


def save_png(image: np.ndarray, path: str | Path) -> None:
    """Write an RGB image as PNG atomically (:func:`warehouse.atomic.atomic_path`)."""
    with atomic_path(path) as temp:
        matplotlib.image.imsave(temp, image, format="png")

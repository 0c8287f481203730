"""Pictures of one env of the engine: an RGB array and a text grid."""

from __future__ import annotations

import numpy as np

from warehouse.core import WarehouseCore
from warehouse.geometry import OBSTACLE, WALL

CELL_PIXELS = 16
_COLOURS = {
    "free": (235, 235, 230),
    "obstacle": (70, 70, 80),
    "wall": (120, 90, 60),
    "cargo": (250, 250, 255),
    "cargo_edge": (160, 160, 170),
}
_VEHICLE_COLOURS = np.array(
    [(40, 170, 80), (40, 110, 200), (220, 120, 30), (170, 60, 170), (200, 50, 50)], dtype=np.uint8
)


def _interior(core: WarehouseCore, env: int) -> np.ndarray:
    p, (rows, cols) = core.pad, core.shape_of(env)
    return core.static_of(env).reshape(-1, core.padded_cols)[p : p + rows, p : p + cols]


def render_rgb(core: WarehouseCore, env: int = 0, cell_pixels: int = CELL_PIXELS) -> np.ndarray:
    """An ``(rows * px, cols * px, 3)`` uint8 picture: obstacles dark, cargo white discs,
    vehicles coloured squares, or their footprint discs in the continuous model (the paper's
    Figure 2 palette)."""
    static = _interior(core, env)
    image = np.empty((*static.shape, 3), dtype=np.uint8)
    image[:] = _COLOURS["free"]
    image[static == OBSTACLE] = _COLOURS["obstacle"]
    image[static == WALL] = _COLOURS["wall"]
    image = image.repeat(cell_pixels, axis=0).repeat(cell_pixels, axis=1)
    yy, xx = np.mgrid[0:cell_pixels, 0:cell_pixels] + 0.5 - cell_pixels / 2
    disc = np.hypot(xx, yy) <= cell_pixels * 0.32
    ring = disc & (np.hypot(xx, yy) > cell_pixels * 0.22)
    square = (np.abs(xx) <= cell_pixels * 0.38) & (np.abs(yy) <= cell_pixels * 0.38)
    for col, row in core.to_cells(core.cargo_cell[env][core.alive[env]]):
        tile = image[
            row * cell_pixels : (row + 1) * cell_pixels, col * cell_pixels : (col + 1) * cell_pixels
        ]
        tile[disc] = _COLOURS["cargo"]
        tile[ring] = _COLOURS["cargo_edge"]
    pose = getattr(core, "pose", None)
    if pose is not None:  # continuous model: discs at the exact positions
        rows, cols = np.mgrid[0 : image.shape[0], 0 : image.shape[1]] + 0.5
        layout = core.layout_of(env)
        scale = cell_pixels / layout.cell_size
        radius = layout.vehicle_radius * scale
        for i, (x, y, _) in enumerate(pose[env]):
            inside = np.hypot(cols - x * scale, rows - y * scale) <= radius
            image[inside] = _VEHICLE_COLOURS[i % len(_VEHICLE_COLOURS)]
        return image
    for i, (col, row) in enumerate(core.to_cells(core.cell[env])):
        tile = image[
            row * cell_pixels : (row + 1) * cell_pixels, col * cell_pixels : (col + 1) * cell_pixels
        ]
        tile[square] = _VEHICLE_COLOURS[i % len(_VEHICLE_COLOURS)]
    return image


def render_ansi(core: WarehouseCore, env: int = 0) -> str:
    """A text grid: ``#`` obstacle, ``%`` wall, ``c`` cargo, ``0-9`` vehicles, ``.`` free."""
    static = _interior(core, env)
    chars = np.full(static.shape, ".", dtype="<U1")
    chars[static == OBSTACLE] = "#"
    chars[static == WALL] = "%"
    for col, row in core.to_cells(core.cargo_cell[env][core.alive[env]]):
        chars[row, col] = "c"
    for i, (col, row) in enumerate(core.to_cells(core.cell[env])):
        chars[row, col] = str(i % 10)
    return "\n".join("".join(line) for line in chars) + "\n"

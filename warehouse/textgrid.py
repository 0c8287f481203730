"""Text grids: MovingAI ``.map`` files, the POGEMA ``grid:`` notation of layout files, and
the cell masks behind them.

A ``grid:`` block holds one row per line, north row (row 0) first; its characters are
``GRID_CHARS`` and POGEMA's agent letters: ``a``..``z`` a vehicle's start, the same letter
in upper case its target (each letter at most once, every agent with its target). Benchmark
maps in POGEMA's ``.``/``#`` notation paste in unchanged, and their zones are None (every
free cell), as for MovingAI maps. Blocked cells become one box per horizontal run
(:func:`run_boxes`), as in :func:`load_movingai_map`; a grid or map with more runs than
``geometry.MAX_BOXES`` is refused before any box is built.

The writer's side, :func:`grid_text` and :func:`rectangles`, turns masks back into a block
and into zone rectangles.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from string import ascii_letters

import numpy as np

from warehouse.errors import LayoutError
from warehouse.geometry import boxes_count_problem, cells_problem, length_problem
from warehouse.layout import Box, Cell, Layout
from warehouse.readers import read_text

GRID_CHARS = {
    ".": (False, True, True),
    "#": (True, False, False),
    "@": (False, True, False),
    "$": (False, False, True),
    "!": (False, False, False),
}
"""Character to ``(blocked, in start zone, in cargo zone)``: ``.`` free (either), ``#``
blocked, ``@`` start zone only, ``$`` cargo zone only, ``!`` free but in neither."""
AGENT_CHARS = dict.fromkeys(ascii_letters, GRID_CHARS["."])
"""POGEMA's agent letters: ``a``..``z`` start a vehicle, ``A``..``Z`` are their targets; both
are free cells in either zone, as POGEMA counts them among the possible starts and targets."""
_CHARS = {**GRID_CHARS, **AGENT_CHARS}

MAP_BLOCKED = frozenset("@TOW")
"""Blocked terrain of MovingAI ``.map`` files."""
MAP_FREE = frozenset(".GS")
"""Free terrain of MovingAI ``.map`` files."""

GridFail = Callable[[int, int, str], LayoutError]
"""Builds the error for ``(line index in the block, column index, problem)``."""


@dataclass(frozen=True)
class GridCells:
    """A parsed ``grid:`` block: its cell classes as ``(rows, cols)`` bool masks, and where
    row 0 starts."""

    blocked: np.ndarray
    """Cells marked ``#``."""
    start: np.ndarray
    """Cells marked ``.`` or ``@``."""
    cargo: np.ndarray
    """Cells marked ``.`` or ``$``."""
    first_line: int
    """Index (in the block's lines) of row 0: leading blank lines are skipped."""
    marked_start: bool
    """Whether any ``$`` or ``!`` narrows the start zone below every free cell."""
    marked_cargo: bool
    """Whether any ``@`` or ``!`` narrows the cargo zone below every free cell."""
    agents: tuple[Cell, ...] = ()
    """The ``(col, row)`` cells of the agent letters, in letter order (``a`` first)."""
    targets: tuple[Cell, ...] = ()
    """The cells of their targets, in the same order (``A`` first)."""


def parse_grid(text: str, fail: GridFail) -> GridCells:
    """Parse a ``grid:`` block; blank lines around it and trailing whitespace are ignored.

    Raises:
        LayoutError: from ``fail`` on an empty grid, an unknown character, a row whose
            length differs from row 0's, more cells than ``geometry.MAX_CELLS``, an agent
            letter given twice or without its pair.
    """
    lines = [line.rstrip() for line in text.split("\n")]
    filled = [i for i, line in enumerate(lines) if line]
    if not filled:
        raise fail(0, 0, "field 'grid' has no rows; give one line of . # @ $ ! a-z A-Z per row")
    first = filled[0]
    rows = lines[first : filled[-1] + 1]
    width = len(rows[0])
    too_many = cells_problem(len(rows), width)
    if too_many is not None:
        raise fail(first, 0, f"field 'grid': {too_many}")
    for r, row in enumerate(rows):
        unknown = set(row) - _CHARS.keys()
        if unknown:
            c = min(row.index(char) for char in unknown)
            raise fail(
                first + r,
                c,
                f"unknown grid character {row[c]!r} at row {r}, column {c}; use "
                "'.' free, '#' blocked, '@' start zone, '$' cargo zone, '!' neither, a-z an "
                "agent and A-Z its target",
            )
        if len(row) != width:
            raise fail(
                first + r,
                min(len(row), width),
                f"grid row {r} has {len(row)} cells but row 0 has {width}; every row must "
                "have the same length",
            )
    codes = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(-1, width)
    masks = np.zeros((3, *codes.shape), dtype=bool)
    used = set().union(*rows)
    for char in used:
        masks[np.array(_CHARS[char])] |= codes == ord(char)
    runs = boxes_count_problem("field 'grid'", len(_runs(masks[0])[0]))
    if runs is not None:
        raise fail(first, 0, runs)
    agents, targets = _letters(rows, first, used, fail)
    return GridCells(
        blocked=masks[0],
        start=masks[1],
        cargo=masks[2],
        first_line=first,
        marked_start=bool(used & set("$!")),
        marked_cargo=bool(used & set("@!")),
        agents=agents,
        targets=targets,
    )


def _places(rows: list[str], letter: str) -> Iterator[Cell]:
    """Every ``(col, row)`` where ``letter`` stands, row-major."""
    for r, row in enumerate(rows):
        c = row.find(letter)
        while c >= 0:
            yield c, r
            c = row.find(letter, c + 1)


def _letters(
    rows: list[str], first: int, used: set[str], fail: GridFail
) -> tuple[tuple[Cell, ...], tuple[Cell, ...]]:
    """The cells of the agent letters and of their targets, in letter order."""
    found: dict[str, Cell] = {}
    for letter in sorted(used & AGENT_CHARS.keys()):
        places = list(islice(_places(rows, letter), 2))
        if len(places) == 2:
            (c0, r0), (c, r) = places
            raise fail(
                first + r,
                c,
                f"letter {letter!r} appears twice (row {r0}, column {c0} and row {r}, column "
                f"{c}); each agent and each target has one cell",
            )
        found[letter] = places[0]
    for letter, (c, r) in found.items():
        pair = letter.swapcase()
        if pair not in found:
            role, other = ("agent", "target") if letter.islower() else ("target", "agent")
            raise fail(
                first + r,
                c,
                f"{role} {letter!r} has no {other} {pair!r} (grid row {r}, column {c}); "
                "POGEMA letters come in pairs (a vehicle's start a-z, its target A-Z)",
            )
    starts = sorted(k for k in found if k.islower())
    return tuple(found[k] for k in starts), tuple(found[k.upper()] for k in starts)


def zone_cells(mask: np.ndarray) -> tuple[Cell, ...]:
    """The True cells of a ``(rows, cols)`` mask as sorted ``(col, row)`` tuples (the order
    of :class:`~warehouse.layout.Layout` zones)."""
    cols, rows = np.nonzero(mask.T)
    return tuple(zip(cols.tolist(), rows.tolist(), strict=True))


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal runs of True cells as ``(row, first col, end col)`` arrays, row-major."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1)
    rows, starts = np.nonzero(step == 1)
    _, ends = np.nonzero(step == -1)  # row-major, so the i-th end closes the i-th start
    return rows, starts, ends


def run_boxes(blocked: np.ndarray, cell_size: float) -> tuple[Box, ...]:
    """One box per horizontal run of blocked cells of a ``(rows, cols)`` mask."""
    return tuple(
        Box(
            center=((c0 + c1) / 2 * cell_size, (r + 0.5) * cell_size),
            size=((c1 - c0) * cell_size, cell_size),
        )
        for r, c0, c1 in zip(*(a.tolist() for a in _runs(blocked)), strict=True)
    )


def rectangles(mask: np.ndarray) -> list[tuple[Cell, Cell]]:
    """The True cells of a mask as inclusive ``((c0, r0), (c1, r1))`` rectangles, top-down.

    Row runs with the same column span in consecutive rows stack into one rectangle, so a
    rectangular zone is one item.
    """
    spans_of: dict[int, set[tuple[int, int]]] = {}
    for r, c0, c1 in zip(*(a.tolist() for a in _runs(mask)), strict=True):
        spans_of.setdefault(r, set()).add((c0, c1))
    tops: dict[tuple[int, int], int] = {}
    done: list[tuple[Cell, Cell]] = []
    for r in range(mask.shape[0] + 1):
        spans = spans_of.get(r, set())
        for span in [s for s in tops if s not in spans]:
            done.append(((span[0], tops.pop(span)), (span[1] - 1, r - 1)))
        for span in spans:
            tops.setdefault(span, r)
    return sorted(done, key=lambda rect: (rect[0][1], rect[0][0]))


def grid_text(blocked: np.ndarray, start: np.ndarray, cargo: np.ndarray) -> str:
    """A ``grid:`` block (one newline-terminated line per row) of three ``(rows, cols)`` masks;
    ``blocked`` wins over the zones."""
    chars = np.full(blocked.shape, "!", dtype="<U1")
    chars[start & cargo] = "."
    chars[start & ~cargo] = "@"
    chars[cargo & ~start] = "$"
    chars[blocked] = "#"
    return "".join("".join(row) + "\n" for row in chars.tolist())


def load_movingai_map(
    path: str | Path, *, cell_size: float = 1.0, vehicle_radius: float = 0.3
) -> Layout:
    """Load a MovingAI ``.map`` grid; every blocked cell becomes a box obstacle.

    Horizontal runs of blocked cells are merged into one box each (the same union, fewer
    collision objects). The layout has no vehicles or cargo: scenario files supply them.

    Raises:
        LayoutError: on a file :func:`~warehouse.readers.read_text` refuses, a malformed
            header, more cells than ``geometry.MAX_CELLS``, more rows than the header's
            height or fewer, a wrong width or an unknown terrain character, naming the line;
            on more boxes than ``geometry.MAX_BOXES``; on a cell size or radius out of bounds.
    """
    path = Path(path)
    for name, value in (("cell_size", cell_size), ("vehicle_radius", vehicle_radius)):
        problem = length_problem(name, value)
        if problem is not None:
            raise LayoutError(f"{path}: {problem}")
    if not 0 < vehicle_radius < cell_size / 2:
        raise LayoutError(
            f"{path}: vehicle_radius {vehicle_radius} must be in (0, cell_size / 2) so that a "
            "map's free cells stay free"
        )
    lines = read_text(path, "map").splitlines()
    header: dict[str, str] = {}
    expected = ("type", "height", "width", "map")
    for i, key in enumerate(expected):
        words = lines[i].split() if i < len(lines) else []
        if not words or words[0] != key or (key != "map" and len(words) != 2):
            shown = lines[i] if i < len(lines) else "<end of file>"
            form = "map" if key == "map" else f"{key} <value>"
            raise LayoutError(
                f"{path}:{i + 1}: malformed map header: expected '{form}', got {shown!r}"
            )
        if key != "map":
            header[key] = words[1]
    try:
        height, width = int(header["height"]), int(header["width"])
    except ValueError:
        raise LayoutError(
            f"{path}:2: malformed map header: height and width must be integers"
        ) from None
    if height <= 0 or width <= 0:
        raise LayoutError(f"{path}:2: malformed map header: height and width must be positive")
    too_many = cells_problem(height, width)
    if too_many is not None:
        raise LayoutError(f"{path}:2: {too_many}")
    body = lines[4:]
    while body and not body[-1].strip():  # blank lines at the end are no rows
        body.pop()
    if len(body) > height:
        raise LayoutError(
            f"{path}:{5 + height}: the map has more rows than the header's height {height}; "
            "fix the height line or remove the extra rows"
        )
    if len(body) < height:
        raise LayoutError(
            f"{path}:{5 + len(body)}: the map ends here, after {len(body)} of {height} rows "
            f"(header says height {height}); fix the height line or add the missing rows"
        )
    for r, row in enumerate(body):
        if len(row) != width:
            raise LayoutError(
                f"{path}:{r + 5}: row has {len(row)} cells, header says width {width}"
            )
        bad = set(row) - MAP_BLOCKED - MAP_FREE
        if bad:
            raise LayoutError(f"{path}:{r + 5}: unknown terrain character {sorted(bad)[0]!r}")
    codes = np.frombuffer("".join(body).encode("ascii"), dtype=np.uint8).reshape(height, width)
    blocked = np.isin(codes, np.frombuffer("".join(MAP_BLOCKED).encode("ascii"), dtype=np.uint8))
    runs = boxes_count_problem("the map", len(_runs(blocked)[0]))
    if runs is not None:
        raise LayoutError(f"{path}: {runs}")
    return Layout(
        name=path.stem,
        size=(width * cell_size, height * cell_size),
        cell_size=cell_size,
        vehicle_radius=vehicle_radius,
        obstacles=run_boxes(blocked, cell_size),
        source=str(path),
    )

"""MovingAI benchmark files: ``.scen`` scenarios and the grids of their ``.map`` files.

Scenario format (Stern et al. 2019): a ``version 1`` line, then one agent per line with nine
tab-separated fields: bucket, map file, map width, map height, start x, start y, goal x,
goal y, optimal length (8-connected, diagonal sqrt(2), no corner cutting). ``x`` is the
column and ``y`` the row from the top left. The first ``K`` lines are the ``K`` agents of a
MAPF instance. Maps load through :func:`warehouse.loaders.load_movingai_map`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planners.errors import ScenarioFileError
from planners.grid.graph import GridMap
from warehouse.errors import LayoutError
from warehouse.loaders import load_movingai_map
from warehouse.readers import read_text


@dataclass(frozen=True)
class ScenAgent:
    """One line of a ``.scen`` file.

    Attributes:
        bucket: the difficulty bucket.
        map_name: the map file named on the line.
        width, height: the map size stated on the line.
        start, goal: cells as ``(x, y)`` = ``(col, row)``.
        optimal_length: 8-connected single-agent optimum stated in the file.
    """

    bucket: int
    map_name: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


@dataclass(frozen=True)
class MapfProblem:
    """The first agents of a scenario on their map: what a MAPF solver takes."""

    grid: GridMap
    agents: tuple[ScenAgent, ...]

    @property
    def starts(self) -> np.ndarray:
        """``(K, 2)`` start cells ``(col, row)``."""
        return np.array([a.start for a in self.agents], dtype=np.int64).reshape(-1, 2)

    @property
    def goals(self) -> np.ndarray:
        """``(K, 2)`` goal cells ``(col, row)``."""
        return np.array([a.goal for a in self.agents], dtype=np.int64).reshape(-1, 2)


def _parse_line(path: Path, number: int, line: str) -> ScenAgent:
    fields = line.split("\t") if "\t" in line else line.split()
    if len(fields) != 9:
        raise ScenarioFileError(
            f"{path}:{number}: expected 9 tab-separated fields, got {len(fields)}"
        )
    try:
        ints = [int(f) for f in (fields[0], *fields[2:8])]
        length = float(fields[8])
    except ValueError:
        raise ScenarioFileError(
            f"{path}:{number}: bucket, sizes and coordinates must be integers and the optimal "
            "length a number"
        ) from None
    bucket, width, height, sx, sy, gx, gy = ints
    return ScenAgent(bucket, fields[1], width, height, (sx, sy), (gx, gy), length)


def load_scen(path: str | Path) -> tuple[ScenAgent, ...]:
    """All agents of a ``.scen`` file.

    Raises:
        ScenarioFileError: naming the file and line, if it cannot be read, is not a regular
            file of at most ``warehouse.readers.MAX_FILE_BYTES`` of UTF-8, or is malformed.
    """
    path = Path(path)
    lines = read_text(path, "scenario", ScenarioFileError).splitlines()
    if not lines or lines[0].split()[:1] != ["version"]:
        raise ScenarioFileError(f"{path}:1: a scenario starts with a 'version 1' line")
    agents = [_parse_line(path, i + 1, line) for i, line in enumerate(lines) if i and line.strip()]
    if not agents:
        raise ScenarioFileError(f"{path}: the scenario lists no agents")
    return tuple(agents)


def load_grid(path: str | Path) -> GridMap:
    """The free cells of a MovingAI ``.map`` file.

    Raises:
        ScenarioFileError: if the map is missing or malformed.
    """
    try:
        return GridMap.from_layout(load_movingai_map(path))
    except LayoutError as exc:
        raise ScenarioFileError(str(exc)) from None


def load_problem(
    map_path: str | Path, scen_path: str | Path, agents: int | None = None
) -> MapfProblem:
    """The first ``agents`` agents (all when ``None``) of a scenario on its map.

    Raises:
        ScenarioFileError: on unreadable or malformed files, too few agents, a size that
            disagrees with the map, or a start or goal off the map or on a blocked cell.
    """
    grid = load_grid(map_path)
    listed = load_scen(scen_path)
    count = len(listed) if agents is None else agents
    if count < 1:
        raise ScenarioFileError(f"the number of agents must be at least 1, got {count}")
    if count > len(listed):
        raise ScenarioFileError(
            f"{scen_path}: asked for {count} agents, the scenario has {len(listed)}"
        )
    chosen = listed[:count]
    for i, agent in enumerate(chosen):
        where = f"{scen_path}:{i + 2}"
        if (agent.width, agent.height) != (grid.cols, grid.rows):
            raise ScenarioFileError(
                f"{where}: the line says a {agent.width} x {agent.height} map, "
                f"but {map_path} is {grid.cols} x {grid.rows}"
            )
        for what, (x, y) in (("start", agent.start), ("goal", agent.goal)):
            if not (0 <= x < grid.cols and 0 <= y < grid.rows) or not grid.free[y, x]:
                raise ScenarioFileError(f"{where}: {what} ({x}, {y}) is off the map or blocked")
    return MapfProblem(grid, chosen)

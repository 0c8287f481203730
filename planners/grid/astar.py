"""Single-agent A* on the lattice (Hart, Nilsson & Raphael 1968).

Four-connected search uses the Manhattan heuristic; eight-connected search uses the octile
heuristic with diagonal moves of cost sqrt(2) and no corner cutting, which is the convention
of the MovingAI ``.scen`` ``optimal_length`` column. Both heuristics are consistent, so the
first pop of the goal is optimal. Ties on ``f`` prefer the larger ``g`` (deeper states).
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from planners.errors import InstanceError
from planners.gc_pause import without_gc
from planners.grid.graph import SQRT2, GridMap
from planners.result import PlanResult, PlanStatus

_CHECK_EVERY = 4096


@dataclass(frozen=True)
class AStarConfig:
    """The lattice A* searches."""

    connectivity: Literal[4, 8] = 4
    """4, or 8 for octile moves without corner cutting (the ``.scen`` lengths)."""


def astar_ids(
    grid: GridMap, start: int, goal: int, connectivity: int = 4, deadline: float = float("inf")
) -> tuple[list[int] | None, float, int, bool]:
    """A* between two cell ids.

    Returns:
        ``(path ids or None, cost, expansions, timed_out)``; the path is ``None`` when the goal
        is unreachable or the deadline (a ``time.perf_counter`` value) passed.
    """
    cells = grid.cells
    gc, gr = int(cells[goal, 0]), int(cells[goal, 1])
    xs, ys = cells[:, 0].tolist(), cells[:, 1].tolist()
    if connectivity == 8:
        table = grid.nbrs8
        diag = SQRT2 - 2.0

        def h(v: int) -> float:
            dx, dy = abs(xs[v] - gc), abs(ys[v] - gr)
            return dx + dy + diag * min(dx, dy)
    else:
        table = tuple(tuple((u, 1.0) for u in nb) for nb in grid.nbrs4)

        def h(v: int) -> float:
            return abs(xs[v] - gc) + abs(ys[v] - gr)

    g_of = {start: 0.0}
    parent = {start: -1}
    heap = [(h(start), 0.0, start)]
    closed: set[int] = set()
    expansions = 0
    while heap:
        _, neg_g, v = heapq.heappop(heap)
        if v in closed:
            continue
        if v == goal:
            path = [v]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            return path[::-1], -neg_g, expansions, False
        closed.add(v)
        expansions += 1
        if expansions % _CHECK_EVERY == 0 and time.perf_counter() > deadline:
            return None, 0.0, expansions, True
        g = -neg_g
        for u, w in table[v]:
            ng = g + w
            if u not in closed and ng < g_of.get(u, float("inf")) - 1e-9:
                g_of[u] = ng
                parent[u] = v
                heapq.heappush(heap, (ng + h(u), -ng, u))
    return None, 0.0, expansions, False


@without_gc
def astar(
    grid: GridMap,
    start: Sequence[int],
    goal: Sequence[int],
    *,
    connectivity: int = 4,
    time_limit: float = 60.0,
) -> PlanResult:
    """Shortest path between two ``(col, row)`` cells.

    Args:
        grid: the lattice.
        start: start cell ``(col, row)``.
        goal: goal cell ``(col, row)``.
        connectivity: 4 (unit moves) or 8 (octile moves, no corner cutting).
        time_limit: wall-clock budget in seconds.

    Returns:
        ``OPTIMAL`` with one path and its length as ``sum_of_costs`` (``makespan`` is the
        number of moves), ``INFEASIBLE`` if the goal is unreachable, or ``TIMEOUT``.

    Raises:
        InstanceError: a cell is off the grid or blocked, or the connectivity is not 4 or 8.
    """
    began = time.perf_counter()
    if connectivity not in (4, 8):
        raise InstanceError(f"connectivity must be 4 or 8, got {connectivity}")
    s, g = grid.id_of(start, "start"), grid.id_of(goal, "goal")
    path, cost, expansions, timed_out = astar_ids(
        grid, s, g, connectivity, began + time_limit
    )
    runtime = time.perf_counter() - began
    if path is None:
        status = PlanStatus.TIMEOUT if timed_out else PlanStatus.INFEASIBLE
        message = "time limit reached" if timed_out else "the goal is unreachable from the start"
        return PlanResult(
            status, "astar", nodes_expanded=expansions, runtime_s=runtime, message=message
        )
    return PlanResult(
        PlanStatus.OPTIMAL, "astar", paths=(grid.cells_of(path),), sum_of_costs=cost,
        makespan=len(path) - 1, lower_bound=cost, nodes_expanded=expansions, runtime_s=runtime,
        stats={"connectivity": connectivity},
    )

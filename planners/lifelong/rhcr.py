"""Rolling-Horizon Collision Resolution (Li et al., AAAI 2021) with prioritized planning.

Every ``period`` (h) steps RHCR plans the whole fleet for a ``window`` (w) of steps and then
executes the first h steps of that plan. Planning is prioritized (Silver 2005, "WHCA*"):
vehicles are planned one after another by a windowed space-time A*, each avoiding the
cells (vertex) and moves (swap) the vehicles before it reserved at times 1..w. Conflicts
beyond the window are ignored: a search ends at time w with the remaining cost taken from
the vehicle's distance field (it would follow a shortest path from there), or earlier on
its goal if it can stay there unreserved until w, in which case it is reserved there to the
end of the window. So a search minimises ``arrival`` or ``w + distance at w``.

Order. The vehicle that has been longest on its task (steps since it got its goal, plus its
distance still to go) is planned first; vehicles without a goal (``-1``) are planned last,
with their own cell as the goal, so they stay put or step aside. When a vehicle finds no
path, planning restarts with that vehicle moved to the front and the rest in their order
(RHCR restarts with random orders; promoting the failed vehicle measured better here:
random restarts ran out of time in 20 of 40 replans at 256 vehicles on the MovingAI
warehouse, promotion in none, and delivered 20 % more).

Safety. A complete plan is free of vertex and swap conflicts within the window by
construction, and only h <= w of its steps run. Restarts may use half the ``time_limit``;
then (or at once, if they ran out) a last *parked* pass plans the fleet in the same order
while every vehicle not yet planned holds its cell for the whole window, so waiting in
place is always a valid path and that pass never fails. If the time limit stops it, the
vehicles not reached wait in place, and no planned path enters their cells: the executed
joint actions are always collision-free, even with a time limit of 1e-6 s (then everyone
waits). Parked passes plan worse (nobody may pass through a later vehicle's cell), which
is why they are the fallback. RHCR is incomplete: a short window can livelock.

Timing. Goals may change at any step, but the fleet is replanned only every h steps: a
vehicle that reached its goal waits there until the next replan. Alone on the map, a
vehicle reaches its first goal in exactly its distance, and each later goal in its distance
after the first replan at or after it was given.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from planners.errors import InstanceError
from planners.lifelong.state import NO_GOAL, GoalClock, check_step, sized
from planners.shield.frame import Frame, GoalDistances
from planners.shield.pibt import actions_of
from warehouse.distances import FAR

RESTART_SHARE = 0.5
"""Share of a replan's time limit that order restarts may use before the parked pass."""


@dataclass(frozen=True)
class RHCRConfig:
    """How far RHCR looks ahead, how often it replans, and its budget."""

    window: int = 10
    """Steps (w) within which conflicts are resolved; at least ``period``."""
    period: int = 5
    """Steps (h) executed between replans."""
    time_limit: float = 1.0
    """Seconds one replan of the whole fleet may take; then the unplanned vehicles wait."""
    seed: int = 0
    """Seed of the order restarts' shuffles (reset re-seeds)."""

    def __post_init__(self) -> None:
        ints = (self.window, self.period, self.seed)
        if any(isinstance(v, bool) or not isinstance(v, int) for v in ints):
            raise InstanceError(f"RHCR window, period and seed must be integers, got "
                                f"window={self.window!r}, period={self.period!r}, "
                                f"seed={self.seed!r}")
        if not 1 <= self.period <= self.window:
            raise InstanceError(f"RHCR needs window >= period >= 1 (it executes period steps "
                                f"of each window-step plan), got window={self.window}, "
                                f"period={self.period}")
        if not (isinstance(self.time_limit, int | float) and 0 < self.time_limit < np.inf):
            raise InstanceError(f"RHCR time_limit must be a positive number of seconds, got "
                                f"{self.time_limit!r}")


class _Lattice:
    """Per-frame tables: ``nbrs[u]`` is ``u`` itself then its free 4-neighbours."""

    def __init__(self, frame: Frame):
        self.frame = frame
        self.free = frame.free.copy()
        self.stride = frame.stride
        size = frame.free.size
        steps = frame.moves[1:]
        nbrs: list[list[int]] = [[] for _ in range(size)]
        for u in np.flatnonzero(frame.free).tolist():
            nbrs[u] = [u] + [u + int(m) for m in steps if frame.free[u + m]]
        self.nbrs = nbrs

    def fits(self, frame: Frame) -> bool:
        """Whether ``frame`` is the lattice these tables were built for."""
        return frame is self.frame or (frame.stride == self.stride
                                       and np.array_equal(frame.free, self.free))


class Reservations:
    """Cells and moves the vehicles planned so far hold at times ``1..window``.

    Keys are plain ints over ``size`` cells: ``t * size + v`` for a cell, ``(t * size + u)
    * size + v`` for a move ``u -> v`` arriving at ``t``; ``last[v]`` is the latest time
    ``v`` is held (a vehicle may stop on its goal only after it). ``parked`` cells are held
    at every time (by vehicles of a parked pass not yet planned).
    """

    def __init__(self, size: int):
        self.size = size
        self.cells: set[int] = set()
        self.moves: set[int] = set()
        self.last: dict[int, int] = {}
        self.parked: set[int] = set()

    def add(self, path: Sequence[int]) -> None:
        """Reserve a path of ``window + 1`` cells (time 0 is not reserved)."""
        size, cells, moves, last = self.size, self.cells, self.moves, self.last
        for t in range(1, len(path)):
            v = path[t]
            cells.add(t * size + v)
            if last.get(v, 0) < t:
                last[v] = t
            if path[t - 1] != v:
                moves.add((t * size + path[t - 1]) * size + v)


def window_search(start: int, goal: int, h: Sequence[int], window: int,
                  nbrs: Sequence[Sequence[int]], held: Reservations) -> list[int] | None:
    """The cheapest path of ``window + 1`` cells from ``start`` avoiding ``held``, or None.

    A* over ``(cell, time)`` with ``f = time + h[cell]``: a state at time ``window`` is
    final (cost ``window + h``), and so is ``goal`` once nothing holds it later (the path
    then waits there). Every state has ``g = time``, so the first push of a state is final.

    Args:
        start: flat start cell.
        goal: flat goal cell.
        h: distance to the goal of every flat cell (consistent).
        window: the horizon w.
        nbrs: per cell, itself and its free 4-neighbours.
        held: the earlier vehicles' reservations.
    """
    size, cells_held, moves_held, last = held.size, held.cells, held.moves, held.last
    parked = held.parked
    push, pop = heapq.heappush, heapq.heappop
    at: list[int] = [start]
    when: list[int] = [0]
    parent: list[int] = [-1]
    seen = {start}
    hs = h[start]
    heap = [(hs, hs, 0)]
    while heap:
        _, _, node = pop(heap)
        u, t = at[node], when[node]
        if t == window or (u == goal and last.get(u, 0) <= t):
            path = []
            while node >= 0:
                path.append(at[node])
                node = parent[node]
            path.reverse()
            path.extend([u] * (window + 1 - len(path)))
            return path
        t1 = t + 1
        base = t1 * size
        for v in nbrs[u]:
            key = base + v
            if (key in seen or key in cells_held or v in parked
                    or (v != u and key * size + u in moves_held)):
                continue
            seen.add(key)
            hv = h[v]
            at.append(v)
            when.append(t1)
            parent.append(node)
            push(heap, (t1 + hv, hv, len(at) - 1))
    return None


class RHCR:
    """Windowed prioritized planning, replanned every ``period`` steps (see the module doc).

    Args:
        config: window, period, time limit and seed.
        clock: seconds now (``time.perf_counter``; tests pass a fake one).
    """

    name = "rhcr"

    def __init__(self, config: RHCRConfig | None = None, *,
                 clock: Callable[[], float] = time.perf_counter):
        self.config = config if config is not None else RHCRConfig()
        self.clock = clock
        self._lattice: _Lattice | None = None
        self.reset(0)
        self._n: int | None = None  # until reset() or the first call sizes the episode

    def reset(self, n_vehicles: int) -> None:
        """Start an episode of ``n_vehicles``: forget the plan, the clock and the stats."""
        self._n = n_vehicles
        self._rng = np.random.default_rng(self.config.seed)
        self._goal_clock = GoalClock(n_vehicles)
        self._paths: np.ndarray | None = None
        self._k = 0
        self._stats = dict.fromkeys(("replans", "planning_seconds", "max_replan_seconds",
                                     "failures", "parked_passes", "timeouts", "fallbacks",
                                     "resyncs"), 0.0)

    @property
    def stats(self) -> dict[str, float]:
        """``replans``; ``planning_seconds`` (total) and ``max_replan_seconds``; ``failures``
        (searches that found no path, each restarting the order); ``parked_passes`` (replans
        that fell back to the parked pass); ``timeouts`` (replans the time limit stopped
        before every vehicle was planned); ``fallbacks`` (vehicles left waiting in place by
        those, summed); ``resyncs`` (replans forced because the vehicles were not where
        the plan put them)."""
        return dict(self._stats)

    def __call__(self, frame: Frame, cells: np.ndarray, goals: np.ndarray,
                 distances: GoalDistances) -> np.ndarray:
        """``(n,)`` int64 actions for this step (replanning first if it is due).

        Raises:
            InstanceError: inputs that do not fit (see :func:`check_step`).
        """
        cells, goals = check_step(frame, cells, goals, distances)
        if self._n is None:
            self.reset(len(cells))
        sized(self._n or 0, len(cells), "RHCR")
        self._goal_clock.update(cells, goals)
        lattice = self._lattice
        if lattice is None or not lattice.fits(frame):
            lattice = self._lattice = _Lattice(frame)
            self._paths = None
        paths = self._paths
        if paths is None or self._k >= self.config.period or not np.array_equal(
                paths[self._k], cells):
            if paths is not None and self._k < self.config.period:
                self._stats["resyncs"] += 1
            paths = self._paths = self._replan(lattice, cells, goals, distances)
            self._k = 0
        self._k += 1
        return actions_of(frame, cells, paths[self._k])

    def _order(self, cells: np.ndarray, goals: np.ndarray,
               distances: GoalDistances) -> list[int]:
        """Longest on its task plus distance to go first; no-goal vehicles last."""
        togo = distances.table[distances.rows * distances.cells + cells].astype(np.int64)
        togo = np.where(togo >= FAR, 0, togo)
        score = np.where(goals == NO_GOAL, -1, self._goal_clock.since + togo)
        tie = self._rng.random(len(cells))
        return np.lexsort((tie, -score)).tolist()

    def _replan(self, lattice: _Lattice, cells: np.ndarray, goals: np.ndarray,
                distances: GoalDistances) -> np.ndarray:
        """A ``(window + 1, n)`` conflict-free plan from ``cells`` (see the module doc)."""
        clock, limit, stats = self.clock, self.config.time_limit, self._stats
        began = clock()
        n, size = len(cells), distances.cells
        table = np.ascontiguousarray(distances.table).ravel().data  # ints, no numpy scalars
        searches = [(start, goal, row * size) for start, goal, row in
                    zip(cells.tolist(), goals.tolist(), distances.rows.tolist(), strict=True)]
        order = self._order(cells, goals, distances)
        restarts_until = began + RESTART_SHARE * limit
        found: dict[int, list[int]] = {}
        failed = -2
        while clock() <= restarts_until:
            found, failed = self._attempt(lattice, table, searches, order, restarts_until,
                                          Reservations(size))
            if failed < 0:
                break
            stats["failures"] += 1
            order = [failed] + [i for i in order if i != failed]
        if failed != -1:
            held = Reservations(size)
            held.parked = set(cells.tolist())
            found, _ = self._attempt(lattice, table, searches, order, began + limit, held)
            stats["parked_passes"] += 1
        paths = np.repeat(cells[None, :], self.config.window + 1, axis=0)
        for i, path in found.items():
            paths[:, i] = path
        if len(found) < n:
            stats["timeouts"] += 1
            stats["fallbacks"] += n - len(found)
        spent = clock() - began
        stats["replans"] += 1
        stats["planning_seconds"] += spent
        stats["max_replan_seconds"] = max(stats["max_replan_seconds"], spent)
        return paths

    def _attempt(self, lattice: _Lattice, table: Sequence[int],
                 searches: list[tuple[int, int, int]], order: list[int], deadline: float,
                 held: Reservations) -> tuple[dict[int, list[int]], int]:
        """Plan the vehicles in ``order`` against ``held`` until one fails or time is up.

        Returns:
            The paths found, and the vehicle that found none, ``-1`` if every vehicle was
            planned, or ``-2`` if the deadline stopped the attempt.
        """
        clock, window, size = self.clock, self.config.window, held.size
        found: dict[int, list[int]] = {}
        idle: list[int] = []
        for i in order:
            if clock() > deadline:
                return found, -2
            start, goal, base = searches[i]
            held.parked.discard(start)
            if goal == NO_GOAL:  # stay, or step aside and come back
                idle = idle or [1] * size
                idle[start] = 0
                path = window_search(start, start, idle, window, lattice.nbrs, held)
                idle[start] = 1
            else:
                path = window_search(start, goal, table[base:base + size], window,
                                     lattice.nbrs, held)
            if path is None:
                return found, i
            held.add(path)
            found[i] = path
        return found, -1

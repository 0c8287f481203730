"""Guided PIBT: one step of priority inheritance with backtracking (Okumura et al. 2022).

Each step every vehicle ranks its five actions by its distance-to-goal field (shortest-path
guidance; ties between equally good moves broken by seeded noise), and
:class:`~planners.shield.pibt.PIBTShield` turns the rankings into one joint move: vehicles
are served in priority order, a vehicle that wants the cell of one not yet served lends it
its priority (inheritance), and if that one cannot move away the first tries its next
choice (backtracking); LaCAM3's swap operation lets two vehicles pass in a corridor. The
joint move has no vertex, swap or obstacle conflict by construction, at every step.

Priorities (goal persistence, as in PIBT and LaCAM): a vehicle's priority is the number of
steps since it last reached a goal or was given one, plus a fixed per-vehicle fraction in
[0, 1) drawn from the seed at reset, so it rises while the vehicle is kept from its goal
and falls back when it gets there. A vehicle without a goal (``-1``) prefers to wait and
has the lowest priority, so the others push it out of their way; pushed, it prefers the
least connected free cell (a pocket or a wall side), out of the through traffic.

Traffic guidance (penalising moves against the neighbours' flow) is not included: the
plain distance ranking is what runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planners.errors import InstanceError
from planners.lifelong.state import NO_GOAL, GoalClock, check_step, sized
from planners.shield.fallback import planner_preferences
from planners.shield.frame import Frame, GoalDistances
from planners.shield.pibt import PIBTShield

TIE_NOISE = 0.5
"""Scale of the noise added to preferences: below the gap of 1 between distances, so it
only orders moves that are equally near the goal."""


@dataclass(frozen=True)
class GuidedPIBTConfig:
    """The tie-break seed and whether corridors use the swap operation."""

    seed: int = 0
    """Seed of the per-vehicle priority fractions and the tie-break noise (reset re-seeds)."""
    swap: bool = True
    """Use LaCAM3's swap operation in corridors (off: plain PIBT, which can deadlock there)."""

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InstanceError(f"GuidedPIBT seed must be an integer, got {self.seed!r}")
        if not isinstance(self.swap, bool):
            raise InstanceError(f"GuidedPIBT swap must be True or False, got {self.swap!r}")


class GuidedPIBT:
    """PIBT over distance-field preferences with goal-persistent priorities.

    Args:
        config: seed and swap setting.
    """

    name = "pibt"

    def __init__(self, config: GuidedPIBTConfig | None = None):
        self.config = config if config is not None else GuidedPIBTConfig()
        self._shield = PIBTShield(swap=self.config.swap)
        self._degree_frame: Frame | None = None
        self._degree = np.zeros(0, dtype=np.int64)
        self.reset(0)
        self._n: int | None = None  # until reset() or the first call sizes the episode

    def reset(self, n_vehicles: int) -> None:
        """Start an episode of ``n_vehicles``: new priority fractions, clock and stats."""
        self._n = n_vehicles
        self._rng = np.random.default_rng(self.config.seed)
        self._fraction = self._rng.random(n_vehicles)
        self._goal_clock = GoalClock(n_vehicles)
        self._shield.swaps = 0
        self._stats = dict.fromkeys(("steps", "planning_seconds", "swaps"), 0.0)

    @property
    def stats(self) -> dict[str, float]:
        """``steps``, ``planning_seconds`` (total) and ``swaps`` (corridor swaps started)."""
        return {**self._stats, "swaps": float(self._shield.swaps)}

    def __call__(self, frame: Frame, cells: np.ndarray, goals: np.ndarray,
                 distances: GoalDistances) -> np.ndarray:
        """``(n,)`` int64 collision-free actions for this step.

        Raises:
            InstanceError: inputs that do not fit (see :func:`check_step`).
        """
        began = time.perf_counter()
        cells, goals = check_step(frame, cells, goals, distances)
        if self._n is None:
            self.reset(len(cells))
        sized(self._n or 0, len(cells), "GuidedPIBT")
        since = self._goal_clock.update(cells, goals)
        preferences = self.preferences(frame, cells, goals, distances)
        idle = goals == NO_GOAL
        priorities = np.where(idle, -1.0, since) + self._fraction
        actions = self._shield(frame, cells, preferences, distances, priorities)
        self._stats["steps"] += 1
        self._stats["planning_seconds"] += time.perf_counter() - began
        return actions

    def preferences(self, frame: Frame, cells: np.ndarray, goals: np.ndarray,
                    distances: GoalDistances) -> np.ndarray:
        """``(n, 5)`` action scores: nearer the goal first, equal distances in random order;
        a vehicle without a goal prefers to wait, then the moves to the cells with the fewest
        free neighbours."""
        n = len(cells)
        noise = TIE_NOISE * self._rng.random((n, 5))
        if not n:
            return noise
        candidate = distances.at(cells[:, None] + frame.moves)
        score = planner_preferences(candidate) + noise
        idle = goals == NO_GOAL
        if idle.any():  # stay; pushed, prefer the least connected cell: out of the traffic
            targets = cells[idle, None] + frame.moves
            score[idle] = noise[idle] - self._degrees(frame)[targets]
            score[idle, 0] = 5.0
        return score

    def _degrees(self, frame: Frame) -> np.ndarray:
        """``(cells,)`` free 4-neighbours of every cell of ``frame`` (kept per frame)."""
        if self._degree_frame is not frame:
            free = frame.free.astype(np.int64)
            degrees = np.zeros_like(free)
            for move in frame.moves[1:].tolist():
                degrees += np.roll(free, -move)
            self._degree_frame, self._degree = frame, degrees
        return self._degree

"""CS-PIBT: a collision shield that runs PIBT over each vehicle's own preference order.

Veerapaneni et al. (ICAPS 2024, "Improving Learnt Local MAPF Policies with Heuristic
Search") make any decentralised policy collision-free by replacing PIBT's distance ranking
with the policy's ranking of its actions. Here each vehicle ranks the moves that do not
enter a blocked cell by its preference (a policy's probabilities or logits, higher first),
ties by its distance to its goal. Vehicles are served in priority order; one that wants a
cell held by a vehicle not yet served lends that vehicle its priority (priority
inheritance), and if the holder cannot move away the first tries its next choice
(backtracking). The joint move has no vertex, swap or obstacle conflict by construction.

PIBT alone deadlocks where two vehicles meet head-on in a corridor: each wants the other's
cell. The swap operation of LaCAM3 (Okumura 2023, "Engineering LaCAM*") detects that case
by walking the corridor (a chain of cells with one way on) and, when the corridor ends in a
branch where the pair can pass, makes the pusher retreat and pull the other along until
they reach it. The same check covers a vehicle that must clear the way for one behind it.
"""

from __future__ import annotations

import sys

import numpy as np

from planners.corridor import swap_possible, swap_required
from planners.shield.frame import Frame, GoalDistances

NO_VEHICLE = -1


def ranked_moves(frame: Frame, cells: np.ndarray, preferences: np.ndarray,
                 goals: GoalDistances) -> list[list[int]]:
    """Each vehicle's reachable next cells (its own included), best first.

    Args:
        frame: the lattice.
        cells: ``(n,)`` flat cells of the vehicles.
        preferences: ``(n, 5)`` scores of the five actions, higher preferred.
        goals: the vehicles' goal distances (the tie-break).
    """
    targets = cells[:, None] + frame.moves
    usable = frame.free[targets]
    usable[:, 0] = True
    score = np.where(usable, -np.asarray(preferences, dtype=np.float64), np.inf)
    order = np.lexsort((goals.at(targets), score), axis=1)
    ranked = np.take_along_axis(targets, order, axis=1).tolist()
    counts = usable.sum(axis=1).tolist()
    return [row[:count] for row, count in zip(ranked, counts, strict=True)]


def actions_of(frame: Frame, cells: np.ndarray, nxt: np.ndarray) -> np.ndarray:
    """``(n,)`` int64 actions that move the vehicles from ``cells`` to ``nxt``."""
    moves = cells[:, None] + frame.moves
    return np.argmax(moves == nxt[:, None], axis=1).astype(np.int64)


class PIBTShield:
    """One collision-free joint move from preferences (see the module doc).

    Args:
        swap: use the swap operation for corridors (off: plain CS-PIBT).
    """

    def __init__(self, swap: bool = True):
        self.swap = swap
        self.frame: Frame = Frame.from_grid(np.zeros((1, 1), dtype=bool))
        self.goals = GoalDistances(np.zeros(0, dtype=np.int16), np.zeros(0, np.int64), 0)
        self.ranked: list[list[int]] = []
        self.now: list[int] = []
        self.nxt: list[int] = []
        self.occ_now: dict[int, int] = {}
        self.occ_next: dict[int, int] = {}
        self.swaps = 0

    def __call__(self, frame: Frame, cells: np.ndarray, preferences: np.ndarray,
                 goals: GoalDistances, priorities: np.ndarray) -> np.ndarray:
        """``(n,)`` int64 actions with no vertex, swap or obstacle conflict.

        Args:
            frame: the lattice.
            cells: ``(n,)`` distinct flat free cells of the vehicles.
            preferences: ``(n, 5)`` scores of the five actions, higher preferred.
            goals: each vehicle's distance to its goal (tie-break and corridor test).
            priorities: ``(n,)`` who is served first (higher first).
        """
        cells = np.asarray(cells, dtype=np.int64)
        n = len(cells)
        self.frame, self.goals = frame, goals
        self.ranked = ranked_moves(frame, cells, preferences, goals)
        self.now = cells.tolist()
        self.nxt = [NO_VEHICLE] * n
        self.occ_now = {v: i for i, v in enumerate(self.now)}
        self.occ_next = {}
        if sys.getrecursionlimit() < 4 * n + 100:
            sys.setrecursionlimit(4 * n + 100)
        for i in np.argsort(-np.asarray(priorities), kind="stable").tolist():
            if self.nxt[i] == NO_VEHICLE:
                self._push(i)
        return actions_of(frame, cells, np.asarray(self.nxt, dtype=np.int64))

    def _push(self, i: int) -> bool:
        """Give vehicle ``i`` its best free next cell; False if it had to stay."""
        occ_now, occ_next, nxt = self.occ_now, self.occ_next, self.nxt
        here = self.now[i]
        choices = self.ranked[i]
        partner = self._swap_partner(i, choices[0]) if self.swap else NO_VEHICLE
        if partner != NO_VEHICLE:
            choices = choices[::-1]
        for rank, cell in enumerate(choices):
            if cell in occ_next:
                continue
            holder = occ_now.get(cell, NO_VEHICLE)
            if holder != NO_VEHICLE and nxt[holder] == here:
                continue  # the holder moves into our cell: a swap conflict
            occ_next[cell] = i
            nxt[i] = cell
            if (holder != NO_VEHICLE and holder != i and nxt[holder] == NO_VEHICLE
                    and not self._push(holder)):
                continue
            if (rank == 0 and partner != NO_VEHICLE and nxt[partner] == NO_VEHICLE
                    and here not in occ_next):
                occ_next[here] = partner  # the partner follows into the cell we leave
                nxt[partner] = here
                self.swaps += 1
            return True
        occ_next[here] = i
        nxt[i] = here
        return False

    def _swap_partner(self, i: int, wanted: int) -> int:
        """The vehicle ``i`` should swap with by retreating, or :data:`NO_VEHICLE`."""
        here = self.now[i]
        if wanted == here:
            return NO_VEHICLE
        occ_now = self.occ_now
        j = occ_now.get(wanted, NO_VEHICLE)
        if (j != NO_VEHICLE and self.nxt[j] == NO_VEHICLE
                and self._swap_required(i, j, here, wanted)
                and swap_possible(self._corridor_step, wanted, here)):
            return j
        for cell in self.frame.neighbours(here):  # clear the way for a vehicle behind
            k = occ_now.get(cell, NO_VEHICLE)
            if k == NO_VEHICLE or cell == wanted:
                continue
            if (self._swap_required(k, i, here, wanted)
                    and swap_possible(self._corridor_step, wanted, here)):
                return k
        return NO_VEHICLE

    def _corridor_step(self, behind: int, ahead: int) -> tuple[int, int]:
        """Ways on from ``ahead`` other than back to ``behind``: their count and one of them."""
        ways, onward = 0, ahead
        for cell in self.frame.neighbours(ahead):
            if cell != behind:
                ways += 1
                onward = cell
        return ways, onward

    def _swap_required(self, pusher: int, puller: int, pusher_at: int, puller_at: int) -> bool:
        """Whether ``pusher`` (towards its goal) and ``puller`` (towards ``pusher``'s cell)
        block each other in a corridor (:func:`planners.corridor.swap_required`). Never for
        two vehicles with one goal: neither needs the other's side of it."""
        rows = self.goals.rows
        if rows[pusher] == rows[puller]:
            return False
        table, cells = self.goals.table, self.goals.cells
        first, second = int(rows[pusher]) * cells, int(rows[puller]) * cells
        return swap_required(table[first:first + cells], table[second:second + cells],
                             self._corridor_step, pusher_at, puller_at)

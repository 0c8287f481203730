"""When two PIBT agents must swap: the corridor walk shared by the collision shield and the
large-fleet PIBT (Okumura et al. 2022's swap operation, as LaCAM* and CS-PIBT use it).

A pusher heading on past its neighbour's cell and a puller heading back past the pusher's
meet head-on; in a corridor with no branch before one of them arrives, neither can let the
other by, so the puller retreats with the pusher until a branch lets them swap. Both walks
take ``onward(behind, ahead)``: the number of ways on from ``ahead`` other than back to
``behind``, and one of them; the callers decide what counts as a way (a dead end where an
agent sits on its goal does not, for the fleet planner).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

Onward = Callable[[int, int], tuple[int, int]]
"""``onward(behind, ahead) -> (ways, one way)``, see the module doc."""
Distance = Sequence[float] | np.ndarray
"""An agent's distance to its goal, indexed by cell (a list or an array row: indexed
directly, as the planners' inner loops need)."""


def swap_required(pusher: Distance, puller: Distance, onward: Onward, pusher_at: int,
                  puller_at: int) -> bool:
    """Whether the pusher (at ``pusher_at``, heading on past ``puller_at``) and the puller
    (at ``puller_at``, heading back past ``pusher_at``) block each other in a corridor with
    no branch before the pusher's way stops descending."""
    behind, ahead = pusher_at, puller_at
    while pusher[ahead] < pusher[behind]:
        ways, next_cell = onward(behind, ahead)
        if ways >= 2:
            return False  # a branch: the puller can step aside there
        if ways == 0:
            break
        behind, ahead = ahead, next_cell
    return puller[behind] < puller[ahead] and (
        pusher[behind] == 0 or pusher[ahead] < pusher[behind])


def swap_possible(onward: Onward, pusher_at: int, puller_at: int) -> bool:
    """Whether retreating from ``puller_at`` (away from ``pusher_at``) reaches a branch."""
    behind, ahead = pusher_at, puller_at
    while ahead != pusher_at:
        ways, next_cell = onward(behind, ahead)
        if ways >= 2:
            return True
        if ways == 0:
            return False
        behind, ahead = ahead, next_cell
    return False

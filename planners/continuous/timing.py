"""Space-time scheduling of one vehicle's actions around the timed trajectories of others.

Prioritized planning needs a later vehicle to avoid the earlier ones in time, not just in
space. :func:`schedule` keeps the vehicle's path (its action sequence) and chooses when to
execute each action, inserting waits: a breadth-first search over ``(actions done, time)``
advanced one time layer at a time as boolean arrays (path-velocity decomposition, Kant and
Zucker 1986). A step is allowed when the vehicle's swept disc and every other vehicle's,
both moving straight over that step, stay at least ``gap`` apart, which is exactly the env's
vehicle collision test. Once its actions are done the vehicle parks; the search ends at the
first time from which the parked vehicle stays clear of the others for good.
"""

from __future__ import annotations

import numpy as np

from warehouse.actions import NOOP
from warehouse.collide import point_segment_distance


def _clear(own_from: np.ndarray, own_to: np.ndarray, other_from: np.ndarray,
           other_to: np.ndarray, gap: float) -> np.ndarray:
    """``(L,)``: moves ``own_from -> own_to`` ``(L, 2)`` keep ``gap`` from all ``(m, 2)`` others."""
    offset = own_from[:, None, :] - other_from[None]
    drift = (own_to - own_from)[:, None, :] - (other_to - other_from)[None]
    closest = point_segment_distance(np.zeros(2), offset, offset + drift)
    return np.asarray((closest >= gap).all(axis=1))


def _at(trajectory: np.ndarray, t: int) -> np.ndarray:
    return trajectory[min(t, len(trajectory) - 1)]


def schedule(
    actions: np.ndarray,
    positions: np.ndarray,
    others: np.ndarray,
    gap: float,
    horizon: int,
) -> np.ndarray | None:
    """The actions with waits inserted so that the vehicle never comes within ``gap`` of another.

    Args:
        actions: ``(L,)`` the vehicle's actions.
        positions: ``(L + 1, 2)`` its centre before the first and after every action.
        others: ``(T, m, 2)`` the other vehicles' centres at every time step (each stays at
            its last position after ``T - 1``).
        gap: least distance between two centres (two radii, plus a margin).
        horizon: latest time step the vehicle may finish at.

    Returns:
        ``(T',)`` actions (``NOOP`` for the waits), or None if no schedule within the horizon.
    """
    length = len(actions)
    if others.shape[1] == 0:
        return np.asarray(actions, dtype=np.int64)
    last = len(others) - 1
    parked = positions[-1:]
    # parked_ok[t]: the parked vehicle is clear of the others from time t on.
    parked_ok = np.empty(last + 2, dtype=bool)
    parked_ok[last] = parked_ok[last + 1] = _clear(parked, parked, others[last], others[last],
                                                   gap)[0]
    for t in range(last - 1, -1, -1):
        parked_ok[t] = parked_ok[t + 1] and _clear(parked, parked, others[t], others[t + 1],
                                                   gap)[0]
    reach = np.zeros(length + 1, dtype=bool)
    reach[0] = True
    layers, moves, waits = [reach], [], []
    for t in range(horizon):
        here, there = _at(others, t), _at(others, t + 1)
        move_ok = _clear(positions[:-1], positions[1:], here, there, gap)
        wait_ok = _clear(positions, positions, here, there, gap)
        nxt = reach & wait_ok
        nxt[1:] |= reach[:-1] & move_ok
        moves.append(move_ok)
        waits.append(wait_ok)
        layers.append(nxt)
        reach = nxt
        if not reach.any():
            return None
        if reach[length] and parked_ok[min(t + 1, last + 1)]:
            return _unroll(actions, layers, moves)
    return None


def _unroll(actions: np.ndarray, layers: list[np.ndarray], moves: list[np.ndarray]) -> np.ndarray:
    """Walk the layers back from the finished state to the executed action sequence."""
    index = len(actions)
    out = []
    for t in range(len(layers) - 1, 0, -1):
        if index > 0 and layers[t - 1][index - 1] and moves[t - 1][index - 1]:
            index -= 1
            out.append(int(actions[index]))
        else:
            out.append(NOOP)
    return np.asarray(out[::-1], dtype=np.int64)

"""Plans to env actions and back, on the lattice action table of :mod:`warehouse.actions`.

:func:`paths_to_actions` turns per-vehicle paths (which end at different times) into one
``(T, n)`` array of actions, ``T`` the makespan: a vehicle whose path has ended waits.
:func:`actions_to_paths` replays actions without collisions or walls, the inverse.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planners.errors import PathError
from planners.grid.conflicts import padded
from warehouse.actions import MOVES


def paths_to_actions(paths: Sequence[np.ndarray]) -> np.ndarray:
    """``(T, n)`` int64 env actions following ``n`` paths of ``(col, row)`` cells.

    Raises:
        PathError: if there are no paths or two consecutive cells are not a lattice move
            (e.g. a diagonal step of an 8-connected plan).
    """
    if len(paths) == 0:
        raise PathError("no paths to convert")
    pos = padded(paths)
    delta = pos[:, 1:] - pos[:, :-1]
    # (dcol, drow) in {-1, 0, 1}^2 indexes a 3 x 3 table of actions; -1 marks non-moves.
    table = np.full((3, 3), -1, dtype=np.int64)
    for action, (dc, dr) in enumerate(MOVES.tolist()):
        table[dc + 1, dr + 1] = action
    inside = (np.abs(delta) <= 1).all(axis=-1)
    clipped = np.clip(delta, -1, 1) + 1
    actions = np.where(inside, table[clipped[..., 0], clipped[..., 1]], -1)
    bad = np.argwhere(actions < 0)
    if len(bad):
        i, t = (int(x) for x in bad[0])
        raise PathError(
            f"vehicle {i} jumps from {tuple(pos[i, t].tolist())} to "
            f"{tuple(pos[i, t + 1].tolist())} at step {t}; only wait and N/E/S/W moves exist"
        )
    return actions.T.copy()


def actions_to_paths(starts: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``(T + 1, n, 2)`` cells visited by applying ``(T, n)`` actions from ``(n, 2)`` starts.

    Pure kinematics: walls and collisions are not checked (the env does that).

    Raises:
        PathError: on an action outside ``0 .. 4`` or mismatched shapes.
    """
    acts = np.asarray(actions, dtype=np.int64)
    start = np.asarray(starts, dtype=np.int64).reshape(-1, 2)
    if acts.ndim != 2 or acts.shape[1] != len(start):
        raise PathError(f"actions must be (T, {len(start)}), got {acts.shape}")
    if acts.size and (acts.min() < 0 or acts.max() >= len(MOVES)):
        raise PathError(f"actions must lie in 0 .. {len(MOVES) - 1}")
    steps = MOVES[acts]
    return np.concatenate([start[None], start[None] + np.cumsum(steps, axis=0)], axis=0)

"""The action tables of both motion models, shared by the env and the planners' converters."""

from __future__ import annotations

import reprlib
from typing import Any

import numpy as np

from warehouse.errors import ActionError

WAIT = 0
NORTH = 1
"""Move to row - 1 (y decreases: up in the map files)."""
EAST = 2
"""Move to col + 1."""
SOUTH = 3
"""Move to row + 1."""
WEST = 4
"""Move to col - 1."""
NUM_ACTIONS = 5

ACTION_NAMES = ("wait", "north", "east", "south", "west")
NOOP = 0
FORWARD = 1
"""Continuous model: drive ``linear_step`` metres along the heading."""
BACKWARD = 2
"""Continuous model: drive ``linear_step`` metres against the heading."""
TURN_LEFT = 3
"""Continuous model: turn ``angular_step_deg`` anticlockwise on the map (north up)."""
TURN_RIGHT = 4
"""Continuous model: turn ``angular_step_deg`` clockwise on the map."""
CONTINUOUS_ACTION_NAMES = ("noop", "forward", "backward", "turn left", "turn right")
"""Both models have ``NUM_ACTIONS`` actions, so one policy head fits either."""

MOVES = np.array([[0, 0], [0, -1], [1, 0], [0, 1], [-1, 0]], dtype=np.int64)
"""``MOVES[a]`` is the ``(dcol, drow)`` of action ``a``."""


def action_array(actions: Any) -> np.ndarray:
    """``actions`` as a numeric array, or an :class:`ActionError` naming what was given (a
    string, None, a dict, a ragged list)."""
    try:
        array = np.asarray(actions)
    except (TypeError, ValueError):
        array = None
    if array is None or array.dtype.kind not in "biuf":
        shown = " ".join(reprlib.repr(actions).split())
        raise ActionError(
            f"actions must be integers in [0, {NUM_ACTIONS - 1}], got {type(actions).__name__} "
            f"{shown}"
        )
    return array


def validate_actions(
    actions: Any, shape: tuple[int, int], names: tuple[str, ...]
) -> np.ndarray:
    """A ``(B, n)`` integer action array as int64, or an :class:`ActionError` that names what
    was given, or the env and the vehicle whose action is out of range.

    Args:
        actions: the actions, one per env and vehicle.
        shape: the expected ``(envs, vehicles)``.
        names: the motion model's action names, for the message.
    """
    actions = action_array(actions)
    if actions.shape != shape:
        raise ActionError(f"actions must have shape {shape} (envs, vehicles), got {actions.shape}")
    # Compared before the cast, so that NaN, inf and 1e300 are not wrapped into range.
    bad = (actions < 0) | (actions >= NUM_ACTIONS)
    if actions.dtype.kind == "f":
        bad |= actions != np.floor(actions)  # NaN too
    if bad.any():
        env, vehicle = np.argwhere(bad)[0]
        raise ActionError(
            f"action {actions[env, vehicle]} of vehicle {vehicle} in env {env} is not one of "
            f"the integers 0..{NUM_ACTIONS - 1} ({', '.join(names)})"
        )
    return actions.astype(np.int64)

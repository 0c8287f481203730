"""The action tables of both motion models, shared by the env and the planners' converters."""

from __future__ import annotations

import numpy as np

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


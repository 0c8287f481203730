"""Paths in metres to the continuous env's discrete actions.

The vehicle can only drive ``linear_step`` along one of a finite set of headings, so it
cannot follow an arbitrary polyline exactly. :func:`track_path` follows the path waypoint by
waypoint: between two waypoints a small A* over the env's own motion primitives (forward,
backward, turn left, turn right; unit cost each) finds the fewest actions that bring the
vehicle's centre within a tolerance of the next waypoint, every drive checked by the swept-
disc test the env uses. A waypoint the primitives cannot reach is skipped; the last one (a
cargo) must be reached within the pick radius.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from planners.continuous.model import FreeSpace, Unicycle
from warehouse.actions import BACKWARD, FORWARD, TURN_LEFT, TURN_RIGHT
from warehouse.collide import point_segment_distance

_QUANTUM = 0.01
"""Metres: poses closer than this (same heading) are one search state."""
_WEIGHT = 1.3
"""Weighted A*: a few more actions than optimal, many fewer expansions."""


@dataclass(frozen=True)
class Tracked:
    """Actions that follow a path, and the pose ``(x, y, heading index)`` after each."""

    actions: tuple[int, ...]
    poses: tuple[tuple[float, float, int], ...]


def _backtrack(parent: dict, key: tuple) -> tuple[list[int], list[tuple[float, float, int]]]:
    actions, poses = [], []
    while parent[key][0] is not None:
        prev, action, pose = parent[key]
        actions.append(action)
        poses.append(pose)
        key = prev
    return actions[::-1], poses[::-1]


def drive_to(
    space: FreeSpace,
    model: Unicycle,
    pose: tuple[float, float, int],
    goal: tuple[float, float],
    tolerance: float,
    max_expansions: int = 20_000,
) -> Tracked | None:
    """Fewest-action drive (weighted A*) from ``pose`` until the centre passes within
    ``tolerance`` of ``goal``; None if the primitives cannot get there."""
    headings = model.headings
    unit = np.array([[math.cos(k * model.angular_step), math.sin(k * model.angular_step)]
                     for k in range(headings)])
    goal_xy = np.asarray(goal, dtype=np.float64)
    step = model.linear_step

    def key_of(x: float, y: float, k: int) -> tuple[int, int, int]:
        return round(x / _QUANTUM), round(y / _QUANTUM), k

    def h(x: float, y: float) -> float:
        return max(0.0, math.hypot(x - goal[0], y - goal[1]) - tolerance) / step

    start_key = key_of(*pose)
    if math.hypot(pose[0] - goal[0], pose[1] - goal[1]) <= tolerance:
        return Tracked((), ())
    parent: dict = {start_key: (None, None, pose)}
    cost = {start_key: 0}
    frontier = [(_WEIGHT * h(pose[0], pose[1]), 0, start_key, pose)]
    expansions = 0
    while frontier and expansions < max_expansions:
        _, g, key, (x, y, k) = heapq.heappop(frontier)
        if g > cost[key]:
            continue
        expansions += 1
        here = np.array([x, y])
        ahead = here + np.array([unit[k], -unit[k]]) * step
        free = space.clear(np.stack([here, here]), ahead)
        reach = point_segment_distance(goal_xy, here, ahead)
        successors = [
            (TURN_LEFT, (x, y, (k - 1) % headings), True, False),
            (TURN_RIGHT, (x, y, (k + 1) % headings), True, False),
        ]
        for i, action in enumerate((FORWARD, BACKWARD)):
            nx, ny = float(ahead[i, 0]), float(ahead[i, 1])
            successors.append((action, (nx, ny, k), bool(free[i]), bool(reach[i] <= tolerance)))
        for action, child, ok, arrived in successors:
            if not ok:
                continue
            child_key = key_of(*child)
            if child_key in cost and cost[child_key] <= g + 1:
                continue
            cost[child_key] = g + 1
            parent[child_key] = (key, action, child)
            if arrived:
                actions, poses = _backtrack(parent, child_key)
                return Tracked(tuple(actions), tuple(poses))
            heapq.heappush(frontier, (g + 1 + _WEIGHT * h(child[0], child[1]), g + 1,
                                      child_key, child))
    return None


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline ``points`` with extra points so that no segment is longer than ``spacing``."""
    out = [points[0]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        pieces = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        out.extend(a + (b - a) * (i / pieces) for i in range(1, pieces + 1))
    return np.asarray(out)


def track_path(
    space: FreeSpace,
    model: Unicycle,
    pose: tuple[float, float, int],
    points: np.ndarray,
    final_tolerance: float,
    spacing: float = 1.5,
) -> Tracked | None:
    """Actions that drive from ``pose`` along the ``(T, 2)`` path ``points`` to its last point.

    Intermediate waypoints (``spacing`` metres apart at most) are reached within half a
    drive step or skipped; the last within ``final_tolerance``. None if the last is not reached.
    """
    waypoints = densify(np.asarray(points, dtype=np.float64)[:, :2], spacing)
    actions: list[int] = []
    poses: list[tuple[float, float, int]] = []
    via = max(model.linear_step / 2, final_tolerance)
    for i, waypoint in enumerate(waypoints[1:], start=1):
        last = i == len(waypoints) - 1
        leg = drive_to(space, model, pose, tuple(waypoint), final_tolerance if last else via)
        if leg is None:
            if last:
                return None
            continue
        actions.extend(leg.actions)
        poses.extend(leg.poses)
        if leg.poses:
            pose = leg.poses[-1]
    return Tracked(tuple(actions), tuple(poses))

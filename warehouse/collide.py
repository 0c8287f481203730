"""Vectorized disc collision checks for the continuous engine's hot path.

These answer, for whole batches at once, the questions :class:`warehouse.geometry.CollisionWorld`
answers one at a time with FCL: does a disc swept along a straight segment touch a box
obstacle (with yaw) or leave the walled world, and do two discs moving straight over the same
step come closer than the sum of their radii. The tests check them against FCL on random
configurations.

The distance from a segment to a convex box is zero if they intersect, and otherwise attained
at a segment end or a box corner, so it is the least of four corner-to-segment and two
end-to-box distances.
"""

from __future__ import annotations

import math

import numpy as np

from warehouse.layout import Box


class BoxArrays:
    """A layout's boxes as arrays: centres ``(M, 2)``, half sizes ``(M, 2)``, yaw cos/sin."""

    def __init__(self, boxes: tuple[Box, ...]):
        self.count = len(boxes)
        self.center = np.array([b.center for b in boxes], dtype=np.float64).reshape(-1, 2)
        self.half = np.array([b.size for b in boxes], dtype=np.float64).reshape(-1, 2) / 2
        yaw = np.radians([b.yaw_deg for b in boxes])
        self.cos, self.sin = np.cos(yaw), np.sin(yaw)

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """``(..., 2)`` world points to ``(..., M, 2)`` coordinates in each box's frame."""
        d = points[..., None, :] - self.center
        x = d[..., 0] * self.cos + d[..., 1] * self.sin
        y = -d[..., 0] * self.sin + d[..., 1] * self.cos
        return np.stack([x, y], axis=-1)


def _point_box_distance(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance of box-frame points ``(..., M, 2)`` to boxes ``[-h, h]`` (0 inside)."""
    excess = np.maximum(np.abs(local) - half, 0.0)
    return np.hypot(excess[..., 0], excess[..., 1])


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``p`` to segments ``a -> b`` (broadcast over leading axes)."""
    ab = b - a
    length2 = (ab * ab).sum(-1)
    t = np.clip(((p - a) * ab).sum(-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    offset = p - (a + t[..., None] * ab)
    distance: np.ndarray = np.sqrt((offset * offset).sum(-1))
    return distance


def _segment_crosses_box(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Whether box-frame segments ``a -> b`` ``(..., M, 2)`` meet the boxes (slab test)."""
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (-half - a) / d
        t1 = (half - a) / d
    parallel = d == 0
    inside_slab = np.abs(a) <= half
    lo = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t0, t1))
    hi = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t0, t1))
    enter = np.maximum(lo.max(-1), 0.0)
    leave = np.minimum(hi.min(-1), 1.0)
    return enter <= leave


def segment_box_distance(start: np.ndarray, end: np.ndarray, boxes: BoxArrays) -> np.ndarray:
    """``(..., M)`` distances from the segments ``start -> end`` ``(..., 2)`` to every box."""
    a, b = boxes.to_local(start), boxes.to_local(end)
    ends = np.minimum(_point_box_distance(a, boxes.half), _point_box_distance(b, boxes.half))
    signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=np.float64)
    corners = signs[:, None, :] * boxes.half  # (4, M, 2)
    corner_dist = point_segment_distance(
        corners, a[..., None, :, :], b[..., None, :, :]
    ).min(axis=-2)
    distance = np.minimum(ends, corner_dist)
    return np.where(_segment_crosses_box(a, b, boxes.half), 0.0, distance)


def outside_world(points: np.ndarray, size: tuple[float, float], radius: float) -> np.ndarray:
    """Whether discs of ``radius`` at ``(..., 2)`` points cross the world's walls."""
    x, y = points[..., 0], points[..., 1]
    return (x < radius) | (y < radius) | (x > size[0] - radius) | (y > size[1] - radius)


def moving_discs_closest(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """``(B, n, n)`` least distance between every pair of discs moving straight ``start -> end``.

    ``start``/``end`` are ``(B, n, 2)``; both discs of a pair move over the same time interval
    at constant velocity, so their offset moves along a segment.
    """
    offset = start[:, :, None, :] - start[:, None, :, :]
    drift = (end - start)[:, :, None, :] - (end - start)[:, None, :, :]
    return point_segment_distance(np.zeros(2), offset, offset + drift)


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angles wrapped into ``[-pi, pi)``."""
    return (theta + math.pi) % (2 * math.pi) - math.pi

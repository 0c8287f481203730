"""Shortest paths of a disc among a layout's boxes: the reduced visibility graph.

The configuration-space obstacle of a box (any yaw) for a disc of radius ``r`` is the box
grown by ``r``, a rounded rectangle. Each is replaced by the convex polygon circumscribing
it: the four grown sides plus ``ARC_SEGMENTS - 1`` more tangents to each quarter-circle
corner, so the polygon contains the true obstacle and lies within ``r / cos(pi / (4 *
ARC_SEGMENTS)) - r`` (0.12 % of ``r``) of it. The walls leave the centre the convex box
``[r, w - r] x [r, h - r]``. A shortest path among convex polygons bends only at polygon
vertices it is tangent to (Lozano-Perez & Wesley 1979), so the graph holds the vertices
inside no other polygon (overlapping polygons merge this way) and inside the wall box, plus
start and goal, joined by straight edges that are tangent at their polygon vertices and
cross no polygon interior (separating-axis tests, vectorised with numpy); networkx's
Dijkstra finds the path.

The result is the exact shortest path around the polygons: a hair longer than the true
shortest path of the disc, and missing only paths through gaps that the polygons close
and the true obstacles leave open by less than that 0.12 %.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import networkx as nx
import numpy as np

from warehouse.layout import Layout

ARC_SEGMENTS = 16
"""Tangent segments replacing each rounded (quarter-circle) corner of a grown box."""
_CHUNK = 4096
"""Segments tested against all polygons at once (bounds the temporary arrays)."""


@dataclass(frozen=True)
class _Roadmap:
    """The query-independent part of the visibility graph of one layout."""

    vertices: np.ndarray  # (P, V, 2) polygon vertices, counter-clockwise
    normals: np.ndarray  # (P, V, 2) unit outward normals of edge k = vertices[k] -> [k + 1]
    offsets: np.ndarray  # (P, V) normals . vertices: inside means normals . x < offsets
    nodes: np.ndarray  # (N, 2) usable polygon vertices
    before: np.ndarray  # (N, 2) each node's predecessor on its polygon
    after: np.ndarray  # (N, 2) each node's successor on its polygon
    edges: tuple[tuple[int, int, float], ...]  # node-to-node edges with their lengths
    low: np.ndarray  # (2,) lower corner of the box the disc centre may occupy
    high: np.ndarray  # (2,) upper corner
    eps: float  # geometric tolerance in metres


def grown_polygon(corners: np.ndarray, radius: float, arcs: int = ARC_SEGMENTS) -> np.ndarray:
    """The ``(4 * arcs, 2)`` convex polygon circumscribing a box of ``corners`` grown by ``radius``.

    Args:
        corners: ``(4, 2)`` box corners, counter-clockwise.
        radius: the growth (the disc radius).
        arcs: tangent segments per rounded corner.
    """
    out = []
    half = math.pi / (4 * arcs)  # half the angle between neighbouring tangents
    reach = radius / math.cos(half)
    for k in range(4):
        before, corner = corners[k - 1], corners[k]
        dx, dy = corner - before
        start = math.atan2(-dx, dy)  # outward normal of the incoming side, for CCW order
        angles = start + (2 * np.arange(arcs) + 1) * half
        out.append(corner + reach * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    return np.concatenate(out)


def _inside_any(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                eps: float) -> np.ndarray:
    """``(M,)`` bool: the point lies strictly inside some polygon."""
    if normals.size == 0:
        return np.zeros(len(points), dtype=bool)
    depth = np.einsum("pvk,mk->mpv", normals, points) - offsets[None]
    return (depth < -eps).all(axis=2).any(axis=1)


def _blocked(a: np.ndarray, b: np.ndarray, road: _Roadmap) -> np.ndarray:
    """``(M,)`` bool: segment ``a[i] -> b[i]`` meets some polygon's interior."""
    out = np.zeros(len(a), dtype=bool)
    if road.vertices.size == 0:
        return out
    for lo in range(0, len(a), _CHUNK):
        sa, sb = a[lo : lo + _CHUNK], b[lo : lo + _CHUNK]
        ea = np.einsum("pvk,mk->mpv", road.normals, sa) - road.offsets[None]
        eb = np.einsum("pvk,mk->mpv", road.normals, sb) - road.offsets[None]
        by_edge = ((ea >= -road.eps) & (eb >= -road.eps)).any(axis=2)
        d = sb - sa
        d = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
        rel = road.vertices[None] - sa[:, None, None, :]
        side = d[:, None, None, 0] * rel[..., 1] - d[:, None, None, 1] * rel[..., 0]
        by_line = (side >= -road.eps).all(axis=2) | (side <= road.eps).all(axis=2)
        out[lo : lo + _CHUNK] = (~(by_edge | by_line)).any(axis=1)
    return out


def _tangent(origin: np.ndarray, target: np.ndarray, before: np.ndarray, after: np.ndarray,
             eps: float) -> np.ndarray:
    """Whether both polygon neighbours of ``origin`` lie on one side of ``origin -> target``."""
    d = target - origin
    d = d / np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-300)[..., None]

    def side(q: np.ndarray) -> np.ndarray:
        rel = q - origin
        return d[..., 0] * rel[..., 1] - d[..., 1] * rel[..., 0]

    s1, s2 = side(before), side(after)
    return ~(((s1 > eps) & (s2 < -eps)) | ((s1 < -eps) & (s2 > eps)))


@lru_cache(maxsize=16)
def _roadmap(layout: Layout) -> _Roadmap:
    r = layout.vehicle_radius
    w, h = layout.size
    eps = 1e-9 * max(w, h)
    polys = [grown_polygon(box.corners(), r) for box in layout.obstacles]
    vertices = np.array(polys).reshape(len(polys), 4 * ARC_SEGMENTS, 2)
    edge = np.roll(vertices, -1, axis=1) - vertices
    normals = np.stack([edge[..., 1], -edge[..., 0]], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    offsets = np.einsum("pvk,pvk->pv", normals, vertices)
    low, high = np.array([r, r]), np.array([w - r, h - r])
    flat = vertices.reshape(-1, 2)
    before = np.roll(vertices, 1, axis=1).reshape(-1, 2)
    after = np.roll(vertices, -1, axis=1).reshape(-1, 2)
    keep = ((flat >= low - eps) & (flat <= high + eps)).all(axis=1)
    keep &= ~_inside_any(flat, normals, offsets, eps)
    nodes, before, after = flat[keep], before[keep], after[keep]
    road = _Roadmap(vertices, normals, offsets, nodes, before, after, (), low, high, eps)
    i, j = np.triu_indices(len(nodes), k=1)
    ok = _tangent(nodes[i], nodes[j], before[i], after[i], eps)
    ok &= _tangent(nodes[j], nodes[i], before[j], after[j], eps)
    i, j = i[ok], j[ok]
    free = ~_blocked(nodes[i], nodes[j], road)
    i, j = i[free], j[free]
    lengths = np.hypot(*(nodes[j] - nodes[i]).T)
    edges = tuple(zip(i.tolist(), j.tolist(), lengths.tolist(), strict=True))
    return _Roadmap(vertices, normals, offsets, nodes, before, after, edges, low, high, eps)


def visibility_shortest_path(
    layout: Layout, start: Sequence[float], goal: Sequence[float]
) -> tuple[float, np.ndarray] | None:
    """The shortest path of the vehicle's disc from ``start`` to ``goal`` (metres).

    Returns:
        ``(length, points)`` with ``points`` a read-only ``(K, 2)`` array of the path's
        corners from start to goal, or ``None`` when the polygon world has no path (also
        when start or goal lies inside a grown box or off the wall box).
    """
    road = _roadmap(layout)
    ends = np.array([start[:2], goal[:2]], dtype=np.float64)
    in_box = ((ends >= road.low - road.eps) & (ends <= road.high + road.eps)).all(axis=1)
    if not in_box.all() or _inside_any(ends, road.normals, road.offsets, road.eps).any():
        return None
    n = len(road.nodes)
    graph = nx.Graph()
    graph.add_nodes_from(range(n + 2))
    graph.add_weighted_edges_from(road.edges)
    if not _blocked(ends[:1], ends[1:], road)[0]:
        graph.add_edge(n, n + 1, weight=float(np.hypot(*(ends[1] - ends[0]))))
    for k, end in enumerate(ends):
        origin = np.broadcast_to(end, road.nodes.shape)
        ok = _tangent(road.nodes, origin, road.before, road.after, road.eps)
        idx = np.flatnonzero(ok)
        idx = idx[~_blocked(origin[idx], road.nodes[idx], road)]
        lengths = np.hypot(*(road.nodes[idx] - end).T)
        graph.add_weighted_edges_from(
            zip([n + k] * len(idx), idx.tolist(), lengths.tolist(), strict=True)
        )
    try:
        length, route = nx.single_source_dijkstra(graph, n, n + 1, weight="weight")
    except nx.NetworkXNoPath:
        return None
    lookup = np.vstack([road.nodes, ends])
    points = lookup[route]
    points.setflags(write=False)
    return float(length), points

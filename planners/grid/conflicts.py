"""Vertex and swap conflicts between paths (the MAPF conflicts of Stern et al. 2019).

Paths are padded: a vehicle stays on its last cell after its path ends. A vertex conflict is
two vehicles on one cell at one time; a swap (edge) conflict is two vehicles exchanging
cells between ``t - 1`` and ``t``. :func:`first_conflict` checks whole plans with numpy;
:func:`pair_conflicts` is the CBS inner routine on cell ids.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

VERTEX = 0
EDGE = 1

IdConflict = tuple[int, int, int, int, int, int]
"""``(t, kind, i, j, a, b)``: vertex at ``a`` (``b == a``), or ``i`` moves ``a -> b`` and
``j`` moves ``b -> a``, arriving at ``t``."""


@dataclass(frozen=True)
class Conflict:
    """A conflict in a plan of ``(col, row)`` paths.

    Attributes:
        kind: ``"vertex"`` or ``"swap"``.
        time: the time step at which it happens (arrival time for a swap).
        agents: the two vehicles, lower index first.
        cells: the shared cell (vertex) or the two exchanged cells (swap), as ``(col, row)``.
    """

    kind: str
    time: int
    agents: tuple[int, int]
    cells: tuple[tuple[int, int], ...]


def padded(paths: Sequence[np.ndarray], horizon: int | None = None) -> np.ndarray:
    """``(n, T, 2)`` positions, each path extended by waiting on its last cell."""
    length = max(len(p) for p in paths) if horizon is None else horizon
    out = np.empty((len(paths), length, 2), dtype=np.int64)
    for i, p in enumerate(paths):
        arr = np.asarray(p, dtype=np.int64).reshape(-1, 2)
        m = min(len(arr), length)
        out[i, :m] = arr[:m]
        out[i, m:] = arr[m - 1]
    return out


def first_conflict(paths: Sequence[np.ndarray]) -> Conflict | None:
    """The earliest vertex or swap conflict of a plan, or ``None`` if it is conflict-free."""
    if len(paths) < 2:
        return None
    pos = padded(paths)
    n, horizon, _ = pos.shape
    code = pos[..., 0] * (int(pos[..., 1].max()) + 1) + pos[..., 1]
    found: list[Conflict] = []
    order = np.argsort(code, axis=0, kind="stable")
    sorted_code = np.take_along_axis(code, order, axis=0)
    dup_i, dup_t = np.nonzero(sorted_code[1:] == sorted_code[:-1])
    if len(dup_t):
        k = int(np.argmin(dup_t))
        t = int(dup_t[k])
        a, b = sorted(int(x) for x in order[dup_i[k] : dup_i[k] + 2, t])
        found.append(Conflict("vertex", t, (a, b), (tuple(pos[a, t].tolist()),)))
    if horizon > 1:
        src, dst = code[:, :-1], code[:, 1:]
        moving = src != dst
        lo, hi = np.minimum(src, dst), np.maximum(src, dst)
        span = int(code.max()) + 1
        key = np.where(moving, (np.arange(1, horizon)[None, :] * span + lo) * span + hi, -1)
        flat = key.ravel()
        idx = np.flatnonzero(flat >= 0)
        srt = idx[np.argsort(flat[idx], kind="stable")]
        same = np.flatnonzero(flat[srt[1:]] == flat[srt[:-1]])
        if len(same):
            hits = [(int(srt[s] % (horizon - 1)) + 1, int(srt[s] // (horizon - 1)),
                     int(srt[s + 1] // (horizon - 1))) for s in same]
            t, a, b = min(hits)
            a, b = min(a, b), max(a, b)
            cells = (tuple(pos[a, t - 1].tolist()), tuple(pos[a, t].tolist()))
            found.append(Conflict("swap", t, (a, b), cells))
    return min(found, key=lambda c: c.time) if found else None


def pair_conflicts(
    i: int, pi: Sequence[int], si: frozenset[int], j: int, pj: Sequence[int], sj: frozenset[int]
) -> list[IdConflict]:
    """All conflicts between two id paths (``si``/``sj`` are their cell sets, for a fast no)."""
    if si.isdisjoint(sj):
        return []
    li, lj = len(pi) - 1, len(pj) - 1
    out: list[IdConflict] = []
    prev_a, prev_b = pi[0], pj[0]
    if prev_a == prev_b:
        out.append((0, VERTEX, i, j, prev_a, prev_a))
    for t in range(1, max(li, lj) + 1):
        a = pi[t] if t <= li else pi[li]
        b = pj[t] if t <= lj else pj[lj]
        if a == b:
            out.append((t, VERTEX, i, j, a, a))
        elif a == prev_b and b == prev_a:
            out.append((t, EDGE, i, j, prev_a, a))
        prev_a, prev_b = a, b
    return out

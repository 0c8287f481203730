"""Planner test helpers, as session fixtures: independent plan checks and brute force.

The checks here share no code with the planners: validity is re-derived cell by cell, and
optimal sums of costs come from a plain Dijkstra over joint states.
"""

from __future__ import annotations

import heapq
import itertools
from pathlib import Path

import numpy as np
import pytest

MOVES = ((0, 0), (0, -1), (1, 0), (0, 1), (-1, 0))


def check_plan(free: np.ndarray, starts, goal_seqs, paths) -> None:
    """Raise AssertionError unless ``paths`` is a valid conflict-free plan visiting goals."""
    assert len(paths) == len(starts)
    rows, cols = free.shape
    for i, path in enumerate(paths):
        path = [tuple(int(x) for x in c) for c in np.asarray(path)]
        assert path[0] == tuple(starts[i]), f"agent {i} does not start at its start"
        for c, r in path:
            assert 0 <= c < cols and 0 <= r < rows and free[r, c], f"agent {i} off free space"
        for a, b in zip(path, path[1:], strict=False):
            assert (b[0] - a[0], b[1] - a[1]) in MOVES, f"agent {i} jumps {a} -> {b}"
        seq = [tuple(g) for g in goal_seqs[i]]
        k = 0
        for cell in path:
            if k < len(seq) and cell == seq[k]:
                k += 1
        assert k == len(seq), f"agent {i} misses goals {seq[k:]}"
        assert path[-1] == seq[-1], f"agent {i} does not end on its final goal"
    horizon = max(len(p) for p in paths)

    def at(p, t):
        return tuple(int(x) for x in p[min(t, len(p) - 1)])

    for t in range(horizon):
        cells = [at(p, t) for p in paths]
        assert len(set(cells)) == len(cells), f"vertex conflict at t={t}"
        if t:
            prev = [at(p, t - 1) for p in paths]
            for i, j in itertools.combinations(range(len(paths)), 2):
                swap = cells[i] == prev[j] and cells[j] == prev[i] and cells[i] != prev[i]
                assert not swap, f"swap conflict of {i} and {j} at t={t}"


def brute_force_soc(free: np.ndarray, starts, goals) -> int | None:
    """Optimal sum of costs by Dijkstra over joint states (positions, finished mask).

    A step costs the number of unfinished agents; an agent on its goal may finish (and then
    waits forever), so the total is the sum of last arrival times. ``None`` if unsolvable.
    """
    rows, cols = free.shape
    n = len(starts)
    starts = tuple(tuple(map(int, s)) for s in starts)
    goals = tuple(tuple(map(int, g)) for g in goals)

    def nbrs(c):
        out = []
        for dc, dr in MOVES:
            x, y = c[0] + dc, c[1] + dr
            if 0 <= x < cols and 0 <= y < rows and free[y, x]:
                out.append((x, y))
        return out

    def finish_options(pos, mask):
        free_agents = [i for i in range(n) if not mask >> i & 1 and pos[i] == goals[i]]
        for r in range(len(free_agents) + 1):
            for sub in itertools.combinations(free_agents, r):
                m = mask
                for i in sub:
                    m |= 1 << i
                yield m

    full = (1 << n) - 1
    dist: dict = {}
    heap: list = []
    counter = itertools.count()
    for m in finish_options(starts, 0):
        dist[(starts, m)] = 0
        heapq.heappush(heap, (0, next(counter), starts, m))
    while heap:
        d, _, pos, mask = heapq.heappop(heap)
        if dist.get((pos, mask)) != d:
            continue
        if mask == full:
            return d
        step = n - bin(mask).count("1")
        options = [[pos[i]] if mask >> i & 1 else nbrs(pos[i]) for i in range(n)]
        for nxt in itertools.product(*options):
            if len(set(nxt)) < n:
                continue
            if any(nxt[i] == pos[j] and nxt[j] == pos[i] and pos[i] != nxt[i]
                   for i, j in itertools.combinations(range(n), 2)):
                continue
            for m in finish_options(nxt, mask):
                key = (nxt, m)
                if d + step < dist.get(key, 1 << 30):
                    dist[key] = d + step
                    heapq.heappush(heap, (d + step, next(counter), nxt, m))
    return None


def _scen_instance(base: Path, map_name: str, scen: str, k: int):
    from planners.scen import load_problem

    problem = load_problem(base / f"{map_name}.map", base / f"{map_name}-{scen}.scen", k)
    return problem.grid, problem.starts, problem.goals


@pytest.fixture(scope="session")
def plan_checker():
    """``check(free, starts, goal_seqs, paths)``: assert a plan is valid and conflict-free."""
    return check_plan


@pytest.fixture(scope="session")
def joint_optimum():
    """``soc(free, starts, goals)``: brute-force optimal sum of costs, or ``None``."""
    return brute_force_soc


@pytest.fixture(scope="session")
def scen_instance(mapf_data):
    """``load(map_name, scen, k)``: (grid, starts, goals) of a benchmark scenario's first k."""
    return lambda map_name, scen, k: _scen_instance(mapf_data, map_name, scen, k)

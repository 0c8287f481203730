"""Distance fields: ms of ``warehouse.distances.bfs_distances`` against scipy's compiled BFS
(``scipy.sparse.csgraph.shortest_path(..., unweighted=True, indices=...)``), from 16 x 16 to
256 x 256 cells and 1 to 1024 sources.

Both are timed in the same run on the same free cells and sources (scipy's graph built once
per map, outside its timing; best of a few runs each), and their outputs are compared. Exits
0 when every ratio ours/scipy is at most ``--target`` (1.0).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from warehouse.distances import UNREACHABLE, bfs_distances
from warehouse.generate import RackParams, generate_world
from warehouse.geometry import FREE, occupancy_grid
from warehouse.loaders import load_layout

MAPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "mapf-benchmark"
MAP_FILES = ("empty-16-16", "random-32-32-10", "maze-32-32-2", "warehouse-10-20-10-2-1")
"""MovingAI maps timed (when the benchmark data is present), besides generated racks."""
RACKS = (64, 256)
"""Sides of the generated rack worlds timed."""


@dataclass(frozen=True)
class DistancesBenchArgs:
    """Flags of ``bench.py distances``."""

    sources: tuple[int, ...] = (1, 8, 64, 256, 1024)
    """Source counts S (drawn from the free cells with replacement)."""
    seconds: float = 0.3
    """Least time per measurement; the best of its runs is kept (at least one run)."""
    target: float = 1.0
    """The largest ratio ours/scipy that passes."""


def worlds() -> list[tuple[str, np.ndarray]]:
    """``(name, free cells)`` of every map timed, smallest first."""
    out = [(name, occupancy_grid(load_layout(MAPS / f"{name}.map")) == FREE)
           for name in MAP_FILES if (MAPS / f"{name}.map").exists()]
    out += [(f"racks {side} x {side}", generate_world(0, RackParams(side, side)).grid == FREE)
            for side in RACKS]
    return sorted(out, key=lambda item: item[1].size)


def lattice_graph(free: np.ndarray) -> csr_matrix:
    """The 4-connected graph of ``free`` cells (flat row-major indices) for scipy."""
    index = np.arange(free.size).reshape(free.shape)
    across = free[:, :-1] & free[:, 1:]
    down = free[:-1] & free[1:]
    tail = np.concatenate([index[:, :-1][across], index[:-1][down]])
    head = np.concatenate([index[:, 1:][across], index[1:][down]])
    edges = (np.concatenate([tail, head]), np.concatenate([head, tail]))
    return csr_matrix((np.ones(len(edges[0])), edges), shape=(free.size, free.size))


def best_ms(seconds: float, run: Callable[..., object], *args: object, **kwargs: object
            ) -> float:
    """The fastest of as many calls ``run(*args, **kwargs)`` as fit in ``seconds`` (at least
    one), in ms."""
    best, spent = np.inf, 0.0
    while spent < seconds or best == np.inf:
        began = time.perf_counter()
        run(*args, **kwargs)
        took = time.perf_counter() - began
        best, spent = min(best, took), spent + took
    return float(best * 1e3)


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(DistancesBenchArgs, args=argv, prog="bench.py distances")
    rng = np.random.default_rng(0)
    print(f"\n{'world':<26}{'cells':>8}{'S':>6}{'ours ms':>10}{'scipy ms':>10}{'ratio':>8}")
    worst = 0.0
    for name, free in worlds():
        graph = lattice_graph(free)
        cells = np.argwhere(free)[:, ::-1]
        for count in args.sources:
            sources = cells[rng.integers(0, len(cells), count)]
            flat = sources[:, 1] * free.shape[1] + sources[:, 0]
            ours = bfs_distances(free, sources)
            theirs = shortest_path(graph, unweighted=True, indices=flat)
            expected = np.where(np.isinf(theirs), UNREACHABLE, theirs).astype(np.int32)
            if not np.array_equal(ours.reshape(count, -1), expected):
                print(f"{name}, S = {count}: bfs_distances differs from scipy")
                return 1
            ours_ms = best_ms(args.seconds, bfs_distances, free, sources)
            scipy_ms = best_ms(args.seconds, shortest_path, graph, unweighted=True,
                               indices=flat)
            worst = max(worst, ours_ms / scipy_ms)
            print(f"{name:<26}{free.size:>8}{count:>6}{ours_ms:>10.2f}{scipy_ms:>10.2f}"
                  f"{ours_ms / scipy_ms:>7.2f}x", flush=True)
    met = worst <= args.target
    print(f"target: ours/scipy <= {args.target:.2f} at every size: "
          f"{'met' if met else 'NOT met'} (worst {worst:.2f}x)")
    return 0 if met else 1

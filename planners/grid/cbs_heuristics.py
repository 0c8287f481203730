"""Admissible high-level heuristics for CBS: CG, DG and WDG (Felner et al. 2018; Li et al. 2019).

Each is a lower bound on how much a constraint-tree node's cost must still rise, read off a
graph over the agents:

* **CG** (conflict graph): an edge for each pair with a cardinal conflict; the size of a
  minimum vertex cover.
* **DG** (dependency graph, Li et al. 2019, "Improved heuristics for multi-agent path
  finding with conflict-based search"): an edge for each pair whose joint MDD at their
  current costs holds no conflict-free pair of paths; again a minimum vertex cover.
* **WDG** (weighted dependency graph, same paper): each dependent pair's edge weighs the
  optimal two-agent sum-of-costs increase under the node's constraints (solved by a small
  CBS); the value of a minimum *weighted* vertex cover, an integer value ``x_v`` per agent
  with ``x_u + x_v >= w_uv`` on every edge.

The joint-MDD check moves each agent between the cells of consecutive MDD levels that are
adjacent on the grid, a superset of the MDD's edges: it may miss a dependency, never invent
one, so DG and WDG stay admissible.
"""

from __future__ import annotations

from collections.abc import Sequence

MDD = tuple[frozenset[int], ...]
"""Cells of all cost-optimal paths of one agent, one set per time step."""
_EXACT_COVER_EDGES = 24
_EXACT_WEIGHTED_NODES = 20_000
"""Branch-and-bound nodes the exact weighted cover may use before a matching bound."""


def min_vertex_cover(edges: set[tuple[int, int]]) -> int:
    """Size of a minimum vertex cover (exact for small graphs, else a matching lower bound).

    Both are admissible heuristics: a maximal matching never exceeds the optimum.
    """
    if len(edges) > _EXACT_COVER_EDGES:
        covered: set[int] = set()
        for a, b in sorted(edges):
            if a not in covered and b not in covered:
                covered.update((a, b))
        return len(covered) // 2

    def cover(es: frozenset[tuple[int, int]], budget: int) -> bool:
        if not es:
            return True
        if budget == 0:
            return False
        a, b = min(es)
        return any(cover(frozenset(e for e in es if x not in e), budget - 1) for x in (a, b))

    frozen = frozenset(edges)
    k = 0
    while not cover(frozen, k):
        k += 1
    return k


def matching_bound(weights: dict[tuple[int, int], int]) -> int:
    """Weight of a greedy matching (heaviest edges first): a weighted-cover lower bound."""
    used: set[int] = set()
    total = 0
    for (a, b), w in sorted(weights.items(), key=lambda e: (-e[1], e[0])):
        if a not in used and b not in used:
            used.update((a, b))
            total += w
    return total


def min_weighted_vertex_cover(weights: dict[tuple[int, int], int]) -> int:
    """Minimum of ``sum x_v`` over integers ``x_v >= 0`` with ``x_a + x_b >= w`` per edge.

    Exact branch and bound per connected component (vertices by decreasing degree, each
    value from the least its assigned neighbours force), falling back to
    :func:`matching_bound` for a component that needs too many search nodes.
    """
    adj: dict[int, dict[int, int]] = {}
    for (a, b), w in weights.items():
        if w > 0:
            adj.setdefault(a, {})[b] = w
            adj.setdefault(b, {})[a] = w
    total, seen = 0, set()
    for root in sorted(adj):
        if root in seen:
            continue
        comp, stack = [], [root]
        seen.add(root)
        while stack:
            v = stack.pop()
            comp.append(v)
            for u in adj[v]:
                if u not in seen:
                    seen.add(u)
                    stack.append(u)
        total += _component_cover(comp, adj)
    return total


def _component_cover(comp: list[int], adj: dict[int, dict[int, int]]) -> int:
    order = sorted(comp, key=lambda v: (-len(adj[v]), v))
    sub = {(a, b): w for a in comp for b, w in adj[a].items() if a < b}
    best = [sum(max(adj[v].values()) for v in comp)]  # every vertex at its largest weight
    budget = [_EXACT_WEIGHTED_NODES]
    value: dict[int, int] = {}

    def search(idx: int, cost: int) -> bool:
        budget[0] -= 1
        if budget[0] < 0:
            return False
        if cost >= best[0]:
            return True
        if idx == len(order):
            best[0] = cost
            return True
        v = order[idx]
        lo = max([0, *(w - value[u] for u, w in adj[v].items() if u in value)])
        hi = max(adj[v].values())
        for x in range(lo, max(lo, hi) + 1):
            value[v] = x
            if not search(idx + 1, cost + x):
                return False
        del value[v]
        return True

    return best[0] if search(0, 0) else matching_bound(sub)


def dependent(nbrs: Sequence[Sequence[int]], mdd_a: MDD, mdd_b: MDD) -> bool:
    """True if no two conflict-free paths follow the two MDDs (a DG edge).

    Each MDD ends at its agent's goal, where the agent then stays; levels are walked
    together, each agent moving to an adjacent (or the same) cell of its next level, avoiding
    vertex and swap conflicts.
    """
    horizon = max(len(mdd_a), len(mdd_b))

    def level(mdd: MDD, t: int) -> frozenset[int]:
        return mdd[t] if t < len(mdd) else mdd[-1]

    frontier = {(u, w) for u in mdd_a[0] for w in mdd_b[0] if u != w}
    for t in range(1, horizon):
        la, lb = level(mdd_a, t), level(mdd_b, t)
        nxt: set[tuple[int, int]] = set()
        for u, w in frontier:
            steps_a = [x for x in (u, *nbrs[u]) if x in la]
            steps_b = [y for y in (w, *nbrs[w]) if y in lb]
            for x in steps_a:
                for y in steps_b:
                    if x != y and not (x == w and y == u):
                        nxt.add((x, y))
        if not nxt:
            return True
        frontier = nxt
    return not frontier

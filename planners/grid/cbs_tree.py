"""The constraint tree of CBS: nodes, constraints, splits (Sharon et al. 2015; Li et al. 2021).

Shared by :mod:`planners.grid.cbs` and :mod:`planners.grid.ecbs`. A constraint is a small
tuple on one agent; a node holds only its branch's newest ones, and an agent's full
:class:`~planners.grid.spacetime.SpaceTimeTable` is rebuilt by walking to the root. The
standard split forbids one agent a vertex or a move; a target conflict (a vertex conflict on
the goal of an agent parked there, Li et al. 2021) is split on that agent's final arrival.
"""

from __future__ import annotations

from planners.grid.conflicts import EDGE, VERTEX, IdConflict, pair_conflicts
from planners.grid.spacetime import SpaceTimeTable

Constraint = tuple[int, int, int, int, int]
"""``(agent, kind, t, a, b)``: kind ``VERTEX`` forbids ``a`` at ``t``; ``EDGE`` the move
``a -> b`` arriving at ``t``; ``BLOCK`` forbids ``a`` from ``t`` on; ``FINISH`` makes the
agent's final arrival no later than ``t``, ``LATE`` later than ``t``."""
BLOCK, FINISH, LATE = 2, 3, 4

class CTNode:
    """A constraint-tree node: its branch's newest constraints, paths and conflicts."""

    __slots__ = ("parent", "constraints", "paths", "sets", "cost", "f", "conflicts", "mdds",
                 "classes", "h")

    def __init__(self, parent: CTNode | None, constraints: tuple[Constraint, ...],
                 paths: list[list[int]], sets: list[frozenset[int]],
                 conflicts: list[IdConflict], mdds: list[tuple[frozenset[int], ...] | None]):
        self.parent = parent
        self.constraints = constraints
        self.paths = paths
        self.sets = sets
        self.cost = sum(len(p) - 1 for p in paths)
        self.f = self.cost
        self.conflicts = conflicts
        self.mdds = mdds
        self.classes: list[int] | None = None
        self.h = 0


def constraint_table(node: CTNode | None, agent: int, n: int) -> SpaceTimeTable:
    """The constraints on ``agent`` along the branch from the root to ``node``."""
    table = SpaceTimeTable(n)
    while node is not None:
        for c in node.constraints:
            if c[0] == agent:
                apply_constraint(table, c)
        node = node.parent
    return table


def apply_constraint(table: SpaceTimeTable, c: Constraint) -> None:
    """Add one constraint (of any kind) to an agent's table."""
    _, kind, t, a, b = c
    if kind == VERTEX:
        table.forbid_vertex(a, t)
    elif kind == EDGE:
        table.forbid_move(a, b, t)
    elif kind == BLOCK:
        table.block_from(a, t)
    elif kind == FINISH:
        table.finish_by = min(table.finish_by, t)
    else:
        table.finish_later_than(t)


def split(conflict: IdConflict, side: int, paths: list[list[int]], finals: list[int],
          target_reasoning: bool) -> tuple[int, tuple[Constraint, ...]]:
    """The agent to replan and the constraints of child ``side`` (0 or 1) of a conflict.

    A vertex conflict on the goal of an agent already parked there (a target conflict) is
    split on that agent's final arrival: after ``t`` (left; it may still pass its goal
    earlier), or by ``t`` and then the other agent never stands on the cell from ``t`` on
    (right). Otherwise, the standard split.
    """
    t, kind, i, j, a, b = conflict
    if kind == VERTEX:
        if target_reasoning:
            for parked, other in ((i, j), (j, i)):
                if _parked_at(parked, a, t, paths, finals):
                    if side == 0:
                        return parked, ((parked, LATE, t, a, a),)
                    return other, ((other, BLOCK, t, a, a), (parked, FINISH, t, a, a))
        agent = (i, j)[side]
        return agent, ((agent, VERTEX, t, a, a),)
    if side == 0:
        return i, ((i, EDGE, t, a, b),)
    return j, ((j, EDGE, t, b, a),)


def _parked_at(agent: int, v: int, t: int, paths: list[list[int]], finals: list[int]) -> bool:
    return finals[agent] == v and t >= len(paths[agent]) - 1


def is_target_conflict(conflict: IdConflict, paths: list[list[int]], finals: list[int]) -> bool:
    """True for a vertex conflict on the goal of one of its agents, parked there."""
    t, kind, i, j, a, _ = conflict
    return kind == VERTEX and any(_parked_at(x, a, t, paths, finals) for x in (i, j))


def conflicts_with(agent: int, paths: list[list[int]], sets: list[frozenset[int]]) -> list:
    """All conflicts between ``agent``'s path and the others' (lower agent index first)."""
    out: list[IdConflict] = []
    pa, sa = paths[agent], sets[agent]
    for other, (po, so) in enumerate(zip(paths, sets, strict=True)):
        if other < agent:
            out += pair_conflicts(other, po, so, agent, pa, sa)
        elif other > agent:
            out += pair_conflicts(agent, pa, sa, other, po, so)
    return out


def branch_constraints(node: CTNode | None) -> dict[int, frozenset[Constraint]]:
    """Every constraint on the branch from the root to ``node``, by agent."""
    out: dict[int, set[Constraint]] = {}
    while node is not None:
        for c in node.constraints:
            out.setdefault(c[0], set()).add(c)
        node = node.parent
    return {a: frozenset(cs) for a, cs in out.items()}

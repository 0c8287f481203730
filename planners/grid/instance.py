"""A multi-agent instance on a :class:`~planners.grid.graph.GridMap`, checked and indexed.

Every agent has a start and a sequence of goals (one goal for classic MAPF, its cargo tour
for multi-goal planning). Building an :class:`Instance` validates the cells (an off-grid or
blocked cell is bad input and raises) and computes the BFS distance rows the heuristics use;
:meth:`Instance.infeasibility` finds the cheap proofs that no plan exists (two agents sharing
a start or a final goal, a goal unreachable from the agent's start).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from planners.errors import InstanceError
from planners.grid.graph import GridMap
from planners.grid.spacetime import Task, make_task
from planners.result import PlanResult, PlanStatus


class Instance:
    """Starts, goal sequences and distance tables of a multi-agent problem.

    Args:
        grid: the lattice.
        starts: ``(n, 2)`` start cells ``(col, row)``.
        goal_sequences: per agent, a ``(k_i, 2)`` array (or sequence) of goal cells, k_i >= 1.

    Raises:
        InstanceError: on a cell off the grid or blocked, an empty goal sequence, or a
            different number of starts and goal sequences.
    """

    def __init__(
        self,
        grid: GridMap,
        starts: np.ndarray | Sequence[Sequence[int]],
        goal_sequences: Sequence[np.ndarray | Sequence[Sequence[int]]],
    ):
        self.grid = grid
        self.starts = grid.ids_of(starts, "starts")
        if len(self.starts) != len(goal_sequences):
            raise InstanceError(
                f"{len(self.starts)} starts but {len(goal_sequences)} goal sequences; "
                "give one goal (sequence) per agent"
            )
        if not self.starts:
            raise InstanceError("an instance needs at least one agent")
        self.goal_seqs: list[list[int]] = []
        for i, seq in enumerate(goal_sequences):
            ids = grid.ids_of(seq, f"goals[{i}]")
            if not ids:
                raise InstanceError(f"goals[{i}] is empty; every agent needs a goal")
            self.goal_seqs.append(ids)
        unique = sorted({g for seq in self.goal_seqs for g in seq})
        rows = grid.distances(unique)
        self.dist: dict[int, list[int]] = {g: rows[k].tolist() for k, g in enumerate(unique)}
        self.tasks: list[Task] = [
            make_task(s, seq, self.dist) for s, seq in zip(self.starts, self.goal_seqs, strict=True)
        ]

    @property
    def n(self) -> int:
        """Number of agents."""
        return len(self.starts)

    @property
    def finals(self) -> list[int]:
        """Final goal id of each agent."""
        return [seq[-1] for seq in self.goal_seqs]

    def infeasibility(self) -> str | None:
        """Why no plan can exist (shared start or final goal, unreachable goal), or ``None``."""
        cells = self.grid.cells
        seen: dict[int, int] = {}
        for i, s in enumerate(self.starts):
            if s in seen:
                return f"agents {seen[s]} and {i} share the start {tuple(cells[s].tolist())}"
            seen[s] = i
        seen = {}
        for i, g in enumerate(self.finals):
            if g in seen:
                return f"agents {seen[g]} and {i} share the goal {tuple(cells[g].tolist())}"
            seen[g] = i
        for i, (s, seq) in enumerate(zip(self.starts, self.goal_seqs, strict=True)):
            for prev, goal in zip([s, *seq[:-1]], seq, strict=True):
                if self.dist[goal][prev] < 0:
                    return (
                        f"goal {tuple(cells[goal].tolist())} of agent {i} is unreachable "
                        f"from {tuple(cells[prev].tolist())}"
                    )
        return None

    def lower_bound(self) -> int:
        """Sum over agents of the shortest path through their goals, ignoring the others."""
        return sum(t.h(t.start, t.first_k) for t in self.tasks)


def make_result(
    instance: Instance,
    solver: str,
    status: PlanStatus,
    began: float,
    *,
    paths: Sequence[Sequence[int]] = (),
    nodes: int = 0,
    lower_bound: float | None = None,
    message: str = "",
    stats: dict[str, float] | None = None,
) -> PlanResult:
    """A :class:`PlanResult` from id paths (costs are computed here, runtime from ``began``)."""
    cells = instance.grid.cells
    arrays = tuple(cells[np.asarray(p, dtype=np.int64)] for p in paths)
    costs = [len(p) - 1 for p in paths]
    return PlanResult(
        status=status,
        solver=solver,
        paths=arrays,
        sum_of_costs=float(sum(costs)) if paths else None,
        makespan=max(costs) if paths else None,
        lower_bound=lower_bound,
        nodes_expanded=nodes,
        runtime_s=time.perf_counter() - began,
        message=message,
        stats=stats or {},
    )


def infeasible_result(instance: Instance, solver: str, began: float) -> PlanResult | None:
    """An ``INFEASIBLE`` result if a cheap proof exists (see :meth:`Instance.infeasibility`)."""
    reason = instance.infeasibility()
    if reason is None:
        return None
    return make_result(instance, solver, PlanStatus.INFEASIBLE, began, message=reason)

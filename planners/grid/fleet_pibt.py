"""PIBT with the swap operation (Okumura et al., AIJ 2022; Okumura, AAMAS 2024).

**PIBT** (priority inheritance with backtracking) plans one time step for all agents at
once: in priority order each agent takes the free cell among its neighbours and its own cell
that is closest to its goal (ties at random); an agent that wants a cell held by one not yet
planned lends it its priority, and if that one cannot move away the first tries its next
choice. The joint move has no vertex or swap conflict.

PIBT alone livelocks where two agents meet head-on in a corridor: each wants the other's
cell. The **swap operation** of LaCAM3 (Okumura, AAMAS 2024, "Engineering LaCAM*") detects
it by walking the corridor (a chain of cells with one way on) and, when the corridor reaches
a branch where the pair can pass, makes the pusher retreat, pulling the other along behind
it, until they get there; the same check clears the way for an agent behind (push and
swap). Cells that are dead ends holding an agent on its goal count as walls: that agent
need not move.

**Priorities** follow LaCAM2 (Okumura, IJCAI 2023): an agent starts with its distance to its
goal over the number of agents, gains one per step off its goal and drops back to the
fraction on it, so agents that have waited longest go first. :func:`solve_pibt` rolls PIBT
out until every agent is on its goal; it is fast but incomplete
(:mod:`planners.grid.fleet_lacam` is the complete search built on it).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planners.corridor import swap_possible, swap_required
from planners.gc_pause import without_gc
from planners.grid.graph import GridMap
from planners.grid.instance import Instance, infeasible_result, make_result
from planners.result import PlanResult, PlanStatus

NO_AGENT = -1
_TIE_POOL = 1 << 16
"""Random tie-breaks drawn per solve and used in turn (a fresh draw per move costs more)."""


class AgentGoals:
    """Each agent's goal sequence: its current goal and distance row, and when it is done.

    ``progress[i]`` is the number of goals agent ``i`` has reached, capped at its last goal's
    index: it heads for ``goals[progress[i]]`` and is done on its final goal with every
    earlier goal visited. With single goals progress never changes, so configurations alone
    are the search states.

    Args:
        instance: the problem (its tasks hold the distance rows).
    """

    def __init__(self, instance: Instance):
        tasks = instance.tasks
        self.n = instance.n
        self.goals = [t.goals for t in tasks]
        self.rows = [t.htabs for t in tasks]
        self.last = [len(t.goals) - 1 for t in tasks]
        self.multi = any(self.last)
        self.finals = np.array([t.goals[-1] for t in tasks], dtype=np.int64)
        self.start = tuple(min(t.first_k, last) for t, last in zip(tasks, self.last, strict=True))
        self._targets = self._compute_targets(self.start)

    def _compute_targets(self, progress: Sequence[int]) -> tuple[list[int], list[Sequence[int]]]:
        goal = [g[k] for g, k in zip(self.goals, progress, strict=True)]
        dist = [r[k] for r, k in zip(self.rows, progress, strict=True)]
        return goal, dist

    def targets(self, progress: tuple[int, ...]) -> tuple[list[int], list[Sequence[int]]]:
        """The current goal of each agent and its distance row."""
        if not self.multi:
            return self._targets
        return self._compute_targets(progress)

    def advance(self, progress: tuple[int, ...], config: Sequence[int]) -> tuple[int, ...]:
        """Progress after moving to ``config`` (an agent on its current goal moves on)."""
        if not self.multi:
            return progress
        return tuple(k + 1 if k < last and v == g[k] else k
                     for k, last, v, g in zip(progress, self.last, config, self.goals,
                                              strict=True))

    def done(self, progress: tuple[int, ...], config: Sequence[int]) -> np.ndarray:
        """``(n,)`` bool: the agents on their final goal with every earlier goal visited."""
        on_final = np.fromiter(config, dtype=np.int64, count=self.n) == self.finals
        if self.multi:
            on_final &= np.asarray(progress) == np.asarray(self.last)
        return on_final

    def key(self, config: tuple[int, ...], progress: tuple[int, ...]) -> tuple[int, ...]:
        """The search state of a configuration (with progress only when it can change)."""
        return config + progress if self.multi else config

    def initial_priorities(self, config: Sequence[int], progress: tuple[int, ...]) -> np.ndarray:
        """``(n,)`` float: LaCAM2's start priorities, distance to goal over the agent count."""
        _, dist = self.targets(progress)
        return np.array([d[v] for d, v in zip(dist, config, strict=True)],
                        dtype=np.float64) / self.n


def next_priorities(prev: np.ndarray, done: np.ndarray) -> np.ndarray:
    """One more step: an agent off its goal gains 1, one on it keeps the fraction."""
    return np.where(done, prev - np.floor(prev), prev + 1.0)


def service_order(priorities: np.ndarray) -> list[int]:
    """Agents by decreasing priority (ties by index)."""
    return np.argsort(-priorities, kind="stable").tolist()




class Pibt:
    """One-step PIBT with the swap operation over integer cells (see the module doc).

    Occupancy arrays are reused between calls and left empty after each.

    Args:
        grid: the lattice.
        rng: randomness of the tie-breaks.
        swap: use the swap operation (off: plain PIBT).
    """

    def __init__(self, grid: GridMap, rng: np.random.Generator, swap: bool = True):
        self.nbrs = grid.nbrs4
        self.degree = [len(nb) for nb in grid.nbrs4]
        self.occ_now = [NO_AGENT] * grid.n
        self.occ_next = [NO_AGENT] * grid.n
        self.rnbrs = tuple(nb[::-1] for nb in grid.nbrs4)
        self.flips = (rng.random(_TIE_POOL) < 0.5).tolist()
        self.tie_at = 0
        self.swap = swap
        self.now: Sequence[int] = ()
        self.nxt: list[int] = []
        self.goal: Sequence[int] = ()
        self.dist: Sequence[Sequence[int]] = ()
        self.forced: list[bool] = []
        self.clash = False
        self.swaps = 0

    def step(self, config: Sequence[int], goal: Sequence[int], dist: Sequence[Sequence[int]],
             order: Sequence[int], fixed: Sequence[tuple[int, int]] = ()) -> list[int] | None:
        """The next configuration, or ``None`` if the ``fixed`` moves admit none.

        Args:
            config: each agent's cell.
            goal: each agent's current goal cell.
            dist: each agent's distance row to that goal.
            order: agents by decreasing priority.
            fixed: ``(agent, cell)`` moves imposed first (LaCAM's constraints).
        """
        occ_now, occ_next = self.occ_now, self.occ_next
        self.now, self.goal, self.dist = config, goal, dist
        self.nxt = nxt = [NO_AGENT] * len(config)
        self.forced = forced = [False] * len(config)
        self.clash = False
        for i, v in enumerate(config):
            occ_now[v] = i
        try:
            for i, u in fixed:
                k = occ_now[u]
                if occ_next[u] != NO_AGENT or (k != NO_AGENT and k != i
                                               and nxt[k] == config[i]):
                    return None  # a vertex or swap conflict among the constraints
                nxt[i] = u
                occ_next[u] = i
                forced[i] = True
            push = self._push
            for i in order:
                if nxt[i] == NO_AGENT:
                    push(i)
                    if self.clash:
                        return None
            return nxt
        finally:
            for v in config:
                occ_now[v] = NO_AGENT
            for v in nxt:
                if v != NO_AGENT:
                    occ_next[v] = NO_AGENT

    def _ranked(self, i: int, here: int) -> list[int]:
        """Agent ``i``'s candidate cells, nearest its goal first, ties at random.

        Neighbours on the lattice (bipartite) are one step nearer or farther than ``here``,
        so ranking is a partition, not a sort; scanning the neighbours forwards or backwards
        at random orders the ties."""
        d = self.dist[i]
        at = self.tie_at
        self.tie_at = at + 1 if at < _TIE_POOL - 1 else 0
        nbrs = self.nbrs[here] if self.flips[at] else self.rnbrs[here]
        near = d[here]
        ranked = [u for u in nbrs if d[u] < near]
        ranked.append(here)
        ranked += [u for u in nbrs if d[u] > near]
        return ranked

    def _push(self, i: int) -> bool:
        """Give agent ``i`` its best free next cell; False if it had to stay."""
        occ_now, occ_next, nxt = self.occ_now, self.occ_next, self.nxt
        here = self.now[i]
        ranked = self._ranked(i, here)
        mate = self._swap_mate(i, here, ranked[0]) if self.swap else NO_AGENT
        if mate != NO_AGENT:
            ranked.reverse()
        for rank, u in enumerate(ranked):
            if occ_next[u] != NO_AGENT:
                continue
            k = occ_now[u]
            if k != NO_AGENT and nxt[k] == here:
                continue  # k moves into our cell: a swap conflict
            occ_next[u] = i
            nxt[i] = u
            if k != NO_AGENT and u != here and nxt[k] == NO_AGENT and not self._push(k):
                continue
            if (rank == 0 and mate != NO_AGENT and nxt[mate] == NO_AGENT
                    and occ_next[here] == NO_AGENT):
                occ_next[here] = mate  # the mate follows into the cell we leave
                nxt[mate] = here
                self.swaps += 1
            return True
        holder = occ_next[here]
        if holder != NO_AGENT and self.forced[holder]:
            self.clash = True  # a constrained agent took the cell we must stay on
        occ_next[here] = i
        nxt[i] = here
        return False

    def _swap_mate(self, i: int, here: int, wanted: int) -> int:
        """The agent ``i`` should swap with by retreating, or :data:`NO_AGENT`."""
        if wanted == here:
            return NO_AGENT
        occ_now, dist = self.occ_now, self.dist
        j = occ_now[wanted]
        if (j != NO_AGENT and self.nxt[j] == NO_AGENT
                and swap_required(dist[i], dist[j], self._onward, here, wanted)
                and swap_possible(self._onward, wanted, here)):
            return j
        for u in self.nbrs[here]:  # clear the way for an agent behind
            k = occ_now[u]
            # Unless k heads on through ``wanted``, the swap is not required (i prefers it).
            if (k != NO_AGENT and u != wanted and dist[k][wanted] < dist[k][here]
                    and swap_required(dist[k], dist[i], self._onward, here, wanted)
                    and swap_possible(self._onward, wanted, here)):
                return k
        return NO_AGENT

    def _onward(self, behind: int, ahead: int) -> tuple[int, int]:
        """Ways on from ``ahead`` other than back to ``behind`` or into a dead end where an
        agent sits on its goal: their count and one of them."""
        occ_now, degree, goal = self.occ_now, self.degree, self.goal
        ways, onward = 0, NO_AGENT
        for u in self.nbrs[ahead]:
            if u == behind:
                continue
            a = occ_now[u]
            if degree[u] == 1 and a != NO_AGENT and goal[a] == u:
                continue
            ways += 1
            onward = u
        return ways, onward


def search_parts(instance: Instance, rng: np.random.Generator | None
                 ) -> tuple[Pibt, AgentGoals, np.random.Generator]:
    """What a PIBT-driven search starts from: the one-step planner, the agents' goals and the
    tie-break generator (``rng``, or one seeded with 0), with the recursion limit raised so
    priority inheritance can pass through all agents (a chain in a corridor)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    if sys.getrecursionlimit() < instance.n + 200:
        sys.setrecursionlimit(instance.n + 200)
    return Pibt(instance.grid, rng), AgentGoals(instance), rng


def trimmed_paths(configs: Sequence[Sequence[int]], finals: Sequence[int]) -> list[list[int]]:
    """Per-agent id paths of a configuration sequence, without the waits at the end."""
    cells = np.asarray(configs, dtype=np.int64)
    away = cells != np.asarray(finals, dtype=np.int64)
    steps = len(cells)
    # One step past the last time off the goal (the arrival), or just the start.
    ends = np.where(away.any(axis=0), steps + 1 - np.argmax(away[::-1], axis=0), 1)
    return [path[:end] for path, end in zip(cells.T.tolist(), np.minimum(ends, steps).tolist(),
                                            strict=True)]


def solved_result(instance: Instance, solver: str, configs: Sequence[Sequence[int]],
                  began: float, nodes: int, stats: dict[str, float]) -> PlanResult:
    """The result of a configuration sequence ending with every agent done."""
    paths = trimmed_paths(configs, instance.finals)
    cost = sum(len(p) - 1 for p in paths)
    lower = float(instance.lower_bound())
    status = PlanStatus.OPTIMAL if cost == lower else PlanStatus.SOLVED
    return make_result(instance, solver, status, began, paths=paths, nodes=nodes,
                       lower_bound=lower, stats=stats)


@dataclass(frozen=True)
class PIBTConfig:
    """When a PIBT rollout gives up before its time limit."""

    max_steps: int | None = None
    """Time steps of the rollout (None: four per free cell)."""


@without_gc
def solve_pibt(instance: Instance, *, time_limit: float = 10.0, max_steps: int | None = None,
               rng: np.random.Generator | None = None) -> PlanResult:
    """A PIBT rollout until every agent is on its goal, ``max_steps`` or the time limit.

    Args:
        instance: the problem.
        time_limit: wall-clock seconds.
        max_steps: time steps before giving up (None: four per free cell).
        rng: randomness of the tie-breaks (default: seeded with 0).

    Returns:
        ``SOLVED`` (or ``OPTIMAL``) with the plan, ``TIMEOUT`` when the steps or the time run
        out, ``INFEASIBLE`` on a cheap proof (:meth:`Instance.infeasibility`).
    """
    began = time.perf_counter()
    failed = infeasible_result(instance, "pibt", began)
    if failed is not None:
        return failed
    pibt, goals, _ = search_parts(instance, rng)
    limit = max_steps if max_steps is not None else 4 * instance.grid.n
    deadline = began + time_limit
    config: tuple[int, ...] = tuple(instance.starts)
    progress = goals.start
    configs = [config]
    prio = goals.initial_priorities(config, progress)
    done = goals.done(progress, config)
    while not done.all():
        if len(configs) > limit or time.perf_counter() > deadline:
            return make_result(instance, "pibt", PlanStatus.TIMEOUT, began,
                               nodes=len(configs) - 1, lower_bound=float(instance.lower_bound()),
                               message=f"agents not at their goals after {len(configs) - 1} steps")
        goal, dist = goals.targets(progress)
        nxt = pibt.step(config, goal, dist, service_order(prio))
        assert nxt is not None  # without constraints PIBT always finds a configuration
        config = tuple(nxt)
        progress = goals.advance(progress, config)
        configs.append(config)
        done = goals.done(progress, config)
        prio = next_priorities(prio, done)
    return solved_result(instance, "pibt", configs, began, len(configs) - 1,
                         {"swaps": float(pibt.swaps)})

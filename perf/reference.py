"""Reference workloads a benchmark times in the same run, so that its targets are ratios to
them and carry from one machine (and one load) to another.

POGEMA is not a dependency, so the grid-world reference is POGEMA's step written plainly in
numpy: padded obstacles, random moves blocked by obstacles and by vertex conflicts, and
an observation window of obstacles, agents and goals per agent. The planning reference is
a breadth-first search in plain Python, the kind of work the planners do per node.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np


class GridWorld:
    """The reference grid world: ``num_envs`` worlds of ``side`` x ``side`` cells
    (``density`` of them obstacles) with ``agents`` agents each, stepped with random actions.

    A step moves every agent one cell (or not), keeps it in place where it would enter an
    obstacle or share a cell with another agent, and gathers its ``(3, 2r+1, 2r+1)`` float32
    window of obstacles, agents and goals, and its reward.
    """

    def __init__(self, num_envs: int, agents: int, side: int = 32, radius: int = 5,
                 density: float = 0.2, seed: int = 0):
        rng = np.random.default_rng(seed)
        width = side + 2 * radius
        cells = width * width
        walls = np.ones((num_envs, width, width), dtype=bool)
        walls[:, radius:-radius, radius:-radius] = rng.random((num_envs, side, side)) < density
        self.blocked = walls.reshape(num_envs, cells)
        self.env = np.arange(num_envs)[:, None]
        self.pos = np.argsort(np.where(self.blocked, 2.0, rng.random((num_envs, cells))),
                              axis=1)[:, :agents]
        self.goals = np.zeros((num_envs, cells), dtype=bool)
        self.goals[self.env, np.argsort(np.where(self.blocked, 2.0, rng.random(
            (num_envs, cells))), axis=1)[:, :agents]] = True
        self.occupied = np.zeros((num_envs, cells), dtype=bool)
        self.occupied[self.env, self.pos] = True
        self.claims = np.zeros((num_envs, cells), dtype=np.int32)
        self.moves = np.array([0, -width, width, -1, 1])
        span = np.arange(-radius, radius + 1)
        self.window = (span[:, None] * width + span).ravel()
        self.obs = np.zeros((num_envs, agents, 3, len(self.window)), dtype=np.float32)
        self.reward = np.zeros((num_envs, agents), dtype=np.float32)
        self.actions = rng.integers(0, 5, size=(16, num_envs, agents))
        self.agent_steps = num_envs * agents
        self.count = 0

    def step(self) -> None:
        """One step of every world."""
        env, pos = self.env, self.pos
        proposed = pos + self.moves[self.actions[self.count % 16]]
        proposed = np.where(self.blocked[env, proposed], pos, proposed)
        np.add.at(self.claims, (np.broadcast_to(env, pos.shape), proposed), 1)
        clash = ((self.claims[env, proposed] > 1)
                 | (self.occupied[env, proposed] & (proposed != pos)))
        self.claims[env, proposed] = 0
        self.occupied[env, pos] = False
        self.pos = pos = np.where(clash, pos, proposed)
        self.occupied[env, pos] = True
        view = pos[:, :, None] + self.window
        for layer, grid in enumerate((self.blocked, self.occupied, self.goals)):
            self.obs[:, :, layer] = grid[env[:, :, None], view]
        self.reward[:] = self.goals[env, pos]
        self.count += 1


def interleaved_rates(steps: Sequence[Callable[[], object]], units: Sequence[float],
                      seconds: float, slices: int = 20) -> list[float]:
    """Units/s of each workload, a call of ``steps[i]`` doing ``units[i]`` units.

    The workloads take turns, ``slices`` times each for ``seconds / slices`` (and at least
    five calls), so that a change of the machine's load falls on all of them alike.
    """
    calls, spent = [0] * len(steps), [0.0] * len(steps)
    for _ in range(slices):
        for i, step in enumerate(steps):
            began = time.perf_counter()
            while (took := time.perf_counter() - began) < seconds / slices or calls[i] < 5:
                step()
                calls[i] += 1
            spent[i] += took
    return [c * u / t for c, u, t in zip(calls, units, spent, strict=True)]


def grid_step_rate(num_envs: int, agents: int, side: int = 32, seconds: float = 1.0) -> float:
    """Agent-steps/s of the reference :class:`GridWorld` alone."""
    world = GridWorld(num_envs, agents, side)
    return interleaved_rates([world.step], [world.agent_steps], seconds, slices=1)[0]


def python_bfs_rate(free: np.ndarray, seconds: float = 1.0, seed: int = 0) -> float:
    """Searches/s of a plain-Python breadth-first search over the 4-connected ``free`` cells
    (``(rows, cols)`` bool), each from a random free cell to every cell it reaches."""
    rows, cols = free.shape
    open_cells = [(int(r), int(c)) for r, c in np.argwhere(free)]
    free_set = set(open_cells)
    rng = np.random.default_rng(seed)
    searches, began = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - began) < seconds or searches < 1:
        start = open_cells[int(rng.integers(len(open_cells)))]
        dist = {start: 0}
        queue = deque([start])
        while queue:
            r, c = queue.popleft()
            for cell in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if cell in free_set and cell not in dist:
                    dist[cell] = dist[(r, c)] + 1
                    queue.append(cell)
        searches += 1
    return searches / elapsed


def ratio_line(name: str, rate: float, unit: str) -> str:
    """The line a benchmark prints for its reference measurement."""
    shown = f"{rate:,.1f}" if rate >= 100 else f"{rate:.3g}"
    return f"reference ({name}, measured in this run): {shown} {unit}"

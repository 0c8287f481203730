"""The tour planner's cargo assignment installed in an engine (``assignment="tours"``).

:class:`TourAssigner` plans, at the start of every episode, which vehicle collects which
cargo and in which order (:func:`planners.grid.assign.assign_tours`, the assignment the
lattice tour planners use) on the engine's own shortest-path distances, and hands it to
the engine (:meth:`warehouse.core.WarehouseCore.set_tours`), whose observations then point
every vehicle at its next owned cargo. The motion stays the policy's: comparing a policy
with ``tours`` against the planners compares motion on one assignment.
"""

from __future__ import annotations

import time

import numpy as np

from planners.grid.assign import assign_tours
from warehouse.assignment import plan_arrays
from warehouse.core import WarehouseCore
from warehouse.distances import FAR
from warehouse.goals import EngineGoals

UNREACHABLE = -1
"""What :func:`assign_tours` reads as no path."""


class TourAssigner:
    """Installs a planned assignment in each env of ``core`` as its episode starts.

    Args:
        core: an engine built with ``assignment="tours"``.
        time_limit: seconds of the assignment heuristic per episode.
    """

    def __init__(self, core: WarehouseCore, time_limit: float = 1.0):
        self.core, self.time_limit = core, time_limit
        self.goals = EngineGoals(core)
        self.planned = np.zeros(core.num_envs, dtype=bool)
        self.seconds = 0.0

    def __call__(self) -> np.ndarray:
        """Plan the envs whose episodes just started; their indices (re-observe them)."""
        core = self.core
        starting = core.steps == 0
        self.planned &= starting
        fresh = np.flatnonzero(starting & ~self.planned)
        for env in fresh.tolist():
            owner, rank = self.plan(env)
            core.set_tours(np.array([env]), owner[None], rank[None])
        self.planned[fresh] = True
        return fresh

    def plan(self, env: int) -> tuple[np.ndarray, np.ndarray]:
        """Env ``env``'s ``(owner, rank)`` rows from its vehicles' and cargoes' distances."""
        core = self.core
        table, rows = self.goals.cargo_fields(env)
        cells = core.cells_per_env
        field = table.reshape(-1, cells)[rows]
        dvc = field[:, core.cell[env]].T.astype(np.int64)
        dcc = field[:, core.cargo_cell[env]].astype(np.int64)
        dvc[dvc >= FAR] = UNREACHABLE
        dcc[dcc >= FAR] = UNREACHABLE
        rng = np.random.default_rng(env)
        began = time.perf_counter()
        tours = assign_tours(dvc, dcc, time_limit=self.time_limit, rng=rng).tours
        self.seconds += time.perf_counter() - began
        return plan_arrays(tours, core.n_cargo)

"""The planners as an online oracle: the next action of every vehicle from a visited state.

DAgger (Ross et al. 2011) has an expert label the states the *learner* visits, so that
the supervision covers the states its own mistakes lead to, which fixed demonstrations
never show. Here the expert is the planner pipeline that made the fixed expert dataset:
:func:`planners.grid.tours.plan_cargo_tours` with the solver of the expert generator
(by default ``auto``: CBS, then prioritized planning, then LaCAM), on the
lattice of the env's layout, from the state as it is (vehicles where they stand, the
uncollected cargo). The label is the first joint step of that plan, turned into env actions
by :func:`planners.actions.paths_to_actions`, so a label is what the fixed experts would
have done had their episode been in that state.

**What "optimal" means.** The label is the first step of the planner's plan, and the plan's
guarantee is the planner's:

* **one vehicle** (``dynamic``, ``simple-fixed``): the tour is an exact shortest open path
  through the remaining cargo (Held & Karp's subset DP, up to 13 cargoes; a heuristic
  order beyond) walked along shortest lattice paths, so the label starts a path that
  collects every remaining cargo in the fewest env steps: the remaining episode length
  drops by exactly one (the tests check this against brute force). Where several first
  moves are optimal the planner's tie-breaking picks one, deterministically.
* **several vehicles**: two stages, each optimal for its own objective, not jointly. The
  assignment of cargo to vehicles minimises (makespan, then total length) of the tours with
  vehicle-vehicle conflicts ignored, exactly up to 10 remaining cargoes and heuristically
  beyond (``complex-fixed``'s 20 and ``procedural``'s 24 at the start of an episode); then
  CBS (Sharon et al. 2015) finds the conflict-free paths of least sum of costs along those
  fixed tours. When the plan's makespan equals the assignment's (no conflict binds) it is
  makespan-optimal, i.e. it finishes the episode in the fewest steps. When CBS runs out of
  its share of the budget, ``auto`` falls back to prioritized SIPP and then LaCAM: a valid
  plan, not an optimal one (:attr:`OracleLabel.solver` says which ran).

Labels count steps, not the env's reward: the plan takes no collision, so it also avoids
every penalty, but the shaping term (+0.6 for a step towards the *nearest* cargo) can pay a
greedy detour more than the optimal tour. A call that returns no plan within its budget
(status ``timeout``) gives no label; the caller skips the state and counts it. The planners
are deterministic but for their time limits: with a budget that the calls never reach,
labels (and so a training run) are reproducible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planners.actions import paths_to_actions
from planners.grid.graph import GridMap
from planners.grid.tours import plan_cargo_tours
from planners.registry import from_saved
from sdrl.errors import GenerationError
from sdrl.experts.spec import Planner, lattice_planners
from warehouse.continuous import ContinuousCore
from warehouse.core import WarehouseCore
from warehouse.layout import Layout

GRID_CACHE_SIZE = 64
"""Layouts whose lattice the oracle keeps (procedural envs change layout every episode)."""


@dataclass(frozen=True)
class VisitedState:
    """A state of one env as the planners need it.

    Attributes:
        base: the layout the env ran on then (its obstacles; procedural: that episode's).
        vehicles: ``(n, 2)`` ``(col, row)`` cells of the vehicles, in the env's order.
        cargo: ``(c, 2)`` cells of the uncollected cargo (``c >= 1`` in a running episode).
    """

    base: Layout
    vehicles: np.ndarray
    cargo: np.ndarray

    def layout(self) -> Layout:
        """The instance: the base layout with the vehicles and cargo where they are."""
        return self.base.replace_agents(self.vehicles, self.cargo)


def visited_state(core: WarehouseCore, env: int) -> VisitedState:
    """Env ``env``'s current state, read from the engine's arrays (a copy).

    Raises:
        GenerationError: on the continuous motion model (the oracle plans lattice moves).
    """
    if isinstance(core, ContinuousCore):
        raise GenerationError("the planner oracle labels lattice states; the continuous "
                              "motion model has none")
    alive = core.alive[env]
    return VisitedState(core.layout_of(env), core.to_cells(core.cell[env]),
                        core.to_cells(core.cargo_cell[env][alive]))


@dataclass(frozen=True)
class OracleLabel:
    """The oracle's answer for one state.

    Attributes:
        actions: ``(n,)`` int64 env actions, the first joint step of the plan; None when the
            planner found no plan within the budget.
        status: the plan's status (``optimal``, ``solved``, ``timeout``, ...).
        solver: which planner made the plan (``tours+cbs``, ``tours+pp``, ...).
        sum_of_costs: the plan's sum of costs (one vehicle: its remaining steps); None
            without a plan.
        makespan: the plan's last arrival (the episode's remaining steps if followed); None
            without a plan.
        seconds: wall time of the call, grid lookup included.
    """

    actions: np.ndarray | None
    status: str
    solver: str
    sum_of_costs: float | None
    makespan: int | None
    seconds: float


class PlannerOracle:
    """Labels visited states with the planners' next actions.

    Args:
        planner: a lattice tour planner of :func:`~sdrl.experts.spec.lattice_planners`, or
            its name in a config saved before the planner registry (``cbs``: ``auto``,
            ``prioritized``: ``pp``).
        budget: wall-clock seconds per call.
    """

    def __init__(self, planner: Planner = "auto", budget: float = 0.25):
        planner = from_saved(planner)
        if planner not in lattice_planners():
            raise GenerationError(f"the oracle plans lattice tours: planner must be one of "
                                  f"{', '.join(lattice_planners())}, got {planner!r}")
        if not budget > 0:
            raise GenerationError(f"the oracle's budget must be > 0 seconds, got {budget}")
        self.solver, self.budget = planner, budget
        self._grids: dict[int, tuple[Layout, GridMap]] = {}

    def grid(self, base: Layout) -> GridMap:
        """The lattice of ``base`` (cached by identity: the env keeps its layout objects)."""
        hit = self._grids.get(id(base))
        if hit is not None and hit[0] is base:
            return hit[1]
        grid = GridMap.from_layout(base)
        if len(self._grids) >= GRID_CACHE_SIZE:
            self._grids.pop(next(iter(self._grids)))
        self._grids[id(base)] = (base, grid)
        return grid

    def label(self, state: VisitedState) -> OracleLabel:
        """The first joint step of the plan of ``state`` (None on a timeout)."""
        began = time.perf_counter()
        result = plan_cargo_tours(state.layout(), time_limit=self.budget, solver=self.solver,
                                  grid=self.grid(state.base))
        actions = paths_to_actions(result.paths)[0] if result.status.solved else None
        return OracleLabel(actions, result.status.value, result.solver, result.sum_of_costs,
                           result.makespan, time.perf_counter() - began)

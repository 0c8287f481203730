"""Expert plans for warehouse episodes: cargo tours turned into conflict-free paths.

:func:`plan_cargo_tours` assigns and orders the cargo (:mod:`planners.grid.assign`), then
plans every vehicle through its cargo cells in order with any planner of
:mod:`planners.registry` that solves tours: by default ``auto``
(:mod:`planners.grid.auto`: CBS over the goal sequences for small fleets, optimal for the
fixed tours, then prioritized SIPP planning, then multi-goal LaCAM). A vehicle stays on its
last cargo cell (or its start, without cargo) once done; the others plan around it.

Env semantics: a cargo is picked by whichever vehicle enters its cell first, so a vehicle
crossing another's cargo cell picks it early; that is harmless, since every cargo is still
visited by its own vehicle and the plan is conflict-free at every step. The episode ends
when the last cargo is picked, at the latest at the plan's makespan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners import registry
from planners.errors import InstanceError
from planners.gc_pause import without_gc
from planners.grid.assign import TourAssignment, assign_tours
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.result import PlanResult, PlanStatus
from warehouse.layout import Layout


@dataclass(frozen=True)
class TourResult(PlanResult):
    """A :class:`PlanResult` for cargo tours, with the tours themselves.

    Attributes:
        tours: per vehicle, the indices (into ``layout.cargo``) it visits, in order.
        assignment: the full tour assignment with its lengths and lower bounds.
    """

    tours: tuple[tuple[int, ...], ...] = ()
    assignment: TourAssignment | None = None


@without_gc
def plan_cargo_tours(
    layout: Layout,
    *,
    time_limit: float = 30.0,
    solver: str = "auto",
    config: Any = None,
    exact_cargo: int = 10,
    rng: np.random.Generator | None = None,
    grid: GridMap | None = None,
) -> TourResult:
    """Plan collision-free paths that collect every cargo of a layout.

    Args:
        layout: a :class:`warehouse.layout.Layout` with vehicles and cargo.
        time_limit: total wall-clock budget in seconds.
        solver: a tour planner of :func:`planners.registry.tour_planners`.
        config: that planner's config dataclass (default: its defaults).
        exact_cargo: assign exactly when there are at most this many cargoes.
        rng: randomness for the tour heuristics and the prioritized fallback.
        grid: the layout's :class:`GridMap`, if already built.

    Returns:
        A :class:`TourResult`; ``paths`` has one array per vehicle (in ``layout.vehicles``
        order). ``lower_bound`` bounds the sum of costs over all assignments; the status is
        ``OPTIMAL`` only when the plan meets it.

    Raises:
        InstanceError: bad solver name, no vehicles or cargo, or a cargo no vehicle reaches.
    """
    began = time.perf_counter()
    if not isinstance(layout, Layout):
        raise InstanceError(f"plan_cargo_tours needs a warehouse Layout, got {type(layout)}")
    entry = registry.planner(solver, "tours")
    config = entry.config() if config is None else config
    vehicles, cargo = layout.vehicle_cells(), layout.cargo_cells()
    if len(vehicles) == 0 or len(cargo) == 0:
        raise InstanceError("the layout needs at least one vehicle and one cargo")
    grid = grid if grid is not None else GridMap.from_layout(layout)
    rng = rng if rng is not None else np.random.default_rng(0)
    cargo_ids = grid.ids_of(cargo, "cargo")
    vehicle_ids = grid.ids_of(vehicles, "vehicles")
    dist = grid.distances(cargo_ids)
    dvc, dcc = dist[:, vehicle_ids].T, dist[:, cargo_ids].T
    assignment = assign_tours(dvc, dcc, exact_cargo=exact_cargo, time_limit=0.2 * time_limit,
                              rng=rng)
    sequences = [cargo[list(t)] if t else vehicles[v : v + 1]
                 for v, t in enumerate(assignment.tours)]
    instance = Instance(grid, vehicles, sequences)
    remaining = max(began + time_limit - time.perf_counter(), 0.0)
    result = entry.solve(instance, config, time_limit=remaining, rng=rng)
    lower = float(assignment.total_lower_bound)
    status = result.status
    if status.solved:
        status = PlanStatus.OPTIMAL if result.sum_of_costs == lower else PlanStatus.SOLVED
    return TourResult(
        status=status,
        solver=f"tours+{result.solver}",
        paths=result.paths,
        sum_of_costs=result.sum_of_costs,
        makespan=result.makespan,
        lower_bound=lower,
        nodes_expanded=result.nodes_expanded,
        runtime_s=time.perf_counter() - began,
        message=result.message,
        stats={**result.stats, "tour_makespan": assignment.makespan,
               "tour_total": assignment.total,
               "tour_makespan_lower_bound": assignment.makespan_lower_bound,
               "tours_exact": float(assignment.exact)},
        tours=assignment.tours,
        assignment=assignment,
    )


"""Expert plans for warehouse episodes: cargo tours turned into conflict-free paths.

:func:`plan_cargo_tours` assigns and orders the cargo (:mod:`planners.grid.assign`), then
plans every vehicle through its cargo cells in order. ``solver="auto"`` picks by fleet size:
up to :data:`CBS_MAX_VEHICLES` vehicles CBS over goal sequences (Sharon et al. 2015, optimal
sum of costs for the fixed tours) gets its share of the time; larger fleets, or a CBS that
runs out of its share, go to prioritized SIPP planning (Silver 2005; Phillips & Likhachev
2011), and if no priority order works in time, to multi-goal LaCAM (Okumura 2023). CBS
alone, prioritized planning alone or LaCAM alone can also be chosen. A vehicle stays on its
last cargo cell (or its start, without cargo) once done; the others plan around it.

Env semantics: a cargo is picked by whichever vehicle enters its cell first, so a vehicle
crossing another's cargo cell picks it early; that is harmless, since every cargo is still
visited by its own vehicle and the plan is conflict-free at every step. The episode ends
when the last cargo is picked, at the latest at the plan's makespan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from planners.errors import InstanceError
from planners.gc_pause import without_gc
from planners.grid.assign import TourAssignment, assign_tours
from planners.grid.cbs import CBSConfig, solve_cbs
from planners.grid.fleet import solve_lacam
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.grid.prioritized import solve_prioritized
from planners.result import PlanResult, PlanStatus
from warehouse.layout import Layout

TourSolver = Literal["auto", "cbs", "prioritized", "lacam"]
TOUR_SOLVERS = ("auto", "cbs", "prioritized", "lacam")
CBS_MAX_VEHICLES = 32
"""``auto`` tries CBS up to this many vehicles. Measured on generated rack warehouses, CBS
proves the tours' optimum in well under a second up to 64 vehicles, but prioritized
planning is within 0.5% of it there at a tenth of the time, and CBS's risk of spending its
whole share on one hard conflict grows with the fleet."""
PRIORITIZED_SHARE = 0.5
"""Fraction of the remaining time ``auto`` gives prioritized planning before LaCAM."""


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
    solver: TourSolver | str = "auto",
    cbs_share: float = 0.5,
    exact_cargo: int = 10,
    rng: np.random.Generator | None = None,
    grid: GridMap | None = None,
) -> TourResult:
    """Plan collision-free paths that collect every cargo of a layout.

    Args:
        layout: a :class:`warehouse.layout.Layout` with vehicles and cargo.
        time_limit: total wall-clock budget in seconds.
        solver: ``"auto"`` (CBS for fleets up to :data:`CBS_MAX_VEHICLES`, prioritized
            planning beyond or when CBS times out, LaCAM when that times out too),
            ``"cbs"`` only (optimal for the tours, may time out), ``"prioritized"`` (SIPP)
            or ``"lacam"`` (multi-goal LaCAM).
        cbs_share: fraction of the remaining budget ``"auto"`` gives CBS before falling back.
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
    if solver not in TOUR_SOLVERS:
        raise InstanceError(f"solver must be one of {', '.join(TOUR_SOLVERS)}, got {solver!r}")
    if not 0.0 < cbs_share <= 1.0:
        raise InstanceError(f"cbs_share must be in (0, 1], got {cbs_share}")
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
    deadline = began + time_limit
    result, fallbacks = None, 0
    for stage, share in _stages(solver, instance.n, cbs_share):
        budget = share * (deadline - time.perf_counter())
        if result is not None and budget <= 0:
            break
        result = _solve(stage, instance, max(budget, 0.0), rng)
        if result.status is not PlanStatus.TIMEOUT:
            break
        fallbacks += 1
    assert result is not None  # every solver has at least one stage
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
        stats={**result.stats, "fallbacks": float(fallbacks),
               "tour_makespan": assignment.makespan, "tour_total": assignment.total,
               "tour_makespan_lower_bound": assignment.makespan_lower_bound,
               "tours_exact": float(assignment.exact)},
        tours=assignment.tours,
        assignment=assignment,
    )


def _stages(solver: str, n: int, cbs_share: float) -> list[tuple[str, float]]:
    """The planners a solver name runs, each with its share of the time then left."""
    if solver != "auto":
        return [(solver, 1.0)]
    head = [("cbs", cbs_share)] if n <= CBS_MAX_VEHICLES else []
    return [*head, ("prioritized", PRIORITIZED_SHARE), ("lacam", 1.0)]


def _solve(stage: str, instance: Instance, limit: float, rng: np.random.Generator) -> PlanResult:
    if stage == "cbs":
        return solve_cbs(instance, time_limit=limit, config=CBSConfig())
    if stage == "prioritized":
        return solve_prioritized(instance, time_limit=limit, rng=rng)
    return solve_lacam(instance, time_limit=limit, rng=rng)

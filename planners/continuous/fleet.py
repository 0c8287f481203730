"""Expert plans from the sampling planners: tours, OMPL paths, tracking, space-time priorities.

:func:`plan_ompl_tours` is the sampling-planner counterpart of
:func:`planners.grid.tours.plan_cargo_tours`, for either motion model of the env:

1. **Tours.** Shortest disc paths between every start and cargo (the visibility graph of
   the obstacles inflated by the radius, :mod:`planners.sampling.visibility`) feed the grid
   planners' assignment and ordering code (:func:`planners.grid.assign.assign_tours`).
2. **Paths.** Each vehicle, longest tour first, gets one OMPL path per leg
   (:func:`planners.sampling.plan_path`) around the obstacles and around the start discs of
   the vehicles not planned yet.
3. **Actions.** :func:`planners.continuous.tracker.track_path` turns each path into the
   continuous env's discrete actions; for the lattice model
   :func:`planners.continuous.lattice.path_to_cells` turns it into a walk over free cells.
4. **Time.** :func:`planners.continuous.timing.schedule` inserts waits so that the vehicle
   stays clear of the timed trajectories of the vehicles planned before it (continuous: two
   radii between the swept discs; lattice: a cell between the moving cell centres, which
   excludes vertex and swap conflicts and, conservatively, turning into a vacated cell
   behind another vehicle). If no schedule
   exists (an earlier vehicle parks on its way), its legs are planned again with the earlier
   vehicles' parking spots as obstacles. If that fails too, the plan fails and says why.

The result holds the joint ``(T, n)`` action array to replay in the env.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planners.actions import paths_to_actions
from planners.continuous.lattice import path_to_cells
from planners.continuous.model import Disc, FreeSpace, Unicycle
from planners.continuous.timing import schedule
from planners.continuous.tracker import track_path
from planners.errors import PathError
from planners.grid.assign import TourAssignment, assign_tours
from planners.grid.graph import GridMap
from planners.result import PlanStatus
from planners.sampling import plan_path
from planners.sampling.visibility import visibility_shortest_path
from warehouse.actions import NOOP
from warehouse.layout import Layout
from warehouse.scenarios import EnvConfig

_MARGIN = 1e-3
"""Metres of clearance kept beyond touching, against rounding in the env's replay."""
_CM = 100
"""The assignment code works on integers: distances go in as centimetres."""


@dataclass(frozen=True)
class ContinuousPlan:
    """What :func:`plan_ompl_tours` returns.

    Attributes:
        status: ``SOLVED`` with actions, else ``TIMEOUT`` / ``INFEASIBLE`` with a message.
        planner: the OMPL planner used for the legs.
        actions: ``(T, n)`` int64 env actions of the config's motion model, read-only.
        tours: per vehicle, the cargo indices it visits, in order.
        paths: per vehicle, its OMPL legs joined into one ``(P, 2)`` path in metres.
        length: total length of the paths, metres.
        lower_bound: a lower bound on the total tour length over all assignments, metres.
        runtime_s: wall time.
        message: why the plan failed, if it did.
        stats: counters (waits inserted, replanned vehicles, OMPL time).
    """

    status: PlanStatus
    planner: str
    actions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    tours: tuple[tuple[int, ...], ...] = ()
    paths: tuple[np.ndarray, ...] = ()
    length: float | None = None
    lower_bound: float | None = None
    runtime_s: float = 0.0
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.actions.setflags(write=False)


@dataclass
class _Vehicle:
    """One vehicle's planned path, actions and scheduled trajectory."""

    actions: np.ndarray
    path: np.ndarray
    trajectory: np.ndarray
    """``(T + 1, 2)`` centre at every time step of its schedule."""


@dataclass(frozen=True)
class _Failure:
    """Why a vehicle could not be planned: ``INFEASIBLE`` when a leg is proved impossible."""

    status: PlanStatus
    message: str


def _assignment(layout: Layout, rng: np.random.Generator, time_limit: float) -> TourAssignment:
    points = [*layout.vehicles, *layout.cargo]
    cm = np.full((len(points), len(points)), -1, dtype=np.int64)
    np.fill_diagonal(cm, 0)
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            shortest = visibility_shortest_path(layout, points[i], points[j])
            if shortest is not None:
                cm[i, j] = cm[j, i] = round(shortest[0] * _CM)
    m = len(layout.vehicles)
    return assign_tours(cm[:m, m:], cm[m:, m:], rng=rng, time_limit=time_limit)


def _scheduled_positions(timed: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``(T + 1, 2)`` centres over a schedule whose non-wait actions visit ``positions``
    (``positions[i]``: after the i-th action, ``positions[0]`` the start)."""
    done = np.concatenate([[0], np.cumsum(timed != NOOP)])
    return positions[done]


def _plan_vehicle(
    layout: Layout,
    lattice: np.ndarray | None,
    model: Unicycle,
    start: tuple[float, float],
    tour: tuple[int, ...],
    discs: tuple[Disc, ...],
    planner: str,
    leg_time: float,
    seed: int,
    stats: dict[str, Any],
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | _Failure:
    """Actions, their centres and the OMPL path through ``tour``; or why it failed.

    With a ``lattice`` (the free cells), the actions are lattice moves along the path's
    cells, avoiding the cells of the discs."""
    space = FreeSpace(layout, model.radius + _MARGIN, discs)
    pose: tuple[float, float, int] = (start[0], start[1], 0)
    actions: list[int] = []
    poses: list[tuple[float, float, int]] = []
    path: list[np.ndarray] = [np.asarray([start])]
    for leg, cargo in enumerate(tour):
        goal = layout.cargo[cargo]
        began = time.perf_counter()
        result = plan_path(layout, pose[:2], goal, planner=planner, time_limit=leg_time,
                           seed=seed + leg, static_discs=discs)
        stats["ompl_time_s"] += time.perf_counter() - began
        if not result.status.solved:
            # Proved only without other vehicles: with them, prioritized planning is incomplete.
            proved = result.status is PlanStatus.INFEASIBLE and not discs
            status = PlanStatus.INFEASIBLE if proved else PlanStatus.TIMEOUT
            return _Failure(status, f"OMPL {planner} {result.status.value} to cargo {cargo}: "
                                    f"{result.message}")
        path.append(result.points[1:])
        if lattice is not None:
            pose = (float(goal[0]), float(goal[1]), 0)
            continue
        tracked = track_path(space, model, pose, result.points, model.pick_radius - _MARGIN)
        if tracked is None:
            return _Failure(PlanStatus.TIMEOUT, f"the tracker found no actions reaching cargo "
                                                f"{cargo} along the path")
        actions.extend(tracked.actions)
        poses.extend(tracked.poses)
        if tracked.poses:
            pose = tracked.poses[-1]
    whole = np.concatenate(path)
    if lattice is not None:
        free = lattice.copy()
        for x, y, _ in discs:
            col, row = layout.cell_of((x, y))
            free[row, col] = False
        try:
            cells = path_to_cells(layout, GridMap(free), whole)
        except PathError as exc:
            return _Failure(PlanStatus.TIMEOUT, f"no lattice walk along the path: {exc}")
        moves = paths_to_actions([cells])[:, 0]
        return moves, (cells + 0.5) * layout.cell_size, whole
    positions = np.array([start, *[(x, y) for x, y, _ in poses]], dtype=np.float64)
    return np.asarray(actions, dtype=np.int64), positions, whole


def plan_ompl_tours(
    layout: Layout,
    config: EnvConfig,
    *,
    planner: str = "bitstar",
    time_limit: float = 30.0,
    leg_time: float = 0.1,
    seed: int = 0,
) -> ContinuousPlan:
    """Plan env actions that collect every cargo of ``layout``, in ``config.motion``.

    Args:
        layout: the instance (vehicles start at their points, heading east).
        config: the env options: ``motion`` chooses the actions' model; ``linear_step``,
            ``angular_step_deg`` and ``pick_radius`` the continuous vehicle.
        planner: the OMPL planner of the legs (:data:`planners.sampling.SAMPLING_PLANNERS`).
        time_limit: the whole plan's budget, seconds.
        leg_time: OMPL's budget per leg (at most an equal share of half the time limit);
            BIT* is within 1.5 % of the shortest path at 0.1 s (docs/planners.md).
        seed: OMPL's seed (leg ``i`` of a vehicle uses ``seed + i``) and the assignment's.
    """
    began = time.perf_counter()
    model = Unicycle.of(layout, config)
    rng = np.random.default_rng(seed)
    assignment = _assignment(layout, rng, time_limit=min(5.0, time_limit / 4))
    legs = max(1, sum(len(t) for t in assignment.tours))
    leg_time = max(0.01, min(leg_time, time_limit / 2 / legs))
    stats: dict[str, Any] = {"ompl_time_s": 0.0, "waits": 0, "replanned": 0}
    order = sorted(range(len(layout.vehicles)), key=lambda v: -assignment.lengths[v])
    starts = [(float(x), float(y)) for x, y in layout.vehicles]
    lattice = GridMap.from_layout(layout).free if config.motion == "lattice" else None
    if lattice is None:
        gap, keep_off = 2 * model.radius + _MARGIN, model.radius
    else:
        # A disc of 3/4 cell around a cell centre keeps a footprint's centre out of that cell.
        gap, keep_off = layout.cell_size * (1 - 1e-9), 0.75 * layout.cell_size
    planned: dict[int, _Vehicle] = {}

    def failed(status: PlanStatus, message: str) -> ContinuousPlan:
        return ContinuousPlan(status=status, planner=planner, tours=assignment.tours,
                              runtime_s=time.perf_counter() - began, message=message,
                              stats=stats)

    for rank, v in enumerate(order):
        waiting: tuple[Disc, ...] = tuple((*starts[u], keep_off) for u in order[rank + 1:])
        parked: tuple[Disc, ...] = tuple(
            (float(p.trajectory[-1][0]), float(p.trajectory[-1][1]), keep_off)
            for p in planned.values()
        )
        others = _timed(planned)
        attempt: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        reason = _Failure(PlanStatus.TIMEOUT, "")
        for discs in (waiting, waiting + parked):
            planned_path = _plan_vehicle(layout, lattice, model, starts[v], assignment.tours[v],
                                         discs, planner, leg_time, seed, stats)
            if isinstance(planned_path, _Failure):
                reason = planned_path
                continue
            actions, positions, path = planned_path
            horizon = len(others) + 4 * len(actions) + 50
            timed = schedule(actions, positions, others, gap, horizon)
            if timed is not None:
                attempt = (timed, path, positions)
                break
            reason = _Failure(PlanStatus.TIMEOUT,
                              "no schedule avoids the vehicles planned before it")
            stats["replanned"] += 1
        if time.perf_counter() - began > time_limit:
            return failed(PlanStatus.TIMEOUT, f"time limit of {time_limit} s reached at "
                          f"vehicle {v}")
        if attempt is None:
            return failed(reason.status, f"vehicle {v}: {reason.message}")
        timed, path, positions = attempt
        stats["waits"] += int((timed == NOOP).sum())
        planned[v] = _Vehicle(actions=timed, path=path,
                              trajectory=_scheduled_positions(timed, positions))

    horizon = max(len(p.actions) for p in planned.values())
    joint = np.full((horizon, len(layout.vehicles)), NOOP, dtype=np.int64)
    for v, p in planned.items():
        joint[: len(p.actions), v] = p.actions
    paths = tuple(planned[v].path for v in range(len(layout.vehicles)))
    length = float(sum(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths))
    return ContinuousPlan(
        status=PlanStatus.SOLVED, planner=planner, actions=joint, tours=assignment.tours,
        paths=paths, length=length, lower_bound=assignment.total_lower_bound / _CM,
        runtime_s=time.perf_counter() - began, stats=stats,
    )


def _timed(planned: dict[int, _Vehicle]) -> np.ndarray:
    """``(T, m, 2)`` centres of the planned vehicles at every time (parked after their end)."""
    if not planned:
        return np.zeros((1, 0, 2))
    length = max(len(p.trajectory) for p in planned.values())
    out = np.empty((length, len(planned), 2))
    for i, p in enumerate(planned.values()):
        out[: len(p.trajectory), i] = p.trajectory
        out[len(p.trajectory):, i] = p.trajectory[-1]
    return out

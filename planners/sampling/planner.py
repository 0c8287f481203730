"""Single-vehicle sampling-based planning with OMPL: :func:`plan_path`.

Planners: RRT* (Karaman & Frazzoli 2011), PRM* (ibid.), BIT* (Gammell et al. 2015),
RRT-Connect (Kuffner & LaValle 2000) and Informed RRT* (Gammell et al. 2014), all from OMPL
(Sucan et al. 2012). The optimising ones minimise path length for the whole time limit;
RRT-Connect stops at its first solution. Validity is decided by FCL
(:mod:`planners.sampling.validity`), motions by FCL sweeps (:mod:`planners.sampling.backend`),
and the returned path is swept again before it is called solved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Literal, get_args

import numpy as np

from planners.checks import check_range, check_seed, check_time_limit
from planners.errors import InstanceError
from planners.result import PlanStatus
from planners.sampling import backend
from planners.sampling.path import SampledPath
from planners.sampling.validity import FootprintChecker, provably_disconnected
from warehouse.extras import require
from warehouse.geometry import MAX_LENGTH
from warehouse.layout import Layout

SamplingPlannerName = Literal["rrtstar", "prmstar", "bitstar", "rrtconnect", "informed_rrtstar"]
"""The OMPL planners of :func:`plan_path`."""
SAMPLING_PLANNERS: tuple[SamplingPlannerName, ...] = get_args(SamplingPlannerName)
"""Names accepted by :func:`plan_path`'s ``planner``."""
StateSpace = Literal["disc", "reeds_shepp", "dubins"]
"""OMPL state space of the vehicle: a holonomic disc in ``RealVectorStateSpace(2)``, or a
car in SE(2) that can (Reeds-Shepp) or cannot (Dubins) reverse."""
STATE_SPACES: tuple[StateSpace, ...] = get_args(StateSpace)
"""Values accepted by :func:`plan_path`'s ``motion``."""
SYMMETRIC_ONLY = ("prmstar", "informed_rrtstar")
"""Planners that assume a motion reversed is a motion (PRM's undirected roadmap, Informed
RRT*'s ellipse); they refuse ``dubins``."""
POSE_STEP = 0.1
"""Spacing of the returned unicycle poses (and of the motion checks), in cell sizes."""


def plan_path(
    layout: Layout,
    start: Sequence[float],
    goal: Sequence[float],
    *,
    planner: str = "rrtstar",
    motion: StateSpace = "disc",
    time_limit: float = 1.0,
    seed: int | None = None,
    simplify: bool = True,
    turning_radius: float | None = None,
    static_discs: Sequence[Sequence[float]] = (),
) -> SampledPath:
    """Plan a collision-free path for one vehicle from ``start`` to ``goal``.

    Args:
        layout: the world; the vehicle is a disc of ``layout.vehicle_radius``.
        start: ``(x, y)`` metres for ``disc``; ``(x, y, heading)`` (radians from +x towards
            +y) or ``(x, y)`` (heading 0) for ``reeds_shepp`` and ``dubins``.
        goal: as ``start``.
        planner: one of :data:`SAMPLING_PLANNERS`.
        motion: one of :data:`STATE_SPACES`.
        time_limit: wall-clock budget in seconds for the whole call; a tenth of it is kept
            for simplification when ``simplify``.
        seed: in ``[0, checks.MAX_SEED]``; seeds OMPL's RNG (``seed + 1``); runs of
            RRT-Connect repeat exactly, the optimising planners only as far as their
            wall-clock budget allows.
        simplify: shortcut and smooth the solution with OMPL's ``PathSimplifier``.
        turning_radius: minimum turning radius of the unicycle motions in metres
            (``layout.cell_size`` by default).
        static_discs: extra circular obstacles ``(x, y, radius)`` in metres, such as parked
            vehicles; the footprint must stay farther than ``radius + vehicle_radius``.

    Returns:
        A :class:`SampledPath`; never a path that fails the FCL re-check.

    Raises:
        InstanceError: on an unknown planner or motion (or ``prmstar`` or
            ``informed_rrtstar`` with ``dubins``), a time limit, seed or turning radius out of
            range (:mod:`planners.checks`; at most ``geometry.MAX_LENGTH`` metres), or a
            malformed start, goal or disc.
        MissingExtraError: without the ``ompl`` extra (before any check that could answer
            without OMPL, so the answer never depends on the instance).
    """
    require("ompl", backend.OMPL_FEATURE)
    began = time.perf_counter()
    _check_options(planner, motion, time_limit, seed, turning_radius)
    start_pose = _pose("start", start, motion)
    goal_pose = _pose("goal", goal, motion)
    discs = _discs(static_discs)
    checker = FootprintChecker(layout, discs)

    def result(status: PlanStatus, message: str, stats: dict[str, float] | None = None,
               points: np.ndarray | None = None, length: float | None = None) -> SampledPath:
        counters = {**(stats or {}), "validity_checks": checker.checks,
                    "fcl_queries": checker.world.queries}
        return SampledPath(status, planner, motion,
                           points=np.zeros((0, 2)) if points is None else points, length=length,
                           runtime_s=time.perf_counter() - began, message=message,
                           stats=counters)

    for name, pose in (("start", start_pose), ("goal", goal_pose)):
        problem = checker.problem(pose[0], pose[1])
        if problem is not None:
            return result(PlanStatus.INFEASIBLE,
                          f"{name} ({pose[0]:g}, {pose[1]:g}) is invalid: {problem}")
    if provably_disconnected(layout, discs, (start_pose[0], start_pose[1]),
                             (goal_pose[0], goal_pose[1])):
        return result(PlanStatus.INFEASIBLE,
                      "the goal is not in the start's free-space component")
    if seed is not None:
        backend.seed_ompl(seed)
    outcome = backend.run(
        checker, start_pose, goal_pose, planner=planner, motion=motion,
        turning_radius=layout.cell_size if turning_radius is None else float(turning_radius),
        step=POSE_STEP * layout.cell_size, deadline=began + time_limit, simplify=simplify,
        time_limit=time_limit,
    )
    if not outcome.exact:
        extra = " (OMPL found only an approximate one)" if outcome.approximate else ""
        return result(PlanStatus.TIMEOUT, f"no exact solution within {time_limit:g} s{extra}",
                      stats=outcome.stats)
    bad = checker.first_blocked(outcome.points)
    if bad is not None:
        a, b = outcome.points[bad, :2], outcome.points[min(bad + 1, len(outcome.points) - 1), :2]
        return result(PlanStatus.TIMEOUT,
                      f"OMPL's solution failed the FCL re-check between ({a[0]:.3f}, {a[1]:.3f})"
                      f" and ({b[0]:.3f}, {b[1]:.3f}); no valid path within {time_limit:g} s",
                      stats=outcome.stats)
    return result(PlanStatus.SOLVED, "", points=outcome.points, length=outcome.length,
                  stats=outcome.stats)


def _check_options(planner: str, motion: str, time_limit: float, seed: int | None,
                   turning_radius: float | None) -> None:
    if planner not in SAMPLING_PLANNERS:
        raise InstanceError(f"planner must be one of {', '.join(SAMPLING_PLANNERS)}, "
                            f"got {planner!r}")
    if motion not in STATE_SPACES:
        raise InstanceError(f"motion must be one of {', '.join(STATE_SPACES)}, got {motion!r}")
    if planner in SYMMETRIC_ONLY and motion == "dubins":
        raise InstanceError(f"planner {planner!r} needs motions that can be reversed, which "
                            "motion 'dubins' lacks; use rrtstar, bitstar or rrtconnect")
    check_time_limit(time_limit)
    if seed is not None:
        check_seed(seed)
    if turning_radius is not None:
        check_range("turning_radius", turning_radius, 0.0, MAX_LENGTH, above=True)


def _pose(name: str, value: Sequence[float], motion: str) -> tuple[float, ...]:
    form = "(x, y)" if motion == "disc" else "(x, y) or (x, y, heading)"
    try:
        numbers = [float(v) for v in value]
    except (TypeError, ValueError):
        raise InstanceError(f"{name} must be {form} in metres, got {value!r}") from None
    sizes = (2,) if motion == "disc" else (2, 3)
    if len(numbers) not in sizes or not all(math.isfinite(v) for v in numbers):
        raise InstanceError(f"{name} must be {form} for motion {motion!r}, got {value!r}")
    if motion != "disc" and len(numbers) == 2:
        numbers.append(0.0)
    return tuple(numbers)


def _discs(value: Sequence[Sequence[float]]) -> np.ndarray:
    try:
        discs = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        discs = np.zeros((0, 0))
    if discs.size == 0 and len(value) == 0:
        return np.zeros((0, 3))
    if discs.ndim != 2 or discs.shape[1] != 3:
        raise InstanceError(f"static_discs must be (x, y, radius) triples, got {value!r}")
    if not np.isfinite(discs).all() or (discs[:, 2] < 0).any():
        raise InstanceError("static_discs must hold finite (x, y, radius) with radius >= 0")
    return discs

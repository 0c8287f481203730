"""OMPL glue: state spaces, FCL-backed validity and motion validators, one planner run.

Both motion validators are Python subclasses of ``ompl.base.MotionValidator`` (OMPL 2.0's
nanobind bindings allow it), so OMPL never decides a motion by its own state sampling:

* ``disc`` (``RealVectorStateSpace(2)``): a motion is the straight segment, checked exactly
  by FCL's swept-capsule query.
* ``reeds_shepp`` / ``dubins`` (``ReedsSheppStateSpace`` / ``DubinsStateSpace``): a motion is
  the optimal curve (Reeds & Shepp 1990; Dubins 1957); it is sampled with
  ``space.interpolate`` at most ``step`` metres of arc apart and every chord between
  consecutive samples is checked as a capsule. The chord polyline is exactly what the
  planner returns, so the returned poses are checked exactly; the underlying arc strays
  from a chord by at most ``step**2 / (8 * turning_radius)``, and a Reeds-Shepp cusp by at
  most ``step / 2``.

Each validator is built on a SpaceInformation of its own: nanobind ties a validator to the
SpaceInformation it is built with, and the planner's SpaceInformation holds the validator,
so sharing one would make a reference cycle through C++ that Python cannot collect (and
nanobind reports as leaks at exit).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from planners.sampling.validity import FootprintChecker
from warehouse.extras import absent_module
from warehouse.layout import Layout

OMPL_FEATURE = "planners.sampling"
"""What the ``ompl`` extra adds, for the error when it is missing."""
try:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
except ModuleNotFoundError:  # the 'ompl' extra: planners.sampling imports, planning refuses
    ob = og = ou = absent_module("ompl", OMPL_FEATURE)

PLANNER_CLASSES: dict[str, Callable[[Any], Any]] = {
    "rrtstar": og.RRTstar,
    "prmstar": og.PRMstar,
    "bitstar": og.BITstar,
    "rrtconnect": og.RRTConnect,
    "informed_rrtstar": og.InformedRRTstar,
}
"""OMPL planner classes by name; all but ``rrtconnect`` optimise path length until time out."""
SIMPLIFY_SHARE = 0.1
"""Share of the time limit kept for path simplification."""


@dataclass(frozen=True)
class Outcome:
    """What one OMPL run produced (internal to :mod:`planners.sampling`).

    Attributes:
        exact: OMPL holds an exact solution.
        approximate: OMPL holds only an approximate one.
        points: the solution: ``(T, 2)`` waypoints, or ``(T, 3)`` poses at most ``step`` apart.
        length: metres along the solution (along the curves for unicycle motions).
        stats: counters and timings.
    """

    exact: bool
    approximate: bool
    points: np.ndarray
    length: float
    stats: dict[str, float] = field(default_factory=dict)


@contextmanager
def ompl_log(level: Any) -> Iterator[None]:
    """Set OMPL's console log level for a block (OMPL's INFO lines are noise to callers)."""
    previous = ou.getLogLevel()
    ou.setLogLevel(level)
    try:
        yield
    finally:
        ou.setLogLevel(previous)


def seed_ompl(seed: int) -> None:
    """Seed OMPL's global RNG so that the RNGs it creates next replay the same sequence.

    OMPL logs an error when it was seeded after drawing numbers, yet reseeds all the same
    (a same-seed run in the same process repeats); the log is silenced. OMPL rejects 0, so
    its seed is ``seed + 1``.
    """
    with ompl_log(ou.LOG_NONE):
        ou.RNG.setSeed(seed + 1)


class SegmentValidator(ob.MotionValidator):
    """Straight motions of the disc, checked exactly with FCL's swept capsule."""

    def __init__(self, si: Any, checker: FootprintChecker):
        super().__init__(si)
        self.checker = checker
        self.count = 0

    def checkMotion(self, a: Any, b: Any) -> bool:  # noqa: N802 (OMPL's name)
        self.count += 1
        return self.checker.segment_free((a[0], a[1]), (b[0], b[1]))


class CurveValidator(ob.MotionValidator):
    """Reeds-Shepp or Dubins motions, checked as capsules between samples ``step`` apart."""

    def __init__(self, si: Any, space: Any, checker: FootprintChecker, step: float):
        super().__init__(si)
        self.space = space
        self.checker = checker
        self.step = step
        self.scratch = space.allocState()
        self.count = 0

    def checkMotion(self, a: Any, b: Any) -> bool:  # noqa: N802 (OMPL's name)
        self.count += 1
        xy = [(a.getX(), a.getY())]
        xy.extend((x, y) for x, y, _ in curve(self.space, a, b, self.step, self.scratch))
        # The end first, then coarse to fine: a blocked motion is found in few queries.
        return all(self.checker.segment_free(xy[i], xy[i + 1]) for i in _spread(len(xy) - 1))


@lru_cache(maxsize=1024)
def _spread(count: int) -> tuple[int, ...]:
    """``0 .. count - 1``, last first, then midpoints of ever finer halves."""
    order, queue = [count - 1], deque([(0, count - 1)])
    while queue:
        lo, hi = queue.popleft()
        if lo < hi:
            mid = (lo + hi) // 2
            order.append(mid)
            queue.extend(((lo, mid), (mid + 1, hi)))
    return tuple(order)


def curve(
    space: Any, a: Any, b: Any, step: float, scratch: Any
) -> Iterator[tuple[float, float, float]]:
    """Poses along the optimal curve from ``a`` to ``b``, at most ``step`` apart, after ``a``."""
    count = max(1, math.ceil(space.distance(a, b) / step))
    for i in range(1, count + 1):
        space.interpolate(a, b, i / count, scratch)
        yield scratch.getX(), scratch.getY(), scratch.getYaw()


def make_space(motion: str, layout: Layout, turning_radius: float) -> Any:
    """The OMPL state space of a motion, bounded to where the footprint centre can be."""
    r = layout.vehicle_radius
    w, h = layout.size
    if motion == "disc":
        space = ob.RealVectorStateSpace(2)
    elif motion == "reeds_shepp":
        space = ob.ReedsSheppStateSpace(turning_radius)
    else:
        space = ob.DubinsStateSpace(turning_radius)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, r)
    bounds.setHigh(0, w - r)
    bounds.setLow(1, r)
    bounds.setHigh(1, h - r)
    space.setBounds(bounds)
    return space


def _state(space: Any, motion: str, pose: tuple[float, ...]) -> Any:
    state = space.allocState()
    if motion == "disc":
        state[0], state[1] = pose[0], pose[1]
    else:
        state.setXY(pose[0], pose[1])
        state.setYaw(math.remainder(pose[2], 2.0 * math.pi))
    return state


def run(
    checker: FootprintChecker,
    start: tuple[float, ...],
    goal: tuple[float, ...],
    *,
    planner: str,
    motion: str,
    turning_radius: float,
    step: float,
    deadline: float,
    simplify: bool,
    time_limit: float,
) -> Outcome:
    """Plan with OMPL until ``deadline`` (a ``time.perf_counter`` value)."""
    layout = checker.world.layout
    space = make_space(motion, layout, turning_radius)
    setup = og.SimpleSetup(space)
    if motion == "disc":
        setup.setStateValidityChecker(lambda s: checker.free(s[0], s[1]))
    else:
        setup.setStateValidityChecker(lambda s: checker.free(s.getX(), s.getY()))
    si = setup.getSpaceInformation()
    own = ob.SpaceInformation(space)  # see the module docstring: no cycle through C++
    validator: SegmentValidator | CurveValidator = (
        SegmentValidator(own, checker)
        if motion == "disc"
        else CurveValidator(own, space, checker, step)
    )
    si.setMotionValidator(validator)
    setup.setStartAndGoalStates(_state(space, motion, start), _state(space, motion, goal))
    setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    algorithm = PLANNER_CLASSES[planner](si)
    setup.setPlanner(algorithm)
    reserve = SIMPLIFY_SHARE * time_limit if simplify else 0.0
    began = time.perf_counter()
    with ompl_log(ou.LOG_ERROR):
        budget = deadline - began - reserve
        status = setup.solve(budget).getStatus() if budget > 0 else None
        solved_at = time.perf_counter()
        exact = setup.haveExactSolutionPath()
        path = setup.getSolutionPath() if exact else None
        if path is not None and simplify and deadline > solved_at:
            simplifier = setup.getPathSimplifier()
            # Optimising planners can end on thousands of collinear states, which make the
            # shortcutting pass quadratic; dropping vertices first is linear.
            simplifier.reduceVertices(path)
            simplifier.simplify(path, max(deadline - time.perf_counter(), 0.0), False)
    done = time.perf_counter()
    stats = {
        "motion_checks": validator.count,
        "solve_s": solved_at - began,
        "simplify_s": done - solved_at,
    }
    if hasattr(algorithm, "numIterations"):
        stats["planner_iterations"] = algorithm.numIterations()
    if planner != "bitstar":  # BIT*'s getPlannerData leaves objects nanobind reports as leaked
        data = ob.PlannerData(si)
        algorithm.getPlannerData(data)
        stats["planner_states"] = data.numVertices()
    approximate = status == ob.PlannerStatus.PlannerStatusType.APPROXIMATE_SOLUTION
    if path is None:
        return Outcome(False, approximate, np.zeros((0, 2 if motion == "disc" else 3)), 0.0, stats)
    states = path.getStates()
    if motion == "disc":
        points = np.array([(s[0], s[1]) for s in states], dtype=np.float64)
        length = float(np.hypot(*np.diff(points, axis=0).T).sum()) if len(points) > 1 else 0.0
    else:
        scratch = space.allocState()
        poses = [(states[0].getX(), states[0].getY(), states[0].getYaw())]
        for a, b in zip(states, states[1:], strict=False):
            poses.extend(curve(space, a, b, step, scratch))
        points = np.array(poses, dtype=np.float64)
        length = float(sum(space.distance(a, b) for a, b in zip(states, states[1:], strict=False)))
    return Outcome(True, False, points, length, stats)

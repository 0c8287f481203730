"""Sampling planner benchmark: OMPL planners against the visibility-graph shortest path.

``python tools/bench.py sampling`` (the full protocol: every planner on the three built-in
layouts, 20 start/goal pairs, budgets 0.1, 0.5 and 1 s, disc motion; about 8 minutes).
A quick run:

    python tools/bench.py sampling --pairs 3 --budgets 0.1 0.5 --planners rrtstar bitstar \\
        --scenarios dynamic

Pairs are drawn (seeded) uniformly over valid footprint positions, kept when the
visibility graph reaches the goal; its length is the baseline of every path length, so
``length / shortest`` is measured in the same run. A failure counts in the success rate
only. The validity check rate compares FCL footprint queries called directly (the
baseline) with the same queries through OMPL's ``SpaceInformation.isValid`` and the
Python validity checker, on the same random states.

The direct FCL check rate is also the run's machine reference (:mod:`perf.reference`'s
convention): each planner's FCL queries/s are printed over it (``vs ref``). The target is a
success rate and a path quality at a wall-clock budget, so it is not a ratio; a ``vs ref``
well below the other rows' says a run was starved of CPU rather than that a planner got worse.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np
import tyro
from ompl import geometric as og
from tqdm import tqdm

from perf.reference import ratio_line
from planners.cli import SamplingPlannerName
from planners.sampling import SAMPLING_PLANNERS, plan_path, visibility_shortest_path
from planners.sampling.backend import make_space
from planners.sampling.validity import FootprintChecker
from warehouse.geometry import FREE, CollisionWorld
from warehouse.layout import Layout, Point
from warehouse.scenarios import PAPER_SCENARIOS, PaperScenario, builtin_layout

TARGET = (1.0, 1.0, 1.02)
"""Budget (s), success rate and worst length / shortest the best planner must reach."""


@dataclass(frozen=True)
class SamplingBenchArgs:
    """Flags of ``bench.py sampling`` (defaults: the full protocol)."""

    scenarios: tuple[PaperScenario, ...] = PAPER_SCENARIOS
    """Built-in layouts to plan on."""
    planners: tuple[SamplingPlannerName, ...] = SAMPLING_PLANNERS
    """OMPL planners to compare."""
    budgets: tuple[float, ...] = (0.1, 0.5, 1.0)
    """Time limits in seconds."""
    pairs: int = 20
    """Start/goal pairs per layout."""
    checks: int = 20000
    """Footprint queries per validity-rate measurement."""
    seed: int = 0
    """Seed of the pairs and the states; planner seeds follow from it."""


def draw_pairs(layout: Layout, count: int, rng: np.random.Generator
               ) -> list[tuple[Point, Point, float]]:
    """``count`` (start, goal, shortest length) triples, uniform over valid positions."""
    world = CollisionWorld(layout)
    r = layout.vehicle_radius
    w, h = layout.size

    def valid_point() -> Point:
        while True:
            x, y = rng.uniform(r, w - r), rng.uniform(r, h - r)
            if world.footprint(x, y) == FREE:
                return float(x), float(y)

    pairs: list[tuple[Point, Point, float]] = []
    while len(pairs) < count:
        start, goal = valid_point(), valid_point()
        found = visibility_shortest_path(layout, start, goal)
        if found is not None and found[0] > 0:
            pairs.append((start, goal, found[0]))
    return pairs


def check_rates(layout: Layout, count: int, rng: np.random.Generator) -> tuple[float, float]:
    """Footprint checks per second: FCL called directly, and through OMPL's validity checker."""
    r = layout.vehicle_radius
    w, h = layout.size
    xs, ys = rng.uniform(r, w - r, count).tolist(), rng.uniform(r, h - r, count).tolist()
    world = CollisionWorld(layout)
    began = time.perf_counter()
    for x, y in zip(xs, ys, strict=True):
        world.footprint(x, y)
    direct = count / (time.perf_counter() - began)
    checker = FootprintChecker(layout, np.zeros((0, 3)))
    space = make_space("disc", layout, layout.cell_size)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: checker.free(s[0], s[1]))
    si = setup.getSpaceInformation()
    states = []
    for x, y in zip(xs, ys, strict=True):
        state = space.allocState()
        state[0], state[1] = x, y
        states.append(state)
    began = time.perf_counter()
    for state in states:
        si.isValid(state)
    through = count / (time.perf_counter() - began)
    assert checker.checks == count
    return direct, through


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; 0 when the target was met on every layout, 1 otherwise, 2 on bad
    arguments."""
    args = tyro.cli(SamplingBenchArgs, args=sys.argv[1:] if argv is None else argv,
                    prog="bench.py sampling", description=__doc__.split("\n\n")[0])
    if args.pairs < 1 or min(args.budgets, default=0.0) <= 0:
        print("bench.py sampling: error: --pairs must be >= 1 and --budgets positive seconds",
              file=sys.stderr)
        return 2

    rng = np.random.default_rng(args.seed)
    rows: list[tuple[str, str, float, float, float, float, float, float]] = []
    rates: list[tuple[str, float, float]] = []
    jobs = len(args.scenarios) * len(args.planners) * len(args.budgets) * args.pairs
    bar = tqdm(total=jobs, desc="sampling bench", unit="run", file=sys.stderr)
    for scenario in args.scenarios:
        layout = builtin_layout(scenario)
        pairs = draw_pairs(layout, args.pairs, rng)
        rates.append((scenario, *check_rates(layout, args.checks, rng)))
        for planner in args.planners:
            for budget in args.budgets:
                ratios, times, queries = [], [], []
                for i, (start, goal, shortest) in enumerate(pairs):
                    result = plan_path(layout, start, goal, planner=planner,
                                       time_limit=budget, seed=args.seed + i)
                    times.append(result.runtime_s)
                    queries.append(result.stats["fcl_queries"] / result.runtime_s)
                    if result.status.solved and result.length is not None:
                        ratios.append(result.length / shortest)
                    bar.update(1)
                success = len(ratios) / len(pairs)
                median = statistics.median(ratios) if ratios else float("nan")
                worst = max(ratios) if ratios else float("nan")
                rows.append((scenario, planner, budget, success, median, worst,
                             statistics.median(times), statistics.median(queries)))
    bar.close()

    reference = {scenario: direct for scenario, direct, _ in rates}
    print(f"\nDisc motion, {args.pairs} pairs per layout; length / visibility-graph shortest")
    print(f"{'scenario':<15}{'planner':<18}{'budget s':>9}{'success':>9}{'median':>9}"
          f"{'worst':>9}{'time s':>9}{'FCL q/s':>10}{'vs ref':>8}")
    for scenario, name, budget, success, median, worst, took, qps in rows:
        print(f"{scenario:<15}{name:<18}{budget:>9g}{success:>9.0%}{median:>9.4f}"
              f"{worst:>9.4f}{took:>9.3f}{qps:>10,.0f}{qps / reference[scenario]:>7.3f}x")

    print(f"\nFootprint checks per second ({args.checks:,} random states)")
    print(f"{'scenario':<15}{'FCL direct':>12}{'via OMPL':>12}{'ratio':>8}")
    for scenario, direct, through in rates:
        print(f"{scenario:<15}{direct:>12,.0f}{through:>12,.0f}{through / direct:>7.2f}x")
        print(ratio_line(f"FCL footprint checks called directly, {scenario}", direct,
                         "checks/s"))

    budget, rate, bound = TARGET
    print(f"\ntarget at {budget:g} s: {rate:.0%} success and worst length <= {bound} x shortest")
    met_all = True
    for scenario in args.scenarios:
        at = [r for r in rows if r[0] == scenario and r[2] == budget]
        if not at:
            print(f"{scenario:<15}not measured (no {budget:g} s budget)")
            continue
        best = min(at, key=lambda r: (-r[3], math.inf if math.isnan(r[5]) else r[5]))
        met = best[3] >= rate and best[5] <= bound
        met_all &= met
        print(f"{scenario:<15}best {best[1]}: {best[3]:.0%}, worst {best[5]:.4f} -> "
              f"{'met' if met else 'NOT met'}")
    return 0 if met_all else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""Expert generation throughput: verified episodes/s, by scenario, backend and worker count.

Each run generates a fresh dataset in a temporary folder with ``sdrl.experts.generate.generate``
(plan, replay-verify, write Minari) and reports verified episodes per second; the local
one-worker run of the same scenario is the baseline of the speed-up column. With
``--backends local ray`` the Ray backend runs on a local Ray instance (all cores; started
once, its start-up timed apart) and the benchmark also times Ray's scheduling overhead: a
round trip of empty tasks, per task and per episode at the batch size.

``--fleet`` times fleet-scale experts instead: procedural warehouses of :data:`FLEETS`
(vehicles x cargo on n x n layouts), per planner and worker count, with the solver that
ran, the plan's makespan and sum of costs over their lower bounds, and the failures; the
first planner's one-worker run is the baseline of the speed-up column.

Around each scenario's (or fleet case's) runs, before and after, it times the planning
reference of :mod:`perf.reference` (plain-Python breadth-first searches over the layout's
free cells); the targets are episodes per thousand reference searches (``eps/kBFS``), the
rate over the mean of the two reference rates.
"""

from __future__ import annotations

import sys
import tempfile
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from perf.reference import python_bfs_rate, ratio_line
from sdrl.experts.backends import BackendName, ray_session
from sdrl.experts.generate import Backend, GenerationSummary, generate
from sdrl.experts.spec import ExpertSpec, lattice_planners
from warehouse.cli import parse
from warehouse.env import WarehouseEnv
from warehouse.generate import RackParams, generate_world
from warehouse.geometry import FREE, occupancy_grid
from warehouse.scenarios import ScenarioName
from warehouse.spec import EnvSpec

TARGET_DYNAMIC = 1.3
"""``dynamic``: it was 20 verified episodes/s, 0.34 of one worker's 58.4 then; one worker ran
at 3.8 episodes per thousand reference searches when the reference came in: 0.34 x 3.8."""
TARGET_COMPLEX = 2.5
"""``complex-fixed``: it was 2 episodes/s, 0.44 of one worker's 4.5 then; one worker ran at
5.8 per thousand reference searches when the reference came in: 0.44 x 5.8."""
TARGET_K8 = 1.7
"""8 x 24 on 32 x 32: it was 5 episodes/s, 0.24 of one worker's 21.1 then; 7.3 per thousand
reference searches when the reference came in: 0.24 x 7.3."""
TARGET_K64 = 0.7
"""64 x 128 on 64 x 64: it was 0.5 episodes/s, 0.21 of one worker's 2.35 then; 3.5 per
thousand reference searches when the reference came in: 0.21 x 3.5."""
TARGETS = {"dynamic": TARGET_DYNAMIC, "complex-fixed": TARGET_COMPLEX}
"""Verified episodes per thousand reference searches to reach (lattice, best backend)."""
FLEETS = {"k8-c24-s32": (8, 24, 32, TARGET_K8), "k64-c128-s64": (64, 128, 64, TARGET_K64)}
"""Fleet cases: vehicles, cargo, layout side, and the episodes per thousand reference
searches to reach."""


def planner_choices() -> Any:
    """``--planners``' choices: the lattice tour planners registered when flags are parsed."""
    return tuple[Literal[lattice_planners()], ...]


@dataclass(frozen=True)
class ExpertsBenchArgs:
    """Expert generation throughput: verified episodes/s per backend and worker count
    (``--fleet``: fleet-scale procedural warehouses, per planner)."""

    scenarios: tuple[ScenarioName, ...] = ("dynamic", "complex-fixed")
    """Scenarios to generate."""
    episodes: tuple[int, ...] = (200, 20)
    """Episodes per scenario (one value per scenario)."""
    workers: tuple[int, ...] = (1, 2)
    """Local worker counts to time."""
    backends: tuple[BackendName, ...] = ("local",)
    """Backends to time."""
    batch_size: int = 8
    """Attempts per Ray task."""
    fleet: bool = False
    """Time the fleet cases (:data:`FLEETS`, local backend) instead of the scenarios."""
    fleet_cases: tuple[str, ...] = tuple(FLEETS)
    """Fleet cases to time."""
    fleet_episodes: tuple[int, ...] = (40, 6)
    """Episodes per fleet case (one value per case)."""
    planners: Annotated[tuple[str, ...], tyro.conf.arg(constructor_factory=planner_choices)] = (
        "auto",)
    """Lattice planners of the fleet cases (planners.registry's)."""


def main(argv: list[str] | None = None) -> int:
    args = parse(ExpertsBenchArgs, sys.argv[1:] if argv is None else argv, "bench.py experts")
    if args.fleet:
        return _fleet(args)
    counts = dict(zip(args.scenarios, args.episodes * len(args.scenarios), strict=False))
    rows: list[tuple[str, str, GenerationSummary, float]] = []
    references: dict[str, float] = {}
    with ExitStack() as stack:
        ray = None
        if "ray" in args.backends:
            began = time.perf_counter()
            ray = stack.enter_context(ray_session(None))
            print(f"local Ray instance started in {time.perf_counter() - began:.1f} s")
        for scenario in args.scenarios:
            baseline = None
            free = occupancy_grid(WarehouseEnv(scenario=scenario).layout) == FREE
            before = python_bfs_rate(free)
            for label, backend in _backends(args):
                with tempfile.TemporaryDirectory() as out:
                    spec = ExpertSpec(env=EnvSpec(scenario), episodes=counts[scenario])
                    summary = generate(spec, Path(out), backend=backend)
                rate = summary.episodes_per_s
                baseline = baseline or rate
                rows.append((scenario, label, summary, rate / baseline))
            references[scenario] = (before + python_bfs_rate(free)) / 2
            print(ratio_line(f"plain-Python BFS on {scenario}", references[scenario],
                             "searches/s"))
        if ray is not None:
            per_task = _round_trip(ray)
            print(f"Ray scheduling overhead: {per_task * 1e3:.2f} ms per task, "
                  f"{per_task / args.batch_size * 1e3:.3f} ms per episode at batch "
                  f"{args.batch_size}")
    print(f"\n{'scenario':<15}{'backend':>12}{'episodes/s':>12}{'eps/kBFS':>10}{'speed-up':>10}"
          f"{'plan s/ep':>11}{'steps/ep':>10}{'cost/LB':>9}{'failed':>8}")
    for scenario, label, s, speedup in rows:
        ratio = f"{s.mean_cost_over_lower_bound:.3f}" if s.mean_cost_over_lower_bound else "-"
        print(f"{scenario:<15}{label:>12}{s.episodes_per_s:>12.1f}"
              f"{1e3 * s.episodes_per_s / references[scenario]:>10.2f}{speedup:>9.2f}x"
              f"{s.planning_time_per_episode_s:>11.4f}{s.mean_steps:>10.1f}{ratio:>9}"
              f"{sum(s.failures.values()):>8}")
    for scenario, target in TARGETS.items():
        best = max((r[2].episodes_per_s for r in rows if r[0] == scenario), default=None)
        if best is not None:
            share = 1e3 * best / references[scenario]
            verdict = "met" if share >= target else "NOT met"
            print(f"target >= {target} verified episodes per 1,000 reference searches on "
                  f"{scenario}: {verdict} ({share:.2f}, {best:.1f} episodes/s)")
    return 0


def _fleet(args: ExpertsBenchArgs) -> int:
    """The fleet section: one row per case, planner and worker count."""
    counts = dict(zip(args.fleet_cases, args.fleet_episodes * len(args.fleet_cases),
                      strict=False))
    print(f"{'case':<14}{'planner':>12}{'workers':>8}{'episodes/s':>12}{'speed-up':>10}"
          f"{'plan s/ep':>11}{'makespan/LB':>12}{'SoC/LB':>8}{'failed':>8}  solvers")
    best: dict[str, float] = {}
    references: dict[str, float] = {}
    for case in args.fleet_cases:
        vehicles, cargo, side, _ = FLEETS[case]
        env = EnvSpec("procedural", options={"n_vehicles": vehicles, "n_cargo": cargo,
                                             "min_size": side, "max_size": side})
        free = generate_world(0, RackParams(side, side)).grid == FREE
        before = python_bfs_rate(free)
        baseline = None
        for planner in args.planners:
            for workers in args.workers:
                spec = ExpertSpec(env=env, planner=planner, episodes=counts[case])
                with tempfile.TemporaryDirectory() as out:
                    s = generate(spec, Path(out), backend=Backend(workers=workers),
                                 show_progress=False)
                baseline = baseline or s.episodes_per_s
                best[case] = max(best.get(case, 0.0), s.episodes_per_s)
                solvers = ", ".join(f"{k} x{n}" for k, n in sorted(s.solvers.items()))
                print(f"{case:<14}{planner:>12}{workers:>8}{s.episodes_per_s:>12.2f}"
                      f"{s.episodes_per_s / baseline:>9.2f}x{s.planning_time_per_episode_s:>11.3f}"
                      f"{_ratio(s.mean_makespan_over_lower_bound):>12}"
                      f"{_ratio(s.mean_cost_over_lower_bound):>8}"
                      f"{sum(s.failures.values()):>8}  {solvers}", flush=True)
        references[case] = (before + python_bfs_rate(free)) / 2
        print(ratio_line(f"plain-Python BFS on {side} x {side} racks", references[case],
                         "searches/s"))
    for case, rate in best.items():
        target = FLEETS[case][3]
        share = 1e3 * rate / references[case]
        verdict = "met" if share >= target else f"NOT met (at {share / target:.0%} of it)"
        print(f"target >= {target} verified episodes per 1,000 reference searches on {case}: "
              f"{verdict} ({share:.3f}, {rate:.2f} episodes/s)")
    return 0


def _ratio(value: float | None) -> str:
    return f"{value:.3f}" if value else "-"


def _backends(args: ExpertsBenchArgs) -> list[tuple[str, Backend]]:
    out = []
    if "local" in args.backends:
        out += [(f"local x{w}", Backend(workers=w)) for w in args.workers]
    if "ray" in args.backends:
        out.append(("ray", Backend("ray", batch=args.batch_size)))
    return out


def _noop() -> None:
    """An empty Ray task."""


def _round_trip(ray: object, tasks: int = 400) -> float:
    """Seconds per empty task, submitted and gathered in one go (warm workers)."""
    remote = ray.remote(num_cpus=1)(_noop)  # type: ignore[attr-defined]
    ray.get([remote.remote() for _ in range(20)])  # type: ignore[attr-defined]
    began = time.perf_counter()
    ray.get([remote.remote() for _ in range(tasks)])  # type: ignore[attr-defined]
    return (time.perf_counter() - began) / tasks


if __name__ == "__main__":
    raise SystemExit(main())

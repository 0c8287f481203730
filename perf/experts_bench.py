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

from sdrl.experts.backends import BackendName, ray_session
from sdrl.experts.generate import Backend, GenerationSummary, generate
from sdrl.experts.spec import ExpertSpec, lattice_planners
from warehouse.cli import parse
from warehouse.scenarios import ScenarioName
from warehouse.spec import EnvSpec

TARGETS = {"dynamic": 20.0, "complex-fixed": 2.0}
"""Verified episodes/s to reach on this 2-core machine (lattice)."""
FLEETS = {"k8-c24-s32": (8, 24, 32, 5.0), "k64-c128-s64": (64, 128, 64, 0.5)}
"""Fleet cases: vehicles, cargo, layout side, and the verified episodes/s to reach."""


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
    with ExitStack() as stack:
        ray = None
        if "ray" in args.backends:
            began = time.perf_counter()
            ray = stack.enter_context(ray_session(None))
            print(f"local Ray instance started in {time.perf_counter() - began:.1f} s")
        for scenario in args.scenarios:
            baseline = None
            for label, backend in _backends(args):
                with tempfile.TemporaryDirectory() as out:
                    spec = ExpertSpec(env=EnvSpec(scenario), episodes=counts[scenario])
                    summary = generate(spec, Path(out), backend=backend)
                rate = summary.episodes_per_s
                baseline = baseline or rate
                rows.append((scenario, label, summary, rate / baseline))
        if ray is not None:
            per_task = _round_trip(ray)
            print(f"Ray scheduling overhead: {per_task * 1e3:.2f} ms per task, "
                  f"{per_task / args.batch_size * 1e3:.3f} ms per episode at batch "
                  f"{args.batch_size}")
    print(f"\n{'scenario':<15}{'backend':>12}{'episodes/s':>12}{'speed-up':>10}"
          f"{'plan s/ep':>11}{'steps/ep':>10}{'cost/LB':>9}{'failed':>8}")
    for scenario, label, s, speedup in rows:
        ratio = f"{s.mean_cost_over_lower_bound:.3f}" if s.mean_cost_over_lower_bound else "-"
        print(f"{scenario:<15}{label:>12}{s.episodes_per_s:>12.1f}{speedup:>9.2f}x"
              f"{s.planning_time_per_episode_s:>11.4f}{s.mean_steps:>10.1f}{ratio:>9}"
              f"{sum(s.failures.values()):>8}")
    for scenario, target in TARGETS.items():
        best = max((r[2].episodes_per_s for r in rows if r[0] == scenario), default=None)
        if best is not None:
            verdict = "met" if best >= target else "NOT met"
            print(f"target >= {target} verified episodes/s on {scenario}: {verdict} ({best:.1f})")
    return 0


def _fleet(args: ExpertsBenchArgs) -> int:
    """The fleet section: one row per case, planner and worker count."""
    counts = dict(zip(args.fleet_cases, args.fleet_episodes * len(args.fleet_cases),
                      strict=False))
    print(f"{'case':<14}{'planner':>12}{'workers':>8}{'episodes/s':>12}{'speed-up':>10}"
          f"{'plan s/ep':>11}{'makespan/LB':>12}{'SoC/LB':>8}{'failed':>8}  solvers")
    best: dict[str, float] = {}
    for case in args.fleet_cases:
        vehicles, cargo, side, _ = FLEETS[case]
        env = EnvSpec("procedural", options={"n_vehicles": vehicles, "n_cargo": cargo,
                                             "min_size": side, "max_size": side})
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
    for case, rate in best.items():
        target = FLEETS[case][3]
        verdict = "met" if rate >= target else f"NOT met (at {rate / target:.0%} of it)"
        print(f"target >= {target} verified episodes/s on {case}: {verdict} ({rate:.2f})")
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

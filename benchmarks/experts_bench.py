"""Expert generation throughput: verified episodes/s, by scenario, backend and worker count.

Each run generates a fresh dataset in a temporary folder with ``sdrl.experts.generate.generate``
(plan, replay-verify, write Minari) and reports verified episodes per second; the local
one-worker run of the same scenario is the baseline of the speed-up column. With
``--backends local ray`` the Ray backend runs on a local Ray instance (all cores; started
once, its start-up timed apart) and the benchmark also times Ray's scheduling overhead: a
round trip of empty tasks, per task and per episode at the batch size.
"""

from __future__ import annotations

import tempfile
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import tyro

from sdrl.experts.backends import BackendName, ray_session
from sdrl.experts.generate import Backend, GenerationSummary, generate
from sdrl.experts.spec import ExpertSpec
from warehouse.scenarios import ScenarioName
from warehouse.spec import EnvSpec

TARGETS = {"dynamic": 20.0, "complex-fixed": 2.0}
"""Verified episodes/s to reach on this 2-core machine (lattice)."""


@dataclass(frozen=True)
class ExpertsBenchArgs:
    """Expert generation throughput: verified episodes/s per backend and worker count."""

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


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(ExpertsBenchArgs, args=argv, prog="bench.py experts")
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

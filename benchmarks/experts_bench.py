"""Expert generation throughput: verified episodes/s, by scenario and worker count.

Each run generates a fresh dataset in a temporary folder with ``sdrl.experts.generate``
(plan, replay-verify, write Minari) and reports verified episodes per second; the
one-worker run of the same scenario is the baseline of the speed-up column.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from sdrl.experts import ExpertSpec, generate

TARGETS = {"dynamic": 20.0, "complex-fixed": 2.0}
"""Verified episodes/s to reach on this 2-core machine (lattice)."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench.py experts", description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=list(TARGETS))
    parser.add_argument("--episodes", type=int, nargs="+", default=[200, 20],
                        help="episodes per scenario (one value per scenario)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args(argv)
    counts = dict(zip(args.scenarios, args.episodes * len(args.scenarios), strict=False))
    rows = []
    for scenario in args.scenarios:
        baseline = None
        for workers in args.workers:
            with tempfile.TemporaryDirectory() as out:
                spec = ExpertSpec(scenario=scenario, episodes=counts[scenario])
                summary = generate(spec, Path(out), workers=workers)
            rate = summary.episodes_per_s
            baseline = baseline or rate
            rows.append((scenario, workers, summary, rate / baseline))
    print(f"\n{'scenario':<15}{'workers':>8}{'episodes/s':>12}{'speed-up':>10}"
          f"{'plan s/ep':>11}{'steps/ep':>10}{'cost/LB':>9}{'failed':>8}")
    for scenario, workers, s, speedup in rows:
        ratio = f"{s.mean_cost_over_lower_bound:.3f}" if s.mean_cost_over_lower_bound else "-"
        print(f"{scenario:<15}{workers:>8}{s.episodes_per_s:>12.1f}{speedup:>9.2f}x"
              f"{s.planning_time_per_episode_s:>11.4f}{s.mean_steps:>10.1f}{ratio:>9}"
              f"{sum(s.failures.values()):>8}")
    for scenario, target in TARGETS.items():
        best = max((r[2].episodes_per_s for r in rows if r[0] == scenario), default=None)
        if best is not None:
            verdict = "met" if best >= target else "NOT met"
            print(f"target >= {target} verified episodes/s on {scenario}: {verdict} ({best:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

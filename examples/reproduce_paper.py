"""Reproduce the paper's comparison on all three scenarios, and publish what it found.

For each scenario this runs :mod:`sdrl.compare` over ``--seeds`` seeds with the paper's
algorithms, SDRL and PPO also after the behaviour-cloning warm start, and SDRL with the
planner as an online oracle (``dynamic`` and ``simple-fixed``: sdrl, sdrl+bc, ppo, ppo+bc,
gail, bc, sac, sdrl+oracle; ``complex-fixed``: the same without bc and sac), and writes
``OUT/<scenario>/summary.md``, ``figures/*.png`` and ``compare.rrd``. Finished runs are
reused, so an interrupted reproduction continues where it stopped. With ``--results DIR``
it then publishes the runs' ``summary.json`` and ``metrics.csv.gz`` under ``DIR``, draws
``DIR/<scenario>.png`` from them, and writes ``DIR/paper.md``: the evaluation table and
every claim of the paper's Section 3 judged for ``sdrl`` and ``sdrl+bc``
(:mod:`sdrl.reporting.claims`), and ``DIR/paper-headline.md``, a few rows of both for a front
page. ``--republish`` trains nothing: it rewrites those two pages from the files already
published under ``--results`` (seconds).

The default budgets (200k env steps on ``dynamic``, 100k on ``simple-fixed``, 150k on
``complex-fixed``, 3 seeds, 2 workers) take about an hour on a 2-core CPU; the paper's own
runs are far longer. ``--quick`` is a smoke run: sdrl and ppo, one seed, 512 env steps, one
evaluation episode per scenario.

Run: ``python examples/reproduce_paper.py --results docs/results`` (``--republish`` to redraw
the tables from the committed files).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from sdrl.common.commands import run_cli
from sdrl.compare import CompareConfig, compare
from sdrl.reporting.results import load_compare, load_published, publish, write_tables

PAPER_RUNS = {
    "dynamic": ("sdrl", "sdrl+bc", "ppo", "ppo+bc", "gail", "bc", "sac", "sdrl+oracle"),
    "simple-fixed": ("sdrl", "sdrl+bc", "ppo", "ppo+bc", "gail", "bc", "sac", "sdrl+oracle"),
    "complex-fixed": ("sdrl", "sdrl+bc", "ppo", "ppo+bc", "gail", "sdrl+oracle"),
}
"""The runs compared on each scenario: the paper's algorithms, SDRL and PPO also after the
warm start, and SDRL with the planner as an online oracle."""
QUICK_RUNS = ("sdrl", "ppo")
QUICK_TRAIN_ARGS = ("--num-envs 4 --eval.episodes 1 --eval.no-optimality-gap "
                    "--expert-episodes 4")
DEFAULT_STEPS = {"dynamic": 200_000, "simple-fixed": 100_000, "complex-fixed": 150_000}
"""Env steps per run on each scenario (about an hour in all on 2 cores)."""


def configs(out: Path, budget: dict[str, int], seeds: int, workers: int,
            quick: bool) -> list[CompareConfig]:
    """One comparison per scenario (sdrl and ppo, one seed and 512 steps with ``quick``)."""
    return [
        CompareConfig(
            scenario=scenario, algos=QUICK_RUNS if quick else runs, seeds=1 if quick else seeds,
            total_steps=512 if quick else budget[scenario], out=out / scenario,
            workers=workers, train_args=QUICK_TRAIN_ARGS if quick else "",
        )
        for scenario, runs in PAPER_RUNS.items()
    ]


@dataclass(frozen=True)
class ReproduceArgs:
    """Reproduce the paper's comparison on all three scenarios, and publish the results."""

    out: Path = Path("runs/paper")
    """Output directory (one comparison per scenario under it)."""
    seeds: int = 3
    """Seeds per run label."""
    workers: int = 2
    """Runs trained in parallel."""
    dynamic_steps: int = DEFAULT_STEPS["dynamic"]
    """Env steps per run on dynamic."""
    simple_fixed_steps: int = DEFAULT_STEPS["simple-fixed"]
    """Env steps per run on simple-fixed."""
    complex_fixed_steps: int = DEFAULT_STEPS["complex-fixed"]
    """Env steps per run on complex-fixed."""
    results: Path | None = None
    """Publish the runs' small files, figures, paper.md and paper-headline.md here (e.g.
    docs/results)."""
    republish: bool = False
    """Train nothing: rewrite paper.md and paper-headline.md from the files published under
    ``--results``."""
    quick: bool = False
    """Smoke run: sdrl and ppo, one seed, 512 steps per scenario."""


def reproduce(args: ReproduceArgs) -> int:
    """Run the three comparisons, print their summaries, publish when asked."""
    if args.republish:
        if args.results is None:
            print("reproduce_paper.py: error: --republish needs --results", file=sys.stderr)
            return 2
        print(write_tables(load_published(args.results), args.results).read_text())
        return 0
    budget = {"dynamic": args.dynamic_steps, "simple-fixed": args.simple_fixed_steps,
              "complex-fixed": args.complex_fixed_steps}
    found = {}
    for config in configs(args.out, budget, args.seeds, args.workers, args.quick):
        written = compare(config)
        print(Path(written["summary"]).read_text())
        print(f"figures: {written['figure_all'].parent}\n")
        found[config.scenario] = load_compare(config.out, config.algos, config.seeds)
    if args.results is not None:
        print(publish(found, args.results).read_text())
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command line of :class:`ReproduceArgs`."""
    return run_cli(ReproduceArgs, sys.argv[1:] if argv is None else argv,
                   "reproduce_paper.py", reproduce)


if __name__ == "__main__":
    raise SystemExit(main())

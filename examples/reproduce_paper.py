"""Reproduce the paper's comparison on all three scenarios at a CPU-sized budget.

For each scenario this runs :mod:`sdrl.compare` with the paper's algorithms (``dynamic`` and
``simple-fixed``: SDRL, PPO, GAIL, BC, SAC; ``complex-fixed``: SDRL, PPO, GAIL) over
``--seeds`` seeds, and writes ``OUT/<scenario>/summary.md``, ``OUT/<scenario>/figures/*.png``
(average reward, steps per episode, completion rate, collisions per episode against env
steps) and ``OUT/<scenario>/compare.rrd``. Finished runs are reused, so an interrupted
reproduction continues where it stopped.

The default budgets (100k env steps on ``dynamic``, 60k on ``simple-fixed``, 150k on
``complex-fixed``, 3 seeds, 2 workers) are sized for about an hour on a 2-core CPU; the
paper's own runs are far longer. ``--quick`` is a smoke run: PPO only, one seed, 512 env
steps, one evaluation episode per scenario.

Run: ``python examples/reproduce_paper.py [--out runs/paper] [--quick]``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from sdrl.cli import run_cli
from sdrl.compare import CompareConfig, compare

PAPER_ALGOS = {
    "dynamic": ("sdrl", "ppo", "gail", "bc", "sac"),
    "simple-fixed": ("sdrl", "ppo", "gail", "bc", "sac"),
    "complex-fixed": ("sdrl", "ppo", "gail"),
}
"""The algorithms the paper compares on each scenario."""
QUICK_TRAIN_ARGS = "--num-envs 4 --eval.episodes 1 --eval.no-optimality-gap"


DEFAULT_STEPS = {"dynamic": 100_000, "simple-fixed": 60_000, "complex-fixed": 150_000}
"""Env steps per run on each scenario (about an hour in all on 2 cores)."""


def configs(out: Path, budget: dict[str, int], seeds: int, workers: int,
            quick: bool) -> list[CompareConfig]:
    """One comparison per scenario (PPO, one seed and 512 steps each with ``quick``)."""
    return [
        CompareConfig(
            scenario=scenario, algos=("ppo",) if quick else algos, seeds=1 if quick else seeds,
            total_steps=512 if quick else budget[scenario], out=out / scenario,
            workers=workers, train_args=QUICK_TRAIN_ARGS if quick else "",
        )
        for scenario, algos in PAPER_ALGOS.items()
    ]


@dataclass(frozen=True)
class ReproduceArgs:
    """Reproduce the paper's comparison on all three scenarios at a CPU-sized budget."""

    out: Path = Path("runs/paper")
    """Output directory (one comparison per scenario under it)."""
    seeds: int = 3
    """Seeds per algorithm."""
    workers: int = 2
    """Runs trained in parallel."""
    dynamic_steps: int = DEFAULT_STEPS["dynamic"]
    """Env steps per run on dynamic."""
    simple_fixed_steps: int = DEFAULT_STEPS["simple-fixed"]
    """Env steps per run on simple-fixed."""
    complex_fixed_steps: int = DEFAULT_STEPS["complex-fixed"]
    """Env steps per run on complex-fixed."""
    quick: bool = False
    """Smoke run: PPO, one seed, 512 steps per scenario."""


def reproduce(args: ReproduceArgs) -> int:
    """Run the three comparisons and print where their summaries and figures are."""
    budget = {"dynamic": args.dynamic_steps, "simple-fixed": args.simple_fixed_steps,
              "complex-fixed": args.complex_fixed_steps}
    for config in configs(args.out, budget, args.seeds, args.workers, args.quick):
        written = compare(config)
        print(Path(written["summary"]).read_text())
        print(f"figures: {written['figure_all'].parent}\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command line of :class:`ReproduceArgs`."""
    return run_cli(ReproduceArgs, sys.argv[1:] if argv is None else argv,
                   "reproduce_paper.py", reproduce)


if __name__ == "__main__":
    raise SystemExit(main())

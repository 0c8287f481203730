"""Ablation of equation 4 without a warm start: which discriminator settings make SDRL pay.

Each row is Algorithm 1 (``--algo sdrl``, no BC warm start) with one set of discriminator
and mixing flags, or PPO for reference, trained on ``dynamic``, ``simple-fixed`` and
``complex-fixed`` for ``--seeds`` seeds. A run stops once the last 50 training episodes
average 0.97 completion (``--stop-at-completion``), since the figure of merit is the env
step at which the rolling mean of the last 50 training episodes first reaches 0.9
completion (on ``complex-fixed`` also fewer than 0.5 collisions per episode). Finished
runs are reused, so an interrupted ablation resumes.

The figures are env-step counts, not times, so they carry between machines as they are; the
reference measured in the same run is the PPO row, and the target is SDRL's steps to target
over PPO's.

    python tools/bench.py ablation --seeds 3 --out runs/ablation
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tyro

from perf.reference import ratio_line
from perf.train_bench import first_reach, run_jobs, spread, train_run, write_results

ROWS: dict[str, tuple[str, list[str]]] = {
    "ppo": ("ppo", []),
    "paper": ("sdrl", ["--gail.normalize-reward", "--gail.no-centre-actions"]),
    "+centre": ("sdrl", ["--gail.normalize-reward"]),
    "+raw": ("sdrl", ["--gail.no-centre-actions"]),
    "+raw+eta0.2": ("sdrl", ["--gail.no-centre-actions", "--eta", "0.2"]),
    "defaults": ("sdrl", []),
}
"""Row name to (run label, trainer flags). ``paper``: the discriminator as first built
(w_in normalised by its running mean and std); ``+centre``: with action-centred w_in;
``+raw``: w_in unnormalised, not centred; ``+raw+eta0.2``: and eta 0.2; ``defaults``:
``--algo sdrl`` as it stands (unnormalised, action-centred w_in, eta 0.5)."""
BUDGETS = {"dynamic": 200_000, "simple-fixed": 100_000, "complex-fixed": 300_000}
"""Env-step budget per scenario."""
COLLISION_CAP = {"dynamic": None, "simple-fixed": None, "complex-fixed": 0.5}
"""Collisions-per-episode cap of the target, per scenario."""
RUN_FLAGS = ["--stop-at-completion", "0.97", "--eval.episodes", "10",
             "--eval.no-optimality-gap"]
WINDOW = 50
Scenario = Literal["dynamic", "simple-fixed", "complex-fixed"]


@dataclass(frozen=True)
class AblationArgs:
    """Ablation of equation 4 without a warm start (rows x scenarios x seeds)."""

    rows: tuple[str, ...] = tuple(ROWS)
    """Rows to run (names of ROWS)."""
    scenarios: tuple[Scenario, ...] = ("dynamic", "simple-fixed", "complex-fixed")
    """Scenarios."""
    seeds: int = 3
    """Seeds per row: 1, 2, ..., seeds."""
    jobs: int = 2
    """Training runs at a time."""
    out: Path = Path("runs/ablation")
    """Directory of the runs and of results.json / results.md."""


def run_dir(args: AblationArgs, row: str, scenario: str, seed: int) -> Path:
    return args.out / f"{row}-{scenario}-s{seed}"


def measure(args: AblationArgs) -> dict[str, Any]:
    """Train (or reuse) every run; per run the steps to target and the evaluation."""
    jobs: list[tuple[str, str, int]] = [(r, s, seed) for s in args.scenarios for r in args.rows
            for seed in range(1, args.seeds + 1)]

    def one(row: str, scenario: str, seed: int) -> dict[str, Any]:
        label, flags = ROWS[row]
        out = train_run(label, scenario, seed, BUDGETS[scenario],
                        run_dir(args, row, scenario, seed), [*flags, *RUN_FLAGS])
        step, _ = first_reach(out / "metrics.csv", 0.9, COLLISION_CAP[scenario], WINDOW)
        summary = json.loads((out / "summary.json").read_text())
        return {"steps_to_target": step, "eval_completion": summary["completion_rate"],
                "eval_collisions": summary["collisions_per_episode"]}

    return run_jobs(jobs, one, args.jobs, "ablation runs")


def report(results: dict[str, Any], args: AblationArgs) -> list[str]:
    """The ablation table (env steps to target, mean ± std over the seeds that reach it)
    and the targets' verdicts."""
    seeds = range(1, args.seeds + 1)
    header = " | ".join(f"{s}: env steps to target | eval completion" for s in args.scenarios)
    lines = [f"| row | {header} |", "|" + " --- |" * (1 + 2 * len(args.scenarios))]
    for row in args.rows:
        cells = []
        for scenario in args.scenarios:
            runs = [results[f"{row}/{scenario}/{s}"] for s in seeds]
            cells += [spread([r["steps_to_target"] for r in runs]),
                      spread([r["eval_completion"] for r in runs])]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    verdicts = []
    if {"ppo", "defaults"} <= set(args.rows):
        for scenario in args.scenarios:
            steps = {row: [results[f"{row}/{scenario}/{s}"]["steps_to_target"] for s in seeds]
                     for row in ("ppo", "defaults")}
            ppo_ok = sum(v is not None for v in steps["ppo"])
            sdrl_ok = sum(v is not None for v in steps["defaults"])
            if ppo_ok:
                reached = [v for v in steps["ppo"] if v is not None]
                verdicts.append(ratio_line(f"ppo on {scenario}, {ppo_ok} seeds",
                                           float(np.mean(reached)), "env steps to target"))
            if ppo_ok == len(seeds) and sdrl_ok == len(seeds):
                ratio = float(np.mean(steps["defaults"]) / np.mean(steps["ppo"]))
                verdicts.append(f"{scenario}: sdrl/ppo env steps to target {ratio:.2f}")
            else:
                verdicts.append(f"{scenario}: target reached by sdrl on {sdrl_ok}/"
                                f"{len(seeds)} seeds, by ppo on {ppo_ok}/{len(seeds)} within "
                                f"{BUDGETS[scenario]:,} env steps")
    return [*lines, "", *verdicts]


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(AblationArgs, args=argv, prog="bench.py ablation")
    unknown = [row for row in args.rows if row not in ROWS]
    if unknown:
        print(f"bench.py ablation: error: unknown row {unknown[0]!r}; choose from "
              f"{', '.join(ROWS)}", file=sys.stderr)
        return 2
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    started = time.perf_counter()
    results = measure(args)
    lines = report(results, args)
    return write_results(args.out, results, lines, started)

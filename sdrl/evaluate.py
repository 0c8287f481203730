"""``python -m sdrl.evaluate CHECKPOINT``: the evaluation of :mod:`sdrl.training.evaluation`
on a saved checkpoint, with the same ``--eval.*`` flags as ``python -m sdrl.train`` (their
defaults: the run's)."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import tyro

from sdrl.common.commands import check_output_file, run_cli
from sdrl.common.runfiles import disk_errors
from sdrl.errors import TrainConfigError
from sdrl.experts.cache import planner_steps_for
from sdrl.training.checkpoint import load_checkpoint
from sdrl.training.config import EvalConfig
from sdrl.training.evaluation import evaluate_policy, format_summary
from sdrl.training.rundir import locked_if_run
from warehouse.atomic import write_atomic
from warehouse.scenarios import ScenarioName
from warehouse.spec import EnvSpec


@dataclass(frozen=True)
class EvaluateArgs:
    """Evaluate a checkpoint deterministically over fixed env seeds; print and save a summary.

    Usage: ``python -m sdrl.evaluate CHECKPOINT [flags]``; the ``--eval.*`` defaults are the
    ones the run was trained with.
    """

    checkpoint: Annotated[Path, tyro.conf.Positional]
    """A checkpoint written by ``python -m sdrl.train`` (e.g. RUN/checkpoints/best.pt)."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """The evaluation (the same flags as ``python -m sdrl.train``'s)."""
    scenario: ScenarioName | None = None
    """Evaluate on this scenario instead of the run's."""
    layout: Path | None = None
    """Evaluate on this layout file instead of the run's."""
    summary: Path | None = None
    """Also write the summary to this JSON file."""


def env_of(args: EvaluateArgs, trained_on: EnvSpec) -> EnvSpec:
    """The env to evaluate on: the run's (held-out layouts for ``procedural``), or the
    scenario or layout given instead."""
    if args.scenario is not None and args.layout is not None:
        raise TrainConfigError("give --scenario or --layout, not both")
    if args.scenario is None and args.layout is None:
        return trained_on.held_out
    return EnvSpec.of(args.scenario, args.layout, trained_on.motion)


def evaluate_checkpoint(args: EvaluateArgs, show_progress: bool = True) -> dict[str, Any]:
    """The summary of ``args.checkpoint`` evaluated as ``args`` say."""
    checkpoint = load_checkpoint(args.checkpoint)
    config = checkpoint.config
    env = env_of(args, config.env)
    planner = planner_steps_for(env) if args.eval.optimality_gap else None
    summary = evaluate_policy(checkpoint.actor(), env, args.eval, planner_steps=planner,
                              show_progress=show_progress)
    return {"checkpoint": str(args.checkpoint), "global_step": checkpoint.global_step,
            "algo": config.algo, "label": config.label, **summary}


def main(argv: list[str] | None = None) -> int:
    """Parse the flags (defaults from the checkpoint's run), evaluate, print the summary."""
    argv = sys.argv[1:] if argv is None else argv

    def defaults(path: Path) -> EvaluateArgs:
        return EvaluateArgs(checkpoint=path, eval=load_checkpoint(path).config.eval)

    def body(args: EvaluateArgs) -> int:
        if args.summary is None:
            print(format_summary(evaluate_checkpoint(args)))
            return 0
        check_output_file(args.summary, "--summary")
        with locked_if_run(args.summary):  # into a run's folder: never beside its trainer
            summary = evaluate_checkpoint(args)
            print(format_summary(summary))
            args.summary.parent.mkdir(parents=True, exist_ok=True)
            with disk_errors(args.summary):
                write_atomic(args.summary, json.dumps(summary, indent=2))
        return 0

    return run_cli(EvaluateArgs, argv, "python -m sdrl.evaluate", body, defaults)


if __name__ == "__main__":
    raise SystemExit(main())

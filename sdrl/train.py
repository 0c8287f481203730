"""``python -m sdrl.train``: train SDRL or a baseline, then evaluate it deterministically.

With no arguments it trains SDRL (the paper's Algorithm 1) on the ``dynamic`` scenario,
generating the expert dataset with the planners first if none is cached, shows progress
(env steps/s, recent completion rate), and ends by printing the evaluation summary. Flags
are generated from :class:`sdrl.training.config.TrainConfig` (``--help`` lists them all)::

    python -m sdrl.train --algo ppo --scenario simple-fixed --total-steps 200000
    python -m sdrl.train --algo sdrl --eta 0.3 --experts DATA_DIR/warehouse/dynamic-cbs-v0
    python -m sdrl.train --out runs/mine --resume        # continue a killed run

The run directory is described in :mod:`sdrl.training.rundir`; the evaluation in
:mod:`sdrl.training.evaluation`.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from sdrl.common.commands import check_output_dir, check_output_file, run_cli
from sdrl.common.envs import obs_dim_of
from sdrl.common.runfiles import disk_errors
from sdrl.errors import CheckpointError, DataError, TrainConfigError
from sdrl.experts.cache import ensure_expert_dataset, planner_steps_for
from sdrl.experts.data import ExpertTransitions, load_expert_transitions, resolve_dataset
from sdrl.nn.networks import Actor
from sdrl.reporting.recording import record_training_run
from sdrl.training import registry
from sdrl.training.callbacks import EvalCallback, StopOnCompletion
from sdrl.training.checkpoint import Checkpoint, check_resumable, one_line
from sdrl.training.commandline import RESUME_FREE, command_line_class, config_of, flag_of, leaves
from sdrl.training.config import TrainConfig, to_dict
from sdrl.training.evaluation import evaluate_policy, format_summary
from sdrl.training.loop import Callback, Learner, loss_columns, train_loop
from sdrl.training.rundir import Run, check_new_run_dir, default_out, read_config, run_locked
from sdrl.training.session import Session
from warehouse.atomic import write_atomic
from warehouse.cli import UsageError, program
from warehouse.vector import WarehouseVectorEnv


def resume_config(given: TrainConfig) -> TrainConfig:
    """The saved config of the run in ``--out``; flags that contradict it are an error."""
    if given.out is None:
        raise TrainConfigError("--resume needs --out RUN_DIR (the directory of the run)")
    saved = read_config(given.out)
    default, cli, old = (leaves(to_dict(c)) for c in (TrainConfig(algo=given.algo), given,
                                                          saved))
    for key, value in cli.items():
        if key not in RESUME_FREE and value != default[key] and value != old.get(key):
            flag = flag_of(key)
            raise TrainConfigError(
                f"{given.out} was started with {flag} {old[key]}, not {value}; drop {flag} to "
                "resume it, or start a new run with another --out"
            )
    return replace(saved, device=given.device, torch_threads=given.torch_threads,
                   update_threads=given.update_threads or saved.update_threads, resume=True,
                   out=given.out)


def load_experts(config: TrainConfig, obs_dim: int) -> tuple[ExpertTransitions | None, str | None]:
    """The expert transitions a run needs (generated with the planners if not cached)."""
    if not config.needs_experts:
        return None, None
    if config.experts is not None:
        path = resolve_dataset(config.experts)
    else:
        path = ensure_expert_dataset(config.env, episodes=config.expert_episodes)
    experts = load_expert_transitions(path)
    if experts.metadata["obs_dim"] != obs_dim:
        raise DataError(
            f"expert dataset {path} has observations of size {experts.metadata['obs_dim']}, "
            f"but the {config.env.name} env's are {obs_dim}; use experts of this env"
        )
    if experts.env is not None and experts.env != config.env:
        print(f"warning: experts {path} were recorded in {experts.env.to_dict()}, training "
              f"in {config.env.to_dict()}", file=sys.stderr)
    return experts, str(path)


def callbacks_of(config: TrainConfig) -> list[Callback]:
    """The callbacks the config asks for: periodic evaluation, early stopping."""
    callbacks: list[Callback] = []
    if config.eval.every > 0:
        callbacks.append(EvalCallback(config.env.held_out, config.eval, config.device))
    if config.stop_at_completion is not None:
        callbacks.append(StopOnCompletion(config.stop_at_completion))
    return callbacks


def fit(config: TrainConfig, envs: WarehouseVectorEnv, experts: ExpertTransitions | None,
        show_progress: bool = True) -> tuple[Actor, Run]:
    """Train (or resume) the learner of ``config`` in ``envs``; the policy and its closed run.

    ``config.out`` must be set: it is the run directory.
    """
    if config.out is None:
        raise TrainConfigError("a run needs its directory: --out RUN_DIR")
    torch.set_num_threads(config.torch_threads)
    generator = torch.Generator().manual_seed(config.seed)
    learner_class = registry.learner(str(config.algo)).load_learner()
    learner: Learner = learner_class(config, envs, experts, generator,
                                     torch.device(config.device))
    callbacks = callbacks_of(config)

    def check(checkpoint: Checkpoint) -> None:
        _check_same_run(checkpoint, config)
        if checkpoint.policy.get("obs_dim") != obs_dim_of(envs):
            raise CheckpointError(f"{checkpoint.where} expects observations of size "
                                  f"{checkpoint.policy.get('obs_dim')}, this env gives "
                                  f"{obs_dim_of(envs)}")
        check_resumable(checkpoint, learner.load_state_dict, envs)

    run = Run(config.out, config, loss_columns(learner.log_keys, callbacks),
              resume=config.resume, show_progress=show_progress, check=check)
    try:
        actor = train_loop(learner, Session.start(config, run, envs, generator), callbacks)
    finally:
        run.close()
    return actor, run


def _check_same_run(checkpoint: Checkpoint, config: TrainConfig) -> None:
    """A checkpoint of another run (copied over latest.pt) does not resume this one."""
    saved, ours = (leaves(to_dict(c)) for c in (checkpoint.config, config))
    for key, value in saved.items():
        if key not in RESUME_FREE and ours.get(key) != value:
            raise CheckpointError(
                f"{checkpoint.where} belongs to another run (its {flag_of(key)} is "
                f"{value}, config.json's {ours.get(key)}); put the run's own latest.pt back, or "
                "start a new run with another --out"
            )


def check_device(name: str) -> None:
    """Refuse a ``--device`` torch cannot allocate on (no GPU, a build without CUDA)."""
    try:
        torch.zeros(1, device=torch.device(name))
    except (RuntimeError, AssertionError, ValueError) as exc:  # torch's no-CUDA is an assert
        raise TrainConfigError(f"--device {name} is not usable here ({one_line(exc)}); use "
                               "--device cpu") from None


def train(config: TrainConfig, show_progress: bool = True) -> dict[str, Any]:
    """Run (or resume) training and the final evaluation; returns the summary.

    The run directory is locked (:func:`sdrl.training.rundir.run_locked`) before it is
    checked and until the run ends, so a second trainer or ``--resume`` on it is refused at
    once; a fresh run refuses an existing ``--rrd``.
    """
    check_device(config.device)
    if config.rrd is not None:
        check_output_file(config.rrd, "--rrd")
        if config.rrd.exists() and not config.resume:  # a resumed run rewrites its own
            raise TrainConfigError(f"--rrd {config.rrd} exists; give a new file, or move it "
                                   "away")
    out = config.out or default_out(config)
    config = replace(config, out=out)
    check_output_dir(out, "--out")
    if config.tensorboard is not None:
        check_output_dir(config.tensorboard, "--tensorboard")
    _check_start(config, out)  # read-only: a folder of someone else's gets no lock file
    with run_locked(out):  # held until the summary and the recording are written
        return _train_locked(config, out, show_progress)


def _check_start(config: TrainConfig, out: Path) -> None:
    """A fresh run, or a resume with no checkpoint yet (it starts over), needs a folder it may
    start in (:func:`check_new_run_dir`)."""
    if not config.resume or not (out / "checkpoints" / "latest.pt").is_file():
        check_new_run_dir(out)


def _train_locked(config: TrainConfig, out: Path, show_progress: bool) -> dict[str, Any]:
    """The body of :func:`train` while it holds the run directory's lock."""
    _check_start(config, out)  # again: the last holder of the lock may have started a run
    envs = config.env.make_vec(config.num_envs)
    experts, experts_path = load_experts(config, obs_dim_of(envs))
    actor, run = fit(config, envs, experts, show_progress)
    planner = planner_steps_for(config.env.held_out) if config.eval.optimality_gap else None
    summary = evaluate_policy(actor, config.env.held_out, config.eval, planner_steps=planner,
                              device=config.device, show_progress=show_progress)
    summary = {"algo": config.algo, "label": config.label, "run": str(run.directory),
               "global_step": run.global_step, "train_wall_time": round(run.wall_time, 3),
               "experts": experts_path, **summary}
    with disk_errors(run.directory / "summary.json"):
        write_atomic(run.directory / "summary.json", json.dumps(summary, indent=2))
    if config.rrd is not None:
        summary["rrd"] = str(record_training_run(run.directory, config.rrd))
    return summary


def main(argv: list[str] | None = None) -> int:
    """Parse the flags, train, print the evaluation summary; 2 on a bad flag or input."""
    argv = sys.argv[1:] if argv is None else argv

    def body(parsed: TrainConfig) -> int:
        config = config_of(parsed)
        if config.resume:
            config = resume_config(config)
        summary = train(config)
        print(f"\nrun directory: {summary['run']}")
        print(format_summary(summary))
        if "rrd" in summary:
            print(f"recording: rerun {summary['rrd']}")
        return 0

    try:
        command = command_line_class(argv)
    except UsageError as exc:
        print(f"{program('python -m sdrl.train')}: error: {exc}", file=sys.stderr)
        return 2
    return run_cli(command, argv, "python -m sdrl.train", body)


if __name__ == "__main__":
    raise SystemExit(main())

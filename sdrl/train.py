"""``python -m sdrl.train``: train SDRL or a baseline, then evaluate it deterministically.

With no arguments it trains SDRL (the paper's Algorithm 1) on the ``dynamic`` scenario,
generating the expert dataset with the planners first if none is cached, shows progress
(env steps/s, recent completion rate), and ends by printing the evaluation summary. Flags
are generated from :class:`sdrl.config.TrainConfig` (``--help`` lists them all)::

    python -m sdrl.train --algo ppo --scenario simple-fixed --total-steps 200000
    python -m sdrl.train --algo sdrl --eta 0.3 --experts DATA_DIR/warehouse/dynamic-auto-v0
    python -m sdrl.train --out runs/mine --resume        # continue a killed run

The run directory is described in :mod:`sdrl.run`; the evaluation in :mod:`sdrl.evaluate`.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from typing import Any

import tyro

from sdrl import bc, onpolicy, sac
from sdrl.config import TrainConfig, to_dict
from sdrl.data import ExpertTransitions, load_expert_transitions
from sdrl.envs import make_train_env, obs_dim_of
from sdrl.errors import CheckpointError, DataError, SdrlError, TrainConfigError
from sdrl.evaluate import default_planner_steps, evaluate_policy, format_summary
from sdrl.run import Run, default_out, read_config
from warehouse.errors import WarehouseError

TRAINERS = {"sdrl": onpolicy, "ppo": onpolicy, "gail": onpolicy, "bc": bc, "sac": sac}
_RESUME_FREE = {"resume", "out", "device", "torch_threads"}
"""Flags that may differ between a run and its resumption."""


def loss_keys(config: TrainConfig) -> tuple[str, ...]:
    """The losses.csv columns of a run."""
    if config.algo == "bc":
        return bc.BC_LOG_KEYS
    if config.algo == "sac":
        return sac.SAC_LOG_KEYS
    return onpolicy.log_keys(config)


def _leaves(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(_leaves(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def resume_config(given: TrainConfig) -> TrainConfig:
    """The saved config of the run in ``--out``; flags that contradict it are an error."""
    if given.out is None:
        raise TrainConfigError("--resume needs --out RUN_DIR (the directory of the run)")
    saved = read_config(given.out)
    default, cli, old = (_leaves(to_dict(c)) for c in (TrainConfig(), given, saved))
    for key, value in cli.items():
        if key not in _RESUME_FREE and value != default[key] and value != old[key]:
            flag = "--" + key.replace("_", "-")
            raise TrainConfigError(
                f"{given.out} was started with {flag} {old[key]}, not {value}; drop {flag} to "
                "resume it, or start a new run with another --out"
            )
    return replace(saved, device=given.device, torch_threads=given.torch_threads, resume=True,
                   out=given.out)


def load_experts(config: TrainConfig, obs_dim: int) -> tuple[ExpertTransitions | None, str | None]:
    """The expert transitions a run needs (generated with the planners if not cached)."""
    if not config.needs_experts:
        return None, None
    if config.experts is not None:
        path = config.experts
        if not path.exists():
            raise DataError(
                f"expert dataset {path} does not exist; generate it with "
                f"'python tools/gen_experts.py --scenario {config.task_name} --out DATA_DIR' "
                "or drop --experts to generate it automatically"
            )
    else:
        from sdrl.experts import ensure_expert_dataset

        path = ensure_expert_dataset(
            config.env_scenario, config.layout, episodes=config.expert_episodes,
            motion=config.motion,
        )
    experts = load_expert_transitions(path)
    if experts.metadata["obs_dim"] != obs_dim:
        raise DataError(
            f"expert dataset {path} has observations of size {experts.metadata['obs_dim']}, "
            f"but the {config.task_name} env's are {obs_dim}; use experts of this env"
        )
    if config.layout is None and experts.metadata.get("scenario") not in (None,
                                                                          config.env_scenario):
        print(f"warning: experts {path} were planned on {experts.metadata['scenario']!r}, "
              f"training on {config.env_scenario!r}", file=sys.stderr)
    return experts, str(path)


def train(config: TrainConfig, show_progress: bool = True) -> dict[str, Any]:
    """Run (or resume) training and the final evaluation; returns the summary."""
    out = config.out or default_out(config)
    config = replace(config, out=out)
    obs_dim = obs_dim_of(make_train_env(config))
    experts, experts_path = load_experts(config, obs_dim)
    run = Run(out, config, loss_keys(config), resume=config.resume, show_progress=show_progress)
    if run.state is not None and run.state["policy"]["obs_dim"] != obs_dim:
        raise CheckpointError(f"the checkpoint in {out} expects observations of size "
                        f"{run.state['policy']['obs_dim']}, this env gives {obs_dim}")
    try:
        actor = TRAINERS[config.algo].train(config, run, experts)
        wall_time, global_step = run.wall_time, run.global_step
    finally:
        run.close()
    planner = None
    if config.eval.optimality_gap:
        planner = default_planner_steps(config.env_scenario, config.layout, config.motion)
    summary = evaluate_policy(actor, config.env_scenario, config.layout, config.eval, planner,
                              config.device, show_progress, config.motion)
    summary = {"algo": config.algo, "run": str(out), "global_step": global_step,
               "train_wall_time": round(wall_time, 3), "experts": experts_path, **summary}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if config.rrd is not None:
        from sdrl.replay import record_training_run

        summary["rrd"] = str(record_training_run(out, config.rrd))
    return summary


def main(argv: list[str] | None = None) -> int:
    """Parse the flags, train, print the evaluation summary; 2 on a bad flag or input."""
    try:
        config = tyro.cli(TrainConfig, args=sys.argv[1:] if argv is None else argv,
                          prog="python -m sdrl.train")
        if config.resume:
            config = resume_config(config)
        summary = train(config)
    except (SdrlError, WarehouseError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"\nrun directory: {summary['run']}")
    print(format_summary(summary))
    if "rrd" in summary:
        print(f"recording: rerun {summary['rrd']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
